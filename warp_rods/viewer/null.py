"""The null viewer (tests, ``--viewer null``): the surface of :class:`~warp_rods.viewer.viewers.ViewerViser`,
drawing nothing. It checks what a drawing viewer would check (the state belongs to the model it draws)."""

from __future__ import annotations

import numpy as np

from .controls import NavigationControls


def _check_topology(model, state) -> None:
    """A State of another model (another node count) would be drawn on the old tubes' topology,
    e.g. the magnetised segment mid-wire after a rebuilt guidewire: refuse it."""
    if model is not None and state is not None and state.x.shape[0] != model.node_count:
        raise ValueError(f"state has {state.x.shape[0]} nodes but the viewer draws a model of {model.node_count} "
                         "nodes: call set_model(new_model) after rebuilding the rod")


class ViewerNull:
    """Does nothing but count updates (tests, ``--viewer null``); same surface as :class:`ViewerViser`."""

    def __init__(self, model=None, **_kwargs):
        self.model = model
        self.frames = 0
        self.controls = NavigationControls()

    def add_controls(self, **values) -> NavigationControls:
        self.controls = NavigationControls(**values)
        return self.controls

    def set_controls(self, **values) -> None:
        for name, value in values.items():
            self.controls.set_value(name, value, user=False)

    def set_model(self, model) -> None:
        self.model = model

    def update(self, state, control=None, text: str | None = None) -> None:
        _check_topology(self.model, state)
        self.frames += 1

    def set_vessel(self, vertices, faces, **kwargs) -> None:
        return None

    def set_route(self, points, **kwargs) -> None:
        return None

    def set_target(self, point, **kwargs) -> None:
        return None

    def frame(self, bounds_m, **kwargs) -> None:
        pass

    def show(self, what: str, visible: bool) -> None:
        pass

    def clear_trail(self) -> None:
        pass

    def trail(self, rod: int = 0) -> np.ndarray:
        return np.zeros((0, 3))

    def close(self) -> None:
        pass

"""The navigation GUI's state as a plain object (no viser): what the viewer's widgets set and the
scene polls. :class:`warp_rods.viewer.viewers.ViewerViser` binds widgets to it; :class:`ViewerNull` hands
out one with its defaults so that scenes run headless unchanged."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np

MOTIONS = ("insert", "retract", "pause")


class NavigationControls:
    """The navigation GUI's current values, polled by the scene (the viewer never writes a State).

    Attributes:
        field_azimuth_deg, field_elevation_deg: direction of the manual uniform field [deg], world
            frame: azimuth from +x in the xy-plane, elevation out of it.
        field_mt: strength of the manual field [mT].
        motion: ``"insert"``, ``"retract"`` or ``"pause"``: the last motion button pressed.
        increment_mm: base advance per insertion increment [mm]; increments_per_s: increments per second.
        targets: names offered in the target dropdown; target: the selected one (or None).
        auto_steer: whether the scene's controller chooses the field (else the sliders / the gizmo).
        friction: wall friction coefficient μ [dimensionless].
        magnet_position [m] (3,), magnet_rotation (3, 3) local → world: the pose the user dragged the
            magnet to, None until dragged.
        pick_armed: the next click on the scene picks a target (the "Pick the target by a click"
            checkbox); the click's ray (origin [m], unit direction, world frame) is then
            :meth:`take_pick`'s, recorded as the change ``"pick"``.

    The scene reads the values, ``take_reset()`` / ``take_changes()`` once per loop, or registers
    callbacks (``on_reset``, ``on_target``, ``on_magnet_pose``, ``on_change``) that run on viser's
    thread. A headless scene gets the same object from :class:`ViewerNull` with its defaults.
    """

    def __init__(self, *, targets=(), target: str | None = None, field_mt: float = 20.0,
                 field_azimuth_deg: float = 0.0, field_elevation_deg: float = 0.0, motion: str = "pause",
                 increment_mm: float = 0.5, increments_per_s: float = 20.0, auto_steer: bool = True,
                 friction: float = 0.0, source: str = "uniform"):
        if motion not in MOTIONS:
            raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
        if source not in ("uniform", "magnet"):
            raise ValueError(f"source must be 'uniform' or 'magnet', got {source!r}")
        self.targets = [str(t) for t in targets]
        if target is not None and target not in self.targets:
            raise ValueError(f"target must be one of {self.targets}, got {target!r}")
        self.target = target if target is not None else (self.targets[0] if self.targets else None)
        self.field_mt, self.field_azimuth_deg, self.field_elevation_deg = float(field_mt), float(field_azimuth_deg), float(field_elevation_deg)
        self.motion, self.source = motion, source
        self.increment_mm, self.increments_per_s = float(increment_mm), float(increments_per_s)
        self.auto_steer, self.friction = bool(auto_steer), float(friction)
        self.magnet_position: np.ndarray | None = None
        self.magnet_rotation: np.ndarray | None = None
        self.pick_armed = False
        self._pick: tuple[np.ndarray, np.ndarray] | None = None
        self._lock = threading.Lock()
        self._reset = False
        self._changes: set[str] = set()
        self._callbacks: dict[str, list[Callable]] = {"reset": [], "target": [], "magnet_pose": [], "change": []}

    # -- what the scene polls ----------------------------------------------------------------
    @property
    def insert_requested(self) -> bool:
        return self.motion == "insert"

    @property
    def retract_requested(self) -> bool:
        return self.motion == "retract"

    @property
    def paused(self) -> bool:
        return self.motion == "pause"

    @property
    def increment_m(self) -> float:
        """Base advance per increment [m]."""
        return self.increment_mm * 1e-3

    @property
    def insertion_speed_m_s(self) -> float:
        return self.increment_m * self.increments_per_s

    def field_direction(self) -> np.ndarray:
        """Unit vector of the manual field (world frame) from azimuth and elevation."""
        phi, el = math.radians(self.field_azimuth_deg), math.radians(self.field_elevation_deg)
        return np.array([math.cos(el) * math.cos(phi), math.cos(el) * math.sin(phi), math.sin(el)])

    def field_vector(self) -> np.ndarray:
        """The manual uniform field B [T] (world frame)."""
        return self.field_mt * 1e-3 * self.field_direction()

    def take_reset(self) -> bool:
        """True once after each press of "Reset"."""
        with self._lock:
            pressed, self._reset = self._reset, False
        return pressed

    def take_changes(self) -> set[str]:
        """Names of the values the user changed since the last call."""
        with self._lock:
            changes, self._changes = self._changes, set()
        return changes

    # -- callbacks (run on viser's thread) ------------------------------------------------------
    def on_reset(self, fn: Callable[[], None]) -> Callable:
        self._callbacks["reset"].append(fn)
        return fn

    def on_target(self, fn: Callable[[str], None]) -> Callable:
        self._callbacks["target"].append(fn)
        return fn

    def on_magnet_pose(self, fn: Callable[[np.ndarray, np.ndarray], None]) -> Callable:
        """``fn(position [m] (3,), rotation (3, 3))`` whenever the user drags the magnet."""
        self._callbacks["magnet_pose"].append(fn)
        return fn

    def on_change(self, fn: Callable[[str, object], None]) -> Callable:
        """``fn(name, value)`` after every change the user makes."""
        self._callbacks["change"].append(fn)
        return fn

    # -- what the GUI calls (public so that tests and headless drivers can act like a user) -----
    def set_value(self, name: str, value, *, user: bool = True) -> None:
        """Set ``name`` to ``value``; ``user``: record it as a change and run the callbacks."""
        if name not in ("field_mt", "field_azimuth_deg", "field_elevation_deg", "motion", "increment_mm",
                        "increments_per_s", "target", "auto_steer", "friction"):
            raise ValueError(f"unknown control {name!r}")
        if name == "motion" and value not in MOTIONS:
            raise ValueError(f"motion must be one of {MOTIONS}, got {value!r}")
        if name == "target" and value not in self.targets:
            raise ValueError(f"target must be one of {self.targets}, got {value!r}")
        setattr(self, name, value)
        if not user:
            return
        with self._lock:
            self._changes.add(name)
        if name == "target":
            for fn in self._callbacks["target"]:
                fn(value)
        for fn in self._callbacks["change"]:
            fn(name, value)

    def press(self, motion: str) -> None:
        """What the Insert / Retract / Pause buttons do."""
        self.set_value("motion", motion)

    def pick(self, origin, direction) -> None:
        """What a click on the scene does while picking is armed: the ray from the camera through
        the clicked pixel, ``origin`` [m] and ``direction`` (world frame); disarms picking."""
        o, d = np.asarray(origin, float).reshape(3), np.asarray(direction, float).reshape(3)
        with self._lock:
            self._pick = (o, d)
            self.pick_armed = False
            self._changes.add("pick")
        for fn in self._callbacks["change"]:
            fn("pick", (o, d))

    def take_pick(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last click's ray (origin [m], direction), once; None if there was none."""
        with self._lock:
            ray, self._pick = self._pick, None
        return ray

    def request_reset(self) -> None:
        """What the Reset button does."""
        with self._lock:
            self._reset = True
            self._changes.add("reset")
        for fn in self._callbacks["reset"]:
            fn()

    def set_magnet_pose(self, position, rotation) -> None:
        """What dragging the magnet's gizmo does: ``position`` [m], ``rotation`` (3, 3)."""
        self.magnet_position = np.asarray(position, float).reshape(3).copy()
        self.magnet_rotation = np.asarray(rotation, float).reshape(3, 3).copy()
        with self._lock:
            self._changes.add("magnet_pose")
        for fn in self._callbacks["magnet_pose"]:
            fn(self.magnet_position.copy(), self.magnet_rotation.copy())


__all__ = ["MOTIONS", "NavigationControls"]

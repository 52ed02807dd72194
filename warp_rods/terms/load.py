"""Dead loads: constant forces on chosen nodes, U = −Σ_k F_k·x_{n_k} (linear in x: no Hessian).

A dead load keeps its magnitude and world-frame direction whatever the rod does (a weight hung on a
string, the tension a capstan test pulls against). The forces live in a device array that
:meth:`PointLoadTerm.set` overwrites in place, so a solver graph captured once stays valid when the
load changes between relaxations.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64, vec3
from ..validation import check_finite
from .base import Term

wp.set_module_options({"enable_backward": False})


@wp.kernel
def point_load_kernel(
    x: wp.array(dtype=vec3),
    nodes: wp.array(dtype=wp.int32),
    forces: wp.array(dtype=vec3),
    node_rod: wp.array(dtype=wp.int32),
    node_dof: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    with_grad: int,
    # outputs
    grad: wp.array(dtype=f64),
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
):
    k = wp.tid()
    n = nodes[k]
    rod = node_rod[n]
    if active[rod] == 0:
        return
    f = forces[k]
    en = -wp.dot(f, x[n])
    wp.atomic_add(energy, rod, en)
    wp.atomic_add(energy_abs, rod, wp.abs(en))
    if with_grad != 0:
        d = node_dof[n]
        for i in range(3):
            wp.atomic_add(grad, d + i, -f[i])


class PointLoadTerm(Term):
    """Constant forces [N], world frame, on chosen nodes (dead loads).

    Energy −Σ_k F_k·x_{n_k}, gradient −F_k on node n_k's position DOFs, no Hessian (linear).

    Args:
        model: the model the nodes belong to (the force array is allocated on its device).
        nodes: global node indices (K,) in the model's per-node numbering (rod r's node i is
            ``model.rod_slice(r).start + i``; :func:`tip_node` gives a rod's last node). A node may
            appear more than once (the forces add).
        forces: (K, 3) forces [N] in the world frame, or one 3-vector for every node (default zero).

    A force on a fixed node (the clamp) has no effect on the solve but enters the energy and
    :func:`warp_rods.analysis.measures.base_reaction` as an external load.
    """

    name = "point load"
    internal = False
    conservative = True

    def __init__(self, model, nodes, forces=None):
        try:
            idx = np.asarray(nodes)
        except Exception:  # pragma: no cover - numpy accepts nearly anything
            raise ValueError(f"nodes must be node indices, got {nodes!r}") from None
        idx = np.atleast_1d(idx)
        if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"nodes must be a non-empty 1D sequence of integer node indices in "
                             f"[0, {model.node_count - 1}], got {nodes!r}")
        bad = (idx < 0) | (idx >= model.node_count)
        if np.any(bad):
            raise ValueError(f"nodes must be node indices in [0, {model.node_count - 1}], got {int(idx[bad][0])}")
        self.node_count = int(idx.size)
        self.device = model.device
        self._nodes_np = idx.astype(np.int32)
        self.nodes = wp.array(self._nodes_np, dtype=wp.int32, device=model.device)
        self.forces = wp.zeros(self.node_count, dtype=vec3, device=model.device)
        if forces is not None:
            self.set(forces)

    def _check(self, forces) -> np.ndarray:
        try:
            f = np.asarray(forces, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"forces must be numeric (N), got {forces!r}") from None
        if f.shape == (3,):
            f = np.tile(f, (self.node_count, 1))
        if f.shape != (self.node_count, 3):
            raise ValueError(f"forces must be a 3-vector or a ({self.node_count}, 3) array in N, got shape {f.shape}")
        check_finite("forces", f)
        return f

    def set(self, forces) -> None:
        """Overwrite the forces in place [N], world frame: (K, 3) or one 3-vector for all nodes."""
        self.forces.assign(self._check(forces))

    def get(self) -> np.ndarray:
        """The current forces (K, 3) [N] (a copy)."""
        return self.forces.numpy().copy()

    def _launch(self, model, state, active, grad, energy, energy_abs, with_grad):
        wp.launch(
            point_load_kernel,
            dim=self.node_count,
            inputs=[state.x, self.nodes, self.forces, model.node_rod, model.node_dof, active, with_grad],
            outputs=[grad, energy, energy_abs],
            device=model.device,
        )

    def evaluate(self, model, state, control, out, active, hessian=True):
        self._launch(model, state, active, out.grad, out.energy, out.energy_abs, 1)

    def energy(self, model, state, control, energy, energy_abs, active):
        self._launch(model, state, active, energy, energy, energy_abs, 0)


def tip_node(model, rod: int = 0) -> int:
    """Global index of rod ``rod``'s last node (s = L)."""
    return model.rod_slice(rod).stop - 1


def base_node(model, rod: int = 0) -> int:
    """Global index of rod ``rod``'s first node (s = 0)."""
    return model.rod_slice(rod).start

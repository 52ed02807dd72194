"""Stretching: E = ½ E·A (ℓ/ℓ̄ − 1)² ℓ̄ per edge (ℓ current, ℓ̄ rest length).

Gradient with respect to the edge vector e: E·A (ℓ/ℓ̄ − 1) t. Hessian:
E·A/ℓ̄ t tᵀ + E·A (ℓ/ℓ̄ − 1)/ℓ (I − t tᵀ). Exact, so E·A can keep its physical value
(E·A·L²/(E·I) up to 1e8) in the implicit solver.
"""

from __future__ import annotations

import warp as wp

from .._types import f64, vec3
from .assembly import add_band
from .base import Term
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})


@wp.func
def stretch_energy_density(l: f64, l0: f64, k: f64):
    """E of one edge [J]: ½ E·A (ℓ/ℓ̄ − 1)² ℓ̄ (shared by the eval and energy-only kernels)."""
    strain = l / l0 - f64(1.0)
    return f64(0.5) * k * strain * strain * l0


@wp.kernel
def stretch_eval_kernel(
    x: wp.array(dtype=vec3),
    edge_rod: wp.array(dtype=wp.int32),
    edge_node: wp.array(dtype=wp.int32),
    node_dof: wp.array(dtype=wp.int32),
    rest_length: wp.array(dtype=f64),
    stiffness: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    hessian: int,
    # outputs
    grad: wp.array(dtype=f64),
    band: wp.array2d(dtype=f64),
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
):
    e = wp.tid()
    rod = edge_rod[e]
    if active[rod] == 0:
        return
    a = edge_node[e]
    ev = x[a + 1] - x[a]
    l = wp.length(ev)
    t = ev / l
    l0 = rest_length[e]
    k = stiffness[e]
    strain = l / l0 - f64(1.0)
    en = stretch_energy_density(l, l0, k)
    wp.atomic_add(energy, rod, en)
    wp.atomic_add(energy_abs, rod, en)
    g = t * (k * strain)
    da = node_dof[a]
    db = da + 4
    for i in range(3):
        wp.atomic_add(grad, da + i, -g[i])
        wp.atomic_add(grad, db + i, g[i])
    if hessian != 0:
        tt = wp.outer(t, t)
        K = tt * (k / l0) + (wp.identity(3, dtype=f64) - tt) * (k * strain / l)
        for i in range(3):
            for j in range(3):
                if j <= i:
                    add_band(band, da + i, da + j, K[i, j])
                    add_band(band, db + i, db + j, K[i, j])
                add_band(band, db + i, da + j, -K[i, j])


@wp.kernel
def stretch_energy_kernel(
    x: wp.array(dtype=vec3),
    edge_rod: wp.array(dtype=wp.int32),
    edge_node: wp.array(dtype=wp.int32),
    rest_length: wp.array(dtype=f64),
    stiffness: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    # outputs
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
):
    e = wp.tid()
    rod = edge_rod[e]
    if active[rod] == 0:
        return
    a = edge_node[e]
    en = stretch_energy_density(wp.length(x[a + 1] - x[a]), rest_length[e], stiffness[e])
    wp.atomic_add(energy, rod, en)
    wp.atomic_add(energy_abs, rod, en)


class StretchTerm(Term):
    """Axial stretching of every edge (always present)."""

    name = "stretch"
    internal = True

    def evaluate(self, model, state, control, out, active, hessian=True):
        launch(
            stretch_eval_kernel,
            dim=model.edge_count,
            inputs=[state.x, model.edge_rod, model.edge_node, model.node_dof, model.rest_length, model.stretch_stiffness, active,
                    int(hessian)],
            outputs=[out.grad, out.band, out.energy, out.energy_abs],
            device=model.device,
        )

    def energy(self, model, state, control, energy, energy_abs, active):
        launch(
            stretch_energy_kernel,
            dim=model.edge_count,
            inputs=[state.x, model.edge_rod, model.edge_node, model.rest_length, model.stretch_stiffness, active],
            outputs=[energy, energy_abs],
            device=model.device,
        )

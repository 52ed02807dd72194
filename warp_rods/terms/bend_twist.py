"""Bending and twisting of a discrete elastic rod (Bergou et al. 2008, 2010).

At node i between edges a = i−1 and b = i (or, at a clamp, between the clamp frame at s = 0 and
edge 0) with integration length l_i (Voronoi: (ℓ̄_a + ℓ̄_b)/2; ℓ̄_b/2 at the clamp):

* curvature binormal  κb = φ (t_a × t_b)/|t_a × t_b|, φ the turning angle between the edges
  (Bergou et al. use 2 tan(φ/2) instead; the angle removes their O(h²κ²/3) relative error in
  the bending moment, the largest discretisation error in the elastica benchmarks)
* material curvatures κ1 = κb·(m1_a + m1_b)/2, κ2 = κb·(m2_a + m2_b)/2 (about d1 and d2)
* twist               τ  = θ_b − θ_a + m_ref (reference twist)
* energy              E_i = [E·I1 (κ1−κ̄1)² + E·I2 (κ2−κ̄2)² + G·J (τ−τ̄)²] / (2 l_i)

The clamp is a virtual edge of zero length whose frame is the base frame: its bending term acts
exactly at s = 0 over half an edge, which keeps the scheme second order (a clamp that fixes the
first edge acts at s = h/2 and is first order).

The gradient is analytic (reference frames move by time-parallel transport, so the variation of
the directors is along t and drops out of κb·m). The Hessian is the analytic Jacobian of that
gradient over the stencil's intrinsic variables (e_a, e_b, θ_a, θ_b: 8, or 4 at the clamp, instead
of 11 DOFs), symmetrised (the antisymmetric part is the path dependence of parallel transport),
pulled back to the DOFs by the constant Jacobian of e = x_{i+1} − x_i (:mod:`.bend_twist_hessian`;
``BendTwistTerm(hessian="finite_difference")`` is the central-difference reference it replaced).
"""

from __future__ import annotations

import warp as wp

from .._types import f64, vec3, vec8
from ..rod.topology import NODE_CLAMP, NODE_END
from ..rod.launch import launch
from .base import Term
from .bend_twist_hessian import bend_twist_hessian, bend_twist_hessian_at  # noqa: F401
from .bend_twist_stencil import (  # noqa: F401  (re-exported: the stencil's funcs lived here)
    add_stencil_hessian,
    bend_twist_energy,
    bend_twist_energy_density,
    bend_twist_gradient,
    bend_twist_gradient_at,
    bend_twist_strain,
    gather_stencil,
    stencil_geometry,
    stencil_map,
    to_intrinsic,
    to_stencil,
)

wp.set_module_options({"enable_backward": False})

@wp.kernel
def bend_twist_eval_kernel(
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    node_rod: wp.array(dtype=wp.int32),
    node_edge: wp.array(dtype=wp.int32),
    node_kind: wp.array(dtype=wp.int32),
    node_dof: wp.array(dtype=wp.int32),
    voronoi_length: wp.array(dtype=f64),
    stiffness: wp.array(dtype=vec3),
    rest_strain: wp.array(dtype=vec3),
    active: wp.array(dtype=wp.int32),
    hessian: int,  # 0 none, 1 the analytic Hessian
    # outputs
    grad: wp.array(dtype=f64),
    band: wp.array2d(dtype=f64),
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
):
    n = wp.tid()
    kind = node_kind[n]
    if kind == NODE_END:
        return
    rod = node_rod[n]
    if active[rod] == 0:
        return
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, node_edge, x, theta, tangent, ref_d1, base_d1, base_tangent)
    mref = ref_twist[n]
    stiff = stiffness[n]
    rest = rest_strain[n]
    inv_l = f64(1.0) / voronoi_length[n]
    u = to_intrinsic(q)
    # the geometry (frames transported to u, directors, reference twist) once, for both
    ea, eb, la, lb, m1a, m2a, m1b, m2b, mref_u = stencil_geometry(u, t0, a10, t1, a11, mref)
    en, g8 = bend_twist_gradient_at(u, ea, eb, la, lb, m1a, m2a, m1b, m2b, mref_u, stiff, rest, inv_l)
    wp.atomic_add(energy, rod, en)
    wp.atomic_add(energy_abs, rod, en)
    base = node_dof[n] - 4
    kmin = int(0)
    vmin = int(0)
    if kind == NODE_CLAMP:
        # the clamp's e_a and θ_a are data, not functions of the DOFs: pull back only e_b, θ_b
        g8 = vec8(f64(0.0), f64(0.0), f64(0.0), g8[3], g8[4], g8[5], f64(0.0), g8[7])
        kmin = 4  # the ghost DOFs are not unknowns
        vmin = 3  # e_a and θ_a are the clamp's: only e_b and θ_b vary
    g = to_stencil(g8)
    for k in range(11):
        if wp.static(k) >= kmin:
            wp.atomic_add(grad, base + wp.static(k), g[wp.static(k)])
    if hessian != 0:
        # H_u over the intrinsic variables (8 at an interior node, 4 at the clamp), pulled back to
        # the stencil's DOFs: H_q = Jᵀ H_u J (J constant: e = x_{i+1} − x_i)
        h8 = bend_twist_hessian_at(u, ea, eb, la, lb, m1a, m2a, m1b, m2b, mref_u, stiff, rest, inv_l, vmin)
        add_stencil_hessian(h8, band, base, kmin)


@wp.kernel
def bend_twist_energy_kernel(
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    node_rod: wp.array(dtype=wp.int32),
    node_edge: wp.array(dtype=wp.int32),
    node_kind: wp.array(dtype=wp.int32),
    voronoi_length: wp.array(dtype=f64),
    stiffness: wp.array(dtype=vec3),
    rest_strain: wp.array(dtype=vec3),
    active: wp.array(dtype=wp.int32),
    # outputs
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
):
    n = wp.tid()
    kind = node_kind[n]
    if kind == NODE_END:
        return
    rod = node_rod[n]
    if active[rod] == 0:
        return
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, node_edge, x, theta, tangent, ref_d1, base_d1, base_tangent)
    en = bend_twist_energy(q, t0, a10, t1, a11, ref_twist[n], stiffness[n], rest_strain[n],
                           f64(1.0) / voronoi_length[n])
    wp.atomic_add(energy, rod, en)
    wp.atomic_add(energy_abs, rod, en)


@wp.kernel
def strain_kernel(
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    node_rod: wp.array(dtype=wp.int32),
    node_edge: wp.array(dtype=wp.int32),
    node_kind: wp.array(dtype=wp.int32),
    # outputs
    strain: wp.array(dtype=vec3),
):
    n = wp.tid()
    kind = node_kind[n]
    if kind == NODE_END:
        strain[n] = vec3()
        return
    rod = node_rod[n]
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, node_edge, x, theta, tangent, ref_d1, base_d1, base_tangent)
    strain[n] = bend_twist_strain(q, t0, a10, t1, a11, ref_twist[n])


def compute_strains(model, state, control, out: wp.array) -> None:
    """Write (κ1, κ2, τ) per node into ``out`` (integrated: curvature × l_i, twist angle)."""
    launch(
        strain_kernel,
        dim=model.node_count,
        inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, control.base_d1,
                control.base_tangent, model.node_rod, model.node_edge, model.node_kind],
        outputs=[out],
        device=model.device,
    )


class BendTwistTerm(Term):
    """Bending (anisotropic, with natural curvature) and twisting at every interior and clamp node."""

    name = "bend_twist"
    internal = True

    def __init__(self, hessian: str = "analytic"):
        if hessian not in ("analytic", "finite_difference"):
            raise ValueError(f"hessian must be 'analytic' or 'finite_difference', got {hessian!r}")
        #: "analytic" (closed form) or "finite_difference" (central differences of the gradient)
        self.hessian = hessian

    def evaluate(self, model, state, control, out, active, hessian=True):
        fd = hessian and self.hessian == "finite_difference"
        common = [state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, control.base_d1,
                  control.base_tangent, model.node_rod, model.node_edge, model.node_kind, model.node_dof,
                  model.voronoi_length, model.bend_twist_stiffness, model.rest_strain, active]
        launch(bend_twist_eval_kernel, dim=model.node_count, inputs=[*common, int(hessian and not fd)],
               outputs=[out.grad, out.band, out.energy, out.energy_abs], device=model.device)
        if fd:
            from .bend_twist_fd import bend_twist_fd_hessian_kernel  # its own module: never built unless used

            launch(bend_twist_fd_hessian_kernel, dim=model.node_count, inputs=common, outputs=[out.band],
                   device=model.device)

    def energy(self, model, state, control, energy, energy_abs, active):
        launch(
            bend_twist_energy_kernel,
            dim=model.node_count,
            inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, control.base_d1,
                    control.base_tangent, model.node_rod, model.node_edge, model.node_kind, model.voronoi_length,
                    model.bend_twist_stiffness, model.rest_strain, active],
            outputs=[energy, energy_abs],
            device=model.device,
        )

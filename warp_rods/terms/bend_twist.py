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
the directors is along t and drops out of κb·m). The Hessian is the symmetrised central difference
of the analytic gradient over the 11 stencil DOFs, with the reference frames transported to each
perturbed configuration: the symmetric part is the exact Hessian of the energy in these
coordinates to O(ε²) (the antisymmetric part, from the path dependence of parallel transport, is
discarded).
"""

from __future__ import annotations

import warp as wp

from .._types import f64, mat11, vec3, vec11
from ..frames import material_d1, material_d2, orthonormalize, parallel_transport, reference_twist
from ..model import NODE_CLAMP, NODE_END
from .assembly import add_band

wp.set_module_options({"enable_backward": False})

#: Relative finite-difference step of the Hessian (positions: × l_i; twists: rad). Balances the
#: O(ε²) truncation (~1e-10 relative) against round-off (~1e-11 relative) in float64.
FD_STEP = wp.constant(wp.float64(1.0e-5))


@wp.func
def stencil_geometry(q: vec11, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64):
    """Edges, unit tangents, material directors and reference twist of a stencil at DOFs ``q``.

    The stored frames (t0, a10), (t1, a11) are transported to the tangents of ``q``.
    """
    xa = vec3(q[0], q[1], q[2])
    xb = vec3(q[4], q[5], q[6])
    xc = vec3(q[8], q[9], q[10])
    ea = xb - xa
    eb = xc - xb
    la = wp.length(ea)
    lb = wp.length(eb)
    ta = ea / la
    tb = eb / lb
    r1a = orthonormalize(parallel_transport(t0, ta, a10), ta)
    r1b = orthonormalize(parallel_transport(t1, tb, a11), tb)
    r2a = wp.cross(ta, r1a)
    r2b = wp.cross(tb, r1b)
    m1a = material_d1(r1a, r2a, q[3])
    m2a = material_d2(r1a, r2a, q[3])
    m1b = material_d1(r1b, r2b, q[7])
    m2b = material_d2(r1b, r2b, q[7])
    mref = reference_twist(ta, r1a, tb, r1b, mref_old)
    return ea, eb, la, lb, m1a, m2a, m1b, m2b, mref


@wp.func
def angle_over_sine(c: f64, s: f64):
    """w = φ/sin φ and h = (sin φ − φ cos φ)/sin³ φ for the turning angle φ = atan2(s, c).

    Both are smooth at φ = 0 (w → 1, h → 1/3); series there avoid 0/0.
    """
    phi = wp.atan2(s, c)
    w = f64(1.0)
    h = f64(1.0) / f64(3.0)
    if phi > f64(1.0e-4):
        w = phi / s
        h = (s - phi * c) / (s * s * s)
    else:
        p2 = phi * phi
        w = f64(1.0) + p2 / f64(6.0)
        h = f64(1.0) / f64(3.0) + p2 * f64(2.0) / f64(15.0)
    return w, h


@wp.func
def bend_twist_strain(q: vec11, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64):
    """(κ1, κ2, τ): integrated material curvatures and twist at the stencil's node."""
    ea, eb, la, lb, m1a, m2a, m1b, m2b, mref = stencil_geometry(q, t0, a10, t1, a11, mref_old)
    ta = ea / la
    tb = eb / lb
    u = wp.cross(ta, tb)
    w, h = angle_over_sine(wp.dot(ta, tb), wp.length(u))
    kb = u * w
    k1 = f64(0.5) * wp.dot(kb, m1a + m1b)
    k2 = f64(0.5) * wp.dot(kb, m2a + m2b)
    return vec3(k1, k2, q[7] - q[3] + mref)


@wp.func
def bend_twist_energy(q: vec11, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64,
                      stiff: vec3, rest: vec3, inv_l: f64):
    s = bend_twist_strain(q, t0, a10, t1, a11, mref_old) - rest
    return f64(0.5) * inv_l * (stiff[0] * s[0] * s[0] + stiff[1] * s[1] * s[1] + stiff[2] * s[2] * s[2])


@wp.func
def bend_twist_gradient(q: vec11, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64,
                        stiff: vec3, rest: vec3, inv_l: f64):
    """Energy and its gradient with respect to the 11 stencil DOFs [x_a, θ_a, x_b, θ_b, x_c]."""
    ea, eb, la, lb, m1a, m2a, m1b, m2b, mref = stencil_geometry(q, t0, a10, t1, a11, mref_old)
    ta = ea / la
    tb = eb / lb
    u = wp.cross(ta, tb)
    c = wp.dot(ta, tb)
    w, h = angle_over_sine(c, wp.length(u))
    kb = u * w
    v1 = (m1a + m1b) * f64(0.5)
    v2 = (m2a + m2b) * f64(0.5)
    k1 = wp.dot(kb, v1)
    k2 = wp.dot(kb, v2)
    tw = q[7] - q[3] + mref
    s1 = k1 - rest[0]
    s2 = k2 - rest[1]
    st = tw - rest[2]
    en = f64(0.5) * inv_l * (stiff[0] * s1 * s1 + stiff[1] * s2 * s2 + stiff[2] * st * st)
    c1 = stiff[0] * s1 * inv_l
    c2 = stiff[1] * s2 * inv_l
    ct = stiff[2] * st * inv_l
    # κb = w u with u = t_a × t_b, w = φ/sin φ:  δ(κb·v) = w δ(u·v) − h (u·v) δc,  c = t_a·t_b
    # ∇_{e_a}(u·v) = P_a (t_b × v)/ℓ_a,  ∇_{e_b}(u·v) = P_b (v × t_a)/ℓ_b,
    # ∇_{e_a} c = P_a t_b/ℓ_a,  ∇_{e_b} c = P_b t_a/ℓ_b   (P = I − t tᵀ)
    vv = v1 * c1 + v2 * c2  # combined: Σ_k c_k ∇(κb·v_k) = ∇(κb·vv) with vv fixed
    uv = wp.dot(u, vv)
    ga = wp.cross(tb, vv) * w - tb * (h * uv)
    gb = wp.cross(vv, ta) * w - ta * (h * uv)
    g_ea = (ga - ta * wp.dot(ta, ga)) / la
    g_eb = (gb - tb * wp.dot(tb, gb)) / lb
    # reference twist (Bergou et al. 2010): ∂m_ref/∂e = κb_tan/(2ℓ), κb_tan = 2 t_a × t_b/(1 + c),
    # a property of parallel transport, independent of the curvature measure used for bending
    kbt = u * (f64(2.0) / (f64(1.0) + c))
    g_ea = g_ea + kbt * (f64(0.5) * ct / la)
    g_eb = g_eb + kbt * (f64(0.5) * ct / lb)
    g_tha = f64(0.5) * (c1 * wp.dot(kb, m2a) - c2 * wp.dot(kb, m1a)) - ct
    g_thb = f64(0.5) * (c1 * wp.dot(kb, m2b) - c2 * wp.dot(kb, m1b)) + ct
    g = vec11()
    for k in range(3):
        g[k] = -g_ea[k]
        g[4 + k] = g_ea[k] - g_eb[k]
        g[8 + k] = g_eb[k]
    g[3] = g_tha
    g[7] = g_thb
    return en, g


@wp.func
def gather_stencil(
    n: int,
    rod: int,
    kind: int,
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
):
    """DOFs and stored frames of node n's stencil; at a clamp the first edge is the base frame
    (a ghost node at x_0 − t_c, twist 0)."""
    eb = n - rod
    xb = x[n]
    xc = x[n + 1]
    xa = vec3()
    tha = f64(0.0)
    t0 = vec3()
    a10 = vec3()
    if kind == NODE_CLAMP:
        t0 = base_tangent[rod]
        a10 = base_d1[rod]
        xa = xb - t0
    else:
        xa = x[n - 1]
        tha = theta[eb - 1]
        t0 = tangent[eb - 1]
        a10 = ref_d1[eb - 1]
    q = vec11(xa[0], xa[1], xa[2], tha, xb[0], xb[1], xb[2], theta[eb], xc[0], xc[1], xc[2])
    return q, t0, a10, tangent[eb], ref_d1[eb]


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
    node_kind: wp.array(dtype=wp.int32),
    node_dof: wp.array(dtype=wp.int32),
    voronoi_length: wp.array(dtype=f64),
    stiffness: wp.array(dtype=vec3),
    rest_strain: wp.array(dtype=vec3),
    active: wp.array(dtype=wp.int32),
    hessian: int,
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
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, x, theta, tangent, ref_d1, base_d1, base_tangent)
    mref = ref_twist[n]
    stiff = stiffness[n]
    rest = rest_strain[n]
    vor = voronoi_length[n]
    inv_l = f64(1.0) / vor
    en, g = bend_twist_gradient(q, t0, a10, t1, a11, mref, stiff, rest, inv_l)
    wp.atomic_add(energy, rod, en)
    wp.atomic_add(energy_abs, rod, en)
    base = node_dof[n] - 4
    kmin = int(0)
    if kind == NODE_CLAMP:
        kmin = 4  # the ghost DOFs are not unknowns
    for k in range(kmin, 11):
        wp.atomic_add(grad, base + k, g[k])
    if hessian != 0:
        h = mat11()
        for k in range(kmin, 11):
            step = FD_STEP
            if k != 3 and k != 7:
                step = FD_STEP * vor
            qp = q
            qp[k] = q[k] + step
            ep, gp = bend_twist_gradient(qp, t0, a10, t1, a11, mref, stiff, rest, inv_l)
            qm = q
            qm[k] = q[k] - step
            em, gm = bend_twist_gradient(qm, t0, a10, t1, a11, mref, stiff, rest, inv_l)
            for i in range(11):
                h[i, k] = (gp[i] - gm[i]) / (f64(2.0) * step)
        for i in range(kmin, 11):
            for j in range(kmin, i + 1):
                add_band(band, base + i, base + j, f64(0.5) * (h[i, j] + h[j, i]))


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
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, x, theta, tangent, ref_d1, base_d1, base_tangent)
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
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, x, theta, tangent, ref_d1, base_d1, base_tangent)
    strain[n] = bend_twist_strain(q, t0, a10, t1, a11, ref_twist[n])


def compute_strains(model, state, control, out: wp.array) -> None:
    """Write (κ1, κ2, τ) per node into ``out`` (integrated: curvature × l_i, twist angle)."""
    wp.launch(
        strain_kernel,
        dim=model.node_count,
        inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, control.base_d1,
                control.base_tangent, model.node_rod, model.node_kind],
        outputs=[out],
        device=model.device,
    )


class BendTwistTerm:
    """Bending (anisotropic, with natural curvature) and twisting at every interior and clamp node."""

    name = "bend_twist"

    def evaluate(self, model, state, control, out, active, hessian=True):
        wp.launch(
            bend_twist_eval_kernel,
            dim=model.node_count,
            inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, control.base_d1,
                    control.base_tangent, model.node_rod, model.node_kind, model.node_dof,
                    model.voronoi_length, model.bend_twist_stiffness, model.rest_strain, active, int(hessian)],
            outputs=[out.grad, out.band, out.energy, out.energy_abs],
            device=model.device,
        )

    def energy(self, model, state, control, energy, energy_abs, active):
        wp.launch(
            bend_twist_energy_kernel,
            dim=model.node_count,
            inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, control.base_d1,
                    control.base_tangent, model.node_rod, model.node_kind, model.voronoi_length,
                    model.bend_twist_stiffness, model.rest_strain, active],
            outputs=[energy, energy_abs],
            device=model.device,
        )

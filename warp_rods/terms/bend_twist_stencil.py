"""The bend–twist stencil of one node: its DOFs and intrinsic variables, geometry (edges, material
directors, reference twist), strains, energy and analytic gradient (see :mod:`.bend_twist` for the
model). Shared by the term's kernels and its Hessian (:mod:`.bend_twist_hessian`).
"""

from __future__ import annotations

import warp as wp

from .._types import f64, mat88, vec3, vec8, vec11
from ..rod.frames import material_d1, material_d2, orthonormalize, parallel_transport, reference_twist
from ..rod.topology import NODE_CLAMP
from .assembly import add_band

wp.set_module_options({"enable_backward": False})

@wp.func
def to_intrinsic(q: vec11):
    """Stencil DOFs [x_a, θ_a, x_b, θ_b, x_c] → intrinsic variables [e_a, e_b, θ_a, θ_b]
    (the energy is invariant under translation, so it depends on the edges only)."""
    return vec8(q[4] - q[0], q[5] - q[1], q[6] - q[2], q[8] - q[4], q[9] - q[5], q[10] - q[6], q[3], q[7])


@wp.func
def to_stencil(g: vec8):
    """Pull a gradient over [e_a, e_b, θ_a, θ_b] back to the 11 stencil DOFs (Jᵀ g)."""
    out = vec11()
    for k in range(3):
        out[k] = -g[k]
        out[4 + k] = g[k] - g[3 + k]
        out[8 + k] = g[3 + k]
    out[3] = g[6]
    out[7] = g[7]
    return out


@wp.func
def stencil_map(i: int):
    """Row i of the Jacobian ∂u/∂q as up to two (variable, coefficient) pairs (−1: none)."""
    if i < 3:
        return i, f64(-1.0), -1, f64(0.0)
    if i == 3:
        return 6, f64(1.0), -1, f64(0.0)
    if i < 7:
        return i - 4, f64(1.0), i - 1, f64(-1.0)
    if i == 7:
        return 7, f64(1.0), -1, f64(0.0)
    return i - 5, f64(1.0), -1, f64(0.0)


@wp.func
def stencil_geometry(u: vec8, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64):
    """Edge lengths, material directors and reference twist at intrinsic variables ``u``.

    The stored frames (t0, a10), (t1, a11) are transported to the tangents of ``u``.
    """
    ea = vec3(u[0], u[1], u[2])
    eb = vec3(u[3], u[4], u[5])
    la = wp.length(ea)
    lb = wp.length(eb)
    ta = ea / la
    tb = eb / lb
    r1a = orthonormalize(parallel_transport(t0, ta, a10), ta)
    r1b = orthonormalize(parallel_transport(t1, tb, a11), tb)
    r2a = wp.cross(ta, r1a)
    r2b = wp.cross(tb, r1b)
    m1a = material_d1(r1a, r2a, u[6])
    m2a = material_d2(r1a, r2a, u[6])
    m1b = material_d1(r1b, r2b, u[7])
    m2b = material_d2(r1b, r2b, u[7])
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
    ea, eb, la, lb, m1a, m2a, m1b, m2b, mref = stencil_geometry(to_intrinsic(q), t0, a10, t1, a11, mref_old)
    ta = ea / la
    tb = eb / lb
    u = wp.cross(ta, tb)
    w, h = angle_over_sine(wp.dot(ta, tb), wp.length(u))
    kb = u * w
    k1 = f64(0.5) * wp.dot(kb, m1a + m1b)
    k2 = f64(0.5) * wp.dot(kb, m2a + m2b)
    return vec3(k1, k2, q[7] - q[3] + mref)


@wp.func
def bend_twist_energy_density(s: vec3, stiff: vec3, inv_l: f64):
    """E at one node [J] from the strain minus rest strain ``s`` (shared by the eval and
    energy-only kernels): [E·I1 s1² + E·I2 s2² + G·J s3²] / (2 l)."""
    return f64(0.5) * inv_l * (stiff[0] * s[0] * s[0] + stiff[1] * s[1] * s[1] + stiff[2] * s[2] * s[2])


@wp.func
def bend_twist_energy(q: vec11, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64,
                      stiff: vec3, rest: vec3, inv_l: f64):
    """Energy only (line searches)."""
    return bend_twist_energy_density(bend_twist_strain(q, t0, a10, t1, a11, mref_old) - rest, stiff, inv_l)


@wp.func
def bend_twist_gradient(u: vec8, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64,
                        stiff: vec3, rest: vec3, inv_l: f64):
    """Energy and its gradient with respect to the intrinsic variables [e_a, e_b, θ_a, θ_b]."""
    ea, eb, la, lb, m1a, m2a, m1b, m2b, mref = stencil_geometry(u, t0, a10, t1, a11, mref_old)
    return bend_twist_gradient_at(u, ea, eb, la, lb, m1a, m2a, m1b, m2b, mref, stiff, rest, inv_l)


@wp.func
def bend_twist_gradient_at(u: vec8, ea: vec3, eb: vec3, la: f64, lb: f64, m1a: vec3, m2a: vec3, m1b: vec3,
                           m2b: vec3, mref: f64, stiff: vec3, rest: vec3, inv_l: f64):
    """:func:`bend_twist_gradient` from the stencil's geometry (:func:`stencil_geometry`), so that
    the eval kernel computes it once for the gradient and the Hessian."""
    ta = ea / la
    tb = eb / lb
    n_ab = wp.cross(ta, tb)
    c = wp.dot(ta, tb)
    w, h = angle_over_sine(c, wp.length(n_ab))
    kb = n_ab * w
    v1 = (m1a + m1b) * f64(0.5)
    v2 = (m2a + m2b) * f64(0.5)
    k1 = wp.dot(kb, v1)
    k2 = wp.dot(kb, v2)
    tw = u[7] - u[6] + mref
    s1 = k1 - rest[0]
    s2 = k2 - rest[1]
    st = tw - rest[2]
    en = bend_twist_energy_density(vec3(s1, s2, st), stiff, inv_l)
    c1 = stiff[0] * s1 * inv_l
    c2 = stiff[1] * s2 * inv_l
    ct = stiff[2] * st * inv_l
    # κb = w n with n = t_a × t_b, w = φ/sin φ:  δ(κb·v) = w δ(n·v) − h (n·v) δc,  c = t_a·t_b
    # ∇_{e_a}(n·v) = P_a (t_b × v)/ℓ_a,  ∇_{e_b}(n·v) = P_b (v × t_a)/ℓ_b,
    # ∇_{e_a} c = P_a t_b/ℓ_a,  ∇_{e_b} c = P_b t_a/ℓ_b   (P = I − t tᵀ)
    vv = v1 * c1 + v2 * c2  # combined: Σ_k c_k ∇(κb·v_k) = ∇(κb·vv) with vv fixed
    uv = wp.dot(n_ab, vv)
    ga = wp.cross(tb, vv) * w - tb * (h * uv)
    gb = wp.cross(vv, ta) * w - ta * (h * uv)
    g_ea = (ga - ta * wp.dot(ta, ga)) / la
    g_eb = (gb - tb * wp.dot(tb, gb)) / lb
    # reference twist (Bergou et al. 2010): ∂m_ref/∂e = κb_tan/(2ℓ), κb_tan = 2 t_a × t_b/(1 + c),
    # a property of parallel transport, independent of the curvature measure used for bending
    kbt = n_ab * (f64(2.0) / (f64(1.0) + c))
    g_ea = g_ea + kbt * (f64(0.5) * ct / la)
    g_eb = g_eb + kbt * (f64(0.5) * ct / lb)
    g_tha = f64(0.5) * (c1 * wp.dot(kb, m2a) - c2 * wp.dot(kb, m1a)) - ct
    g_thb = f64(0.5) * (c1 * wp.dot(kb, m2b) - c2 * wp.dot(kb, m1b)) + ct
    g = vec8(g_ea[0], g_ea[1], g_ea[2], g_eb[0], g_eb[1], g_eb[2], g_tha, g_thb)
    return en, g


@wp.func
def gather_stencil(
    n: int,
    rod: int,
    kind: int,
    node_edge: wp.array(dtype=wp.int32),
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
):
    """DOFs and stored frames of node n's stencil; at a clamp the first edge is the base frame
    (a ghost node at x_0 − t_c, twist 0)."""
    eb = node_edge[n]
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


def _pull_back_terms(i: int, j: int):
    """H_q[i, j] = Σ c·H_u[a, b] of the constant Jacobian ∂u/∂q (:func:`stencil_map`) as a tuple of
    (sign, a, b), in the order the products were summed before (so the sums are bitwise the same)."""
    def smap(k):
        if k < 3:
            return ((k, -1.0),)
        if k == 3:
            return ((6, 1.0),)
        if k < 7:
            return ((k - 4, 1.0), (k - 1, -1.0))
        if k == 7:
            return ((7, 1.0),)
        return ((k - 5, 1.0),)
    return tuple((ci * cj, a, b) for a, ci in smap(i) for b, cj in smap(j))


#: The pull-back's terms per lower-triangle entry (i ≥ j) of the 11×11 stencil Hessian: Python data
#: read by ``wp.static`` so every index and sign is a constant of the unrolled loops.
_PULL_BACK = tuple(tuple(_pull_back_terms(i, j) for j in range(i + 1)) for i in range(11))


@wp.func
def add_stencil_hessian(h8: mat88, band: wp.array2d(dtype=f64), base: int, kmin: int):
    """Add H_q = Jᵀ H_u J (J = ∂u/∂q: e = x_{i+1} − x_i, constant) of one stencil to the band, rows and
    columns from ``kmin`` on (4 at a clamp: the ghost DOFs are not unknowns).

    Unrolled over the 66 lower-triangle entries with constant indices and signs (was: a runtime
    double loop over :func:`stencil_map` with products of ±1 coefficients, ~60 % of the kernel)."""
    for i in range(11):
        if wp.static(i) >= kmin:
            for j in range(wp.static(i + 1)):
                if wp.static(j) >= kmin:
                    v = f64(0.0)
                    for t in range(wp.static(len(_PULL_BACK[i][j]))):
                        h = h8[wp.static(_PULL_BACK[i][j][t][1]), wp.static(_PULL_BACK[i][j][t][2])]
                        if wp.static(t == 0):
                            if wp.static(_PULL_BACK[i][j][t][0] > 0.0):
                                v = h
                            else:
                                v = -h
                        elif wp.static(_PULL_BACK[i][j][t][0] > 0.0):
                            v = v + h
                        else:
                            v = v - h
                    add_band(band, base + wp.static(i), base + wp.static(j), v)

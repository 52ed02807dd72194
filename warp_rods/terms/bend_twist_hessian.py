"""Hessian of the bend–twist energy of one stencil over its intrinsic variables u = [e_a, e_b, θ_a, θ_b].

The gradient g(u) of :func:`~.bend_twist_stencil.bend_twist_gradient` is written for reference
frames that move by time-parallel transport from the current configuration: the variation of a
director is δm = −t (m·δt) (+ the twist rotation). The Hessian is the Jacobian of that gradient,
symmetrised: its antisymmetric part is the holonomy of parallel transport (transport along two
paths to the same tangent differs by a rotation about t), which no symmetric Hessian can hold.

:func:`bend_twist_hessian` differentiates g in closed form (forward mode, one direction per
intrinsic variable, reusing the stencil's geometry: no transport, trigonometry or square root per
direction); :func:`bend_twist_hessian_fd` is the central difference of g it replaces (16 gradient
evaluations), kept as the reference the analytic one is tested against (``tests/test_hessians.py``).

Notation (all at the stencil's node): t_a, t_b unit tangents, c = t_a·t_b, n = t_a × t_b,
φ = atan2(|n|, c), κb = w n with w = φ/sin φ, h = −dw/dc, k = d²w/dc²; material directors m1, m2
per edge, v_k = (m_k,a + m_k,b)/2, κ_k = κb·v_k, twist τ = θ_b − θ_a + m_ref with
δm_ref = κb_tan·(δt_a + δt_b)/2, κb_tan = 2n/(1 + c). For a direction δu: α = P_a δe_a/ℓ_a = δt_a,
β = P_b δe_b/ℓ_b = δt_b, σ = t_a·δe_a/ℓ_a, ρ = t_b·δe_b/ℓ_b (δ(1/ℓ) = −σ/ℓ).
"""

from __future__ import annotations

import warp as wp

from .._types import f64, mat88, vec3, vec8
from .bend_twist_stencil import angle_over_sine, bend_twist_gradient, stencil_geometry

wp.set_module_options({"enable_backward": False})

#: Relative central-difference step of the reference Hessian (positions: × l_i; twists: rad).
#: Balances the O(step²) truncation (~1e-10 relative) against round-off (~1e-11 relative).
FD_STEP = wp.constant(wp.float64(1.0e-5))


@wp.func
def angle_over_sine_curvature(c: f64, s: f64):
    """k = d²w/dc² = (φ sin²φ − 3 c sin φ + 3 φ c²)/sin⁵φ for w = φ/sin φ, φ = atan2(s, c).

    The numerator cancels to O(φ⁵) near φ = 0, so below φ = 0.05 the series
    4/15 + 6/35 φ² + 13/210 φ⁴ + 1153/69300 φ⁶ is used (truncation and cancellation both ≲ 1e-10).
    """
    phi = wp.atan2(s, c)
    if phi > f64(0.05):
        return (phi * s * s - f64(3.0) * c * s + f64(3.0) * phi * c * c) / (s * s * s * s * s)
    p2 = phi * phi
    return f64(4.0) / f64(15.0) + p2 * (f64(6.0) / f64(35.0) + p2 * (f64(13.0) / f64(210.0) + p2 * f64(1153.0) / f64(69300.0)))


@wp.func
def bend_twist_hessian(u: vec8, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64,
                       stiff: vec3, rest: vec3, inv_l: f64, vmin: int):
    """Symmetrised Jacobian of the analytic gradient over u (8×8). ``vmin = 3`` (clamp): the
    clamp's e_a, θ_a are data: their rows and columns are zero."""
    ea, eb, la, lb, m1a, m2a, m1b, m2b, mref = stencil_geometry(u, t0, a10, t1, a11, mref_old)
    return bend_twist_hessian_at(u, ea, eb, la, lb, m1a, m2a, m1b, m2b, mref, stiff, rest, inv_l, vmin)


@wp.func
def bend_twist_hessian_at(u: vec8, ea: vec3, eb: vec3, la: f64, lb: f64, m1a: vec3, m2a: vec3, m1b: vec3,
                          m2b: vec3, mref: f64, stiff: vec3, rest: vec3, inv_l: f64, vmin: int):
    """:func:`bend_twist_hessian` from the stencil's geometry (:func:`~.bend_twist_stencil.stencil_geometry`),
    shared with the gradient in the eval kernel."""
    ta = ea / la
    tb = eb / lb
    n = wp.cross(ta, tb)
    c = wp.dot(ta, tb)
    sn = wp.length(n)
    w, h = angle_over_sine(c, sn)
    k = angle_over_sine_curvature(c, sn)
    kb = n * w
    v1 = (m1a + m1b) * f64(0.5)
    v2 = (m2a + m2b) * f64(0.5)
    c1 = stiff[0] * (wp.dot(kb, v1) - rest[0]) * inv_l
    c2 = stiff[1] * (wp.dot(kb, v2) - rest[1]) * inv_l
    ct = stiff[2] * (u[7] - u[6] + mref - rest[2]) * inv_l
    vv = v1 * c1 + v2 * c2
    uv = wp.dot(n, vv)
    ga = wp.cross(tb, vv) * w - tb * (h * uv)
    gb = wp.cross(vv, ta) * w - ta * (h * uv)
    opc = f64(1.0) + c
    # reciprocals once: the columns below multiply by them (a division per vector component
    # and column, ~100 per stencil, was a large part of the kernel)
    inv_la = f64(1.0) / la
    inv_lb = f64(1.0) / lb
    two_opc = f64(2.0) / opc
    two_opc2 = two_opc / opc
    kbt = n * two_opc
    pga = ga - ta * wp.dot(ta, ga)
    pgb = gb - tb * wp.dot(tb, gb)
    g_ea = (pga + kbt * (f64(0.5) * ct)) * inv_la
    g_eb = (pgb + kbt * (f64(0.5) * ct)) * inv_lb
    jac = mat88()
    # One column per intrinsic variable, each specialised (wp.static) to what its direction moves:
    # an e_a direction moves t_a only (β = 0, no twist), an e_b direction t_b only, a twist no
    # tangent; terms that vanish by κb ⊥ t_a, t_b (κb·δm along t) or n ⊥ t are left out.
    kbm1a = wp.dot(kb, m1a)
    kbm2a = wp.dot(kb, m2a)
    kbm1b = wp.dot(kb, m1b)
    kbm2b = wp.dot(kb, m2b)
    huv = h * uv
    # Edge columns by directions in each edge's tangent plane: the column of a Cartesian δe_k is
    # linear in (α, σ) = ((δe − t (t·δe))/ℓ, t·δe/ℓ), and δe_k = t_k t + m1_k m1 + m2_k m2. Along t
    # (α = 0) only the length changes (the column is −g_e/ℓ in the edge's own rows); along m1, m2
    # (σ = 0) the full forward-mode column. Two full columns per edge instead of three.
    dirs = mat88()  # columns 0…3: along m1a/ℓa, m2a/ℓa (edge a), m1b/ℓb, m2b/ℓb (edge b)
    for dcol in range(4):
        al = m1a * inv_la  # the moving tangent's rate (α or β)
        if wp.static(dcol == 1):
            al = m2a * inv_la
        elif wp.static(dcol == 2):
            al = m1b * inv_lb
        elif wp.static(dcol == 3):
            al = m2b * inv_lb
        dn = vec3()
        dc = f64(0.0)
        dv1 = vec3()
        dv2 = vec3()
        if wp.static(dcol < 2):
            dn = wp.cross(al, tb)
            dc = wp.dot(al, tb)
            dv1 = ta * (f64(-0.5) * wp.dot(m1a, al))
            dv2 = ta * (f64(-0.5) * wp.dot(m2a, al))
        else:
            dn = wp.cross(ta, al)
            dc = wp.dot(ta, al)
            dv1 = tb * (f64(-0.5) * wp.dot(m1b, al))
            dv2 = tb * (f64(-0.5) * wp.dot(m2b, al))
        dw = -h * dc
        dh = -k * dc
        dkb = n * dw + dn * w
        # κb·δv = 0 (δv along the moving tangent, κb ⊥ it)
        dc1 = stiff[0] * wp.dot(dkb, v1) * inv_l
        dc2 = stiff[1] * wp.dot(dkb, v2) * inv_l
        dct = stiff[2] * f64(0.5) * wp.dot(kbt, al) * inv_l
        dvv = v1 * dc1 + dv1 * c1 + v2 * dc2 + dv2 * c2
        # n·δv = 0 likewise
        duv = wp.dot(dn, vv) + wp.dot(n, v1 * dc1 + v2 * dc2)
        dhuv = dh * uv + h * duv
        dga = wp.cross(tb, dvv) * w + wp.cross(tb, vv) * dw - tb * dhuv
        dgb = wp.cross(dvv, ta) * w + wp.cross(vv, ta) * dw - ta * dhuv
        if wp.static(dcol < 2):
            dgb = dgb + wp.cross(vv, al) * w - al * huv
        else:
            dga = dga + wp.cross(al, vv) * w - al * huv
        dpga = dga - ta * wp.dot(ta, dga)
        dpgb = dgb - tb * wp.dot(tb, dgb)
        if wp.static(dcol < 2):
            dpga = dpga - al * wp.dot(ta, ga) - ta * wp.dot(al, ga)
        else:
            dpgb = dpgb - al * wp.dot(tb, gb) - tb * wp.dot(al, gb)
        dkbt = dn * two_opc - n * (dc * two_opc2)
        dside = kbt * (f64(0.5) * dct) + dkbt * (f64(0.5) * ct)
        dg_ea = (dpga + dside) * inv_la
        dg_eb = (dpgb + dside) * inv_lb
        for r in range(3):
            dirs[r, dcol] = dg_ea[r]
            dirs[3 + r, dcol] = dg_eb[r]
        # κb·δm = 0: only δκb and δc_k enter the twist rows
        dirs[6, dcol] = f64(0.5) * (dc1 * kbm2a + c1 * wp.dot(dkb, m2a) - dc2 * kbm1a - c2 * wp.dot(dkb, m1a)) - dct
        dirs[7, dcol] = f64(0.5) * (dc1 * kbm2b + c1 * wp.dot(dkb, m2b) - dc2 * kbm1b - c2 * wp.dot(dkb, m1b)) + dct
    # the Cartesian columns (at a clamp those of e_a are zeroed with their rows by symmetrize_stencil)
    for kk in range(3):
        for r in range(8):
            jac[r, kk] = dirs[r, 0] * m1a[kk] + dirs[r, 1] * m2a[kk]
            jac[r, 3 + kk] = dirs[r, 2] * m1b[kk] + dirs[r, 3] * m2b[kk]
        for r in range(3):
            jac[r, kk] = jac[r, kk] - g_ea[r] * (ta[kk] * inv_la)
            jac[3 + r, 3 + kk] = jac[3 + r, 3 + kk] - g_eb[r] * (tb[kk] * inv_lb)
    for col in range(6, 8):
        if not (vmin == 3 and col == 6):
            # a twist direction: no tangent moves (δn = δc = δκb = 0); δm1 = m2, δm2 = −m1 on its edge
            sgn = f64(-1.0)
            dv1 = m2a * f64(0.5)
            dv2 = m1a * f64(-0.5)
            if wp.static(col == 7):
                sgn = f64(1.0)
                dv1 = m2b * f64(0.5)
                dv2 = m1b * f64(-0.5)
            dc1 = stiff[0] * wp.dot(kb, dv1) * inv_l
            dc2 = stiff[1] * wp.dot(kb, dv2) * inv_l
            dct = stiff[2] * sgn * inv_l
            dvv = v1 * dc1 + dv1 * c1 + v2 * dc2 + dv2 * c2
            duv = wp.dot(n, dvv)
            dga = wp.cross(tb, dvv) * w - tb * (h * duv)
            dgb = wp.cross(dvv, ta) * w - ta * (h * duv)
            dside = kbt * (f64(0.5) * dct)
            dg_ea = (dga - ta * wp.dot(ta, dga) + dside) * inv_la
            dg_eb = (dgb - tb * wp.dot(tb, dgb) + dside) * inv_lb
            dg_tha = f64(0.5) * (dc1 * kbm2a - dc2 * kbm1a) - dct
            dg_thb = f64(0.5) * (dc1 * kbm2b - dc2 * kbm1b) + dct
            if wp.static(col == 6):
                dg_tha = dg_tha - f64(0.5) * (c1 * kbm1a + c2 * kbm2a)  # κb·δm on edge a
            else:
                dg_thb = dg_thb - f64(0.5) * (c1 * kbm1b + c2 * kbm2b)
            for r in range(3):
                jac[r, col] = dg_ea[r]
                jac[3 + r, col] = dg_eb[r]
            jac[6, col] = dg_tha
            jac[7, col] = dg_thb
    return symmetrize_stencil(jac, vmin)


@wp.func
def symmetrize_stencil(jac: mat88, vmin: int):
    """(J + Jᵀ)/2; at a clamp (vmin = 3) the rows and columns of e_a, θ_a are zero.

    Unrolled with constant indices (the runtime double loop with a per-entry clamp test cost
    about as much as a fifth of the Jacobian itself)."""
    out = mat88()
    for i in range(8):
        for j in range(wp.static(i + 1)):
            sym = f64(0.5) * (jac[wp.static(i), wp.static(j)] + jac[wp.static(j), wp.static(i)])
            out[wp.static(i), wp.static(j)] = sym
            out[wp.static(j), wp.static(i)] = sym
    if vmin == 3:
        for i in range(8):
            for k in range(4):
                out[wp.static(i), wp.static((0, 1, 2, 6)[k])] = f64(0.0)
                out[wp.static((0, 1, 2, 6)[k]), wp.static(i)] = f64(0.0)
    return out


@wp.func
def bend_twist_hessian_fd(u: vec8, t0: vec3, a10: vec3, t1: vec3, a11: vec3, mref_old: f64,
                          stiff: vec3, rest: vec3, inv_l: f64, vor: f64, vmin: int):
    """Reference: central differences of the analytic gradient over u (frames transported to each
    perturbed configuration), symmetrised. Step FD_STEP·l_i for edges, FD_STEP rad for twists."""
    jac = mat88()
    for col in range(8):
        if col >= vmin and not (vmin == 3 and col == 6):
            step = FD_STEP
            if col < 6:
                step = FD_STEP * vor
            up = u
            up[col] = u[col] + step
            ep, gp = bend_twist_gradient(up, t0, a10, t1, a11, mref_old, stiff, rest, inv_l)
            um = u
            um[col] = u[col] - step
            em, gm = bend_twist_gradient(um, t0, a10, t1, a11, mref_old, stiff, rest, inv_l)
            for i in range(8):
                jac[i, col] = (gp[i] - gm[i]) / (f64(2.0) * step)
    return symmetrize_stencil(jac, vmin)

"""Hessian of the magnetic energy of one edge where the field has no gradient (uniform fields, the
lagged torque-only model): U = −V m(e, θ)·B depends on the edge vector e = x_b − x_a and the twist
θ alone, so the Jacobian of the gradient needs only the columns θ and e (:mod:`.magnetic` pulls
them back to [x_a, θ, x_b], x_a entering as −e).

A column is linear in the direction's (α, σ) = ((δe − t (t·δe))/ℓ, t·δe/ℓ) and δe_k = m1_k m1 +
m2_k m2 + t_k t, so the three e columns are combined from two directions in the edge's tangent
plane (δe along m1, m2: α = m/ℓ, σ = 0) and one along t (α = 0, σ = 1/ℓ: only the length
scaling of the gradient), with one division per edge: ~25 % of the magnetic eval kernel at
N = 100 against three Cartesian forward-mode columns.
"""

from __future__ import annotations

import warp as wp

from .._types import f64, mat77, vec3

wp.set_module_options({"enable_backward": False})


@wp.func
def magnetic_hessian_e(l: f64, t: vec3, m1: vec3, m2: vec3, perp: vec3, b: vec3, mag: vec3, vol: f64):
    """Columns θ (3) and x_b (4–6) of the Jacobian of the gradient over [x_a, θ, x_b] (7×7; the
    x_a columns are left zero) at the edge's state: length ``l`` [m], tangent ``t``, directors
    ``m1``, ``m2``, ``perp`` = M1 m1 + M2 m2 [A/m], field ``b`` [T], magnetisation ``mag`` in the
    material frame [A/m], volume ``vol`` [m³]. Directors move by parallel transport: δm = −t (m·α)."""
    inv_l = f64(1.0) / l
    sc = -vol * inv_l
    tb = wp.dot(t, b)
    gcap = mag[2] * (b - t * tb) - perp * tb
    jac = mat77()
    # θ: δm1 = m2, δm2 = −m1, no tangent motion
    dperp = m2 * mag[0] - m1 * mag[1]
    dg_e = dperp * (-tb * sc)
    for k in range(3):
        jac[k, 3] = -dg_e[k]
        jac[4 + k, 3] = dg_e[k]
    jac[3, 3] = -vol * (mag[0] * wp.dot(-m1, b) - mag[1] * wp.dot(m2, b))
    # e along m1 and m2
    g_1 = vec3()
    g_2 = vec3()
    th_1 = f64(0.0)
    th_2 = f64(0.0)
    for d in range(2):
        al = m1 * inv_l
        if wp.static(d == 1):
            al = m2 * inv_l
        dm1 = t * (-wp.dot(m1, al))
        dm2 = t * (-wp.dot(m2, al))
        dp = dm1 * mag[0] + dm2 * mag[1]
        dtb = wp.dot(al, b)
        dgcap = (al * (-tb) - t * dtb) * mag[2] - dp * tb - perp * dtb
        dth_d = -vol * (mag[0] * wp.dot(dm2, b) - mag[1] * wp.dot(dm1, b))
        if wp.static(d == 0):
            g_1 = dgcap * sc
            th_1 = dth_d
        else:
            g_2 = dgcap * sc
            th_2 = dth_d
    g_t = gcap * (-inv_l * sc)  # e along t
    for kk in range(3):
        dge = g_1 * m1[kk] + g_2 * m2[kk] + g_t * t[kk]
        for k in range(3):
            jac[k, 4 + kk] = -dge[k]
            jac[4 + k, 4 + kk] = dge[k]
        jac[3, 4 + kk] = th_1 * m1[kk] + th_2 * m2[kk]
    return jac

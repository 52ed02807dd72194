"""Kernels of the rod–wall contact term (:mod:`warp_rods.terms.contact`): the barrier + friction
evaluation (energy, gradient, Hessian band per sample) and the lag of the friction normal."""

from __future__ import annotations

import warp as wp

from .._types import f64, mat33, vec3
from .assembly import add_band
from ..vessels._query import WallMesh, face_point, float32_radius
from .contact_barrier import wall_barrier
from .contact_ccd import INF
from .contact_geometry import sample_point
from .friction import friction_potential

wp.set_module_options({"enable_backward": False})


@wp.func
def add_sample(grad: wp.array(dtype=f64), band: wp.array2d(dtype=f64), da: int, s: f64, g: vec3, h: mat33,
               hessian: int):
    """Spread a sample's gradient g and Hessian h to its edge's nodes (weights 1 − s, s)."""
    wa = f64(1.0) - s
    for i in range(3):
        wp.atomic_add(grad, da + i, wa * g[i])
    if hessian != 0:
        for i in range(3):
            for j in range(i + 1):
                add_band(band, da + i, da + j, wa * wa * h[i, j])
    if s > f64(0.0):
        db = da + 4
        for i in range(3):
            wp.atomic_add(grad, db + i, s * g[i])
        if hessian != 0:
            for i in range(3):
                for j in range(3):
                    if j <= i:
                        add_band(band, db + i, db + j, s * s * h[i, j])
                    add_band(band, db + i, da + j, s * wa * h[i, j])


@wp.func
def in_free_ball(ball_center: wp.array(dtype=vec3), ball_radius: wp.array(dtype=f64), i: int, p: vec3):
    """p lies in sample i's free ball (:func:`contact_ball_kernel`): no wall face within r + ĝ of
    p, so its barrier is exactly 0 (what :func:`wall_barrier` returns there) without a query."""
    rb = ball_radius[i]
    return rb > f64(0.0) and wp.length(p - ball_center[i]) < rb


@wp.kernel
def contact_ball_kernel(
    wall: WallMesh,
    x: wp.array(dtype=vec3),
    sample_node: wp.array(dtype=wp.int32),
    sample_s: wp.array(dtype=f64),
    sample_edge: wp.array(dtype=wp.int32),
    edge_rod: wp.array(dtype=wp.int32),
    edge_radius: wp.array(dtype=f64),
    rod_dhat: wp.array(dtype=f64),
    margin: f64,  # × (r + ĝ)
    old_center: wp.array(dtype=vec3),
    old_radius: wp.array(dtype=f64),
    window: int,
    # outputs
    ball_center: wp.array(dtype=vec3),
    ball_radius: wp.array(dtype=f64),
):
    """Per sample at x: its free ball, centre c = the sample point and radius ρ = d − (r + ĝ) − ε,
    d the float64 distance to the nearest wall face (the float32 BVH's pick) (looked for within (1 + ``margin``)(r + ĝ); d ≥ that
    bound when none is found), ε a float32-rounding allowance. d is 1-Lipschitz, so any point p
    with |p − c| < ρ has every wall face farther than r + ĝ: its barrier is 0 and a straight path
    between two such points sweeps no wall (ρ ≤ 0: no ball). A sample still within ρ/2 of the
    centre of the ball it had, or of one of its ``window`` neighbours' on either side, keeps that
    ball (a ball is valid for any point in it); one still at (bitwise) the point where its last
    query found no ball is not queried again (the same answer)."""
    i = wp.tid()
    e = sample_edge[i]
    rod = edge_rod[e]
    p = sample_point(x, sample_node[i], sample_s[i])
    reach = edge_radius[e] + rod_dhat[rod]
    bound = reach * (f64(1.0) + margin)
    n = old_radius.shape[0]
    for k in range(2 * window + 1):
        j = i + wp.where(k % 2 == 0, k / 2, -(k + 1) / 2)  # i, i+1, i−1, i+2, ...
        if j >= 0 and j < n:
            rb = old_radius[j]
            if rb > f64(0.0) and wp.length(p - old_center[j]) < f64(0.5) * rb:
                # well inside its (or a neighbour's: the rod slid along itself) earlier ball: keep it
                ball_center[i] = old_center[j]
                ball_radius[i] = rb
                return
    c = old_center[i]
    if old_radius[i] == f64(0.0) and c[0] == p[0] and c[1] == p[1] and c[2] == p[2]:
        # the very point of this sample's last query, which gave no ball (begin_relax right after
        # begin_increment on the same state): the same query would give none again (a radius 0
        # that was never queried, the initial one, is merely no ball: always safe)
        ball_center[i] = p
        ball_radius[i] = f64(0.0)
        return
    # the float32 BVH's nearest face, its float64 distance d: within float32 rounding of the
    # nearest face's (ε covers it: 8 ulp of |p|, and a relative 1e-4)
    face = int(0)
    u = float(0.0)
    v = float(0.0)
    pf = wp.vec3(float(p[0]), float(p[1]), float(p[2]))
    d = bound
    if wp.mesh_query_point_no_sign(wall.mesh, pf, float32_radius(p, bound), face, u, v):
        q, region, k0, k1 = face_point(wall, face, p)
        d = wp.min(wp.length(p - q), bound)
    eps = f64(1.0e-4) * d + f64(1.0e-9) + f64(8.0 * 1.1920929e-7) * wp.length(p)
    ball_center[i] = p
    ball_radius[i] = wp.max(d - reach - eps, f64(0.0))


@wp.kernel
def contact_eval_kernel(
    wall: WallMesh,
    x: wp.array(dtype=vec3),
    x_ref: wp.array(dtype=vec3),
    sample_node: wp.array(dtype=wp.int32),
    sample_s: wp.array(dtype=f64),
    sample_w: wp.array(dtype=f64),
    sample_edge: wp.array(dtype=wp.int32),
    edge_rod: wp.array(dtype=wp.int32),
    edge_radius: wp.array(dtype=f64),
    node_dof: wp.array(dtype=wp.int32),
    rod_dhat: wp.array(dtype=f64),
    rod_kappa: wp.array(dtype=f64),
    rod_eps: wp.array(dtype=f64),
    lam: wp.array(dtype=f64),
    lag_normal: wp.array(dtype=vec3),
    mu: f64,
    active: wp.array(dtype=wp.int32),
    ball_center: wp.array(dtype=vec3),
    ball_radius: wp.array(dtype=f64),
    parts: int,
    with_grad: int,
    hessian: int,
    lag: int,
    # outputs
    grad: wp.array(dtype=f64),
    band: wp.array2d(dtype=f64),
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
    near_clear: wp.array(dtype=f64),
    # each sample's last barrier evaluation (its point, then what wall_barrier returned there)
    memo_p: wp.array(dtype=vec3),
    memo_invalid: wp.array(dtype=wp.int32),
    memo_b: wp.array(dtype=f64),
    memo_g: wp.array(dtype=vec3),
    memo_h: wp.array(dtype=mat33),
    memo_d: wp.array(dtype=f64),
):
    """Barrier (parts & 1) and friction (parts & 2) energy, gradient and Hessian band per sample;
    with the gradient, also each sample's clearance to its nearest wall face, capped at ĝ
    (``near_clear``, reused by the step limit on the same state). ``lag`` (with parts = 3): first
    take friction's lagged data (λ, n) at x from this very barrier evaluation, exactly what
    :func:`contact_lag_kernel` writes, and use them (the lag fused into the evaluation). ``memo_*``:
    a sample at exactly (bitwise) the point of its last barrier evaluation reuses it (the
    energy of an accepted trial and the gradient at the next state are at the same points)."""
    i = wp.tid()
    e = sample_edge[i]
    rod = edge_rod[e]
    if active[rod] == 0:
        return
    a = sample_node[i]
    s = sample_s[i]
    w = sample_w[i]
    p = sample_point(x, a, s)
    r = edge_radius[e]
    gh = rod_dhat[rod]
    en = f64(0.0)
    g = vec3()
    h = mat33()
    if parts % 2 == 1:
        invalid = int(0)
        b = f64(0.0)
        gb = vec3()
        hb = mat33()
        dmin = r + gh
        if not in_free_ball(ball_center, ball_radius, i, p):
            q = memo_p[i]
            if q[0] == p[0] and q[1] == p[1] and q[2] == p[2]:
                # the very point of this sample's last evaluation (the solver's accepted trial,
                # evaluated again as the next state): the barrier is a function of p alone
                invalid = memo_invalid[i]
                b = memo_b[i]
                gb = memo_g[i]
                hb = memo_h[i]
                dmin = memo_d[i]
            else:
                invalid, b, gb, hb, dmin = wall_barrier(wall, p, r, gh, rod_kappa[rod])
                memo_p[i] = p
                memo_invalid[i] = invalid
                memo_b[i] = b
                memo_g[i] = gb
                memo_h[i] = hb
                memo_d[i] = dmin
        if with_grad != 0:
            near_clear[i] = dmin - r
            if invalid != 0:
                near_clear[i] = f64(0.0)
        if lag != 0:
            lam[i] = f64(0.0)
            force = wp.length(gb)
            if invalid == 0 and force > f64(0.0):
                lam[i] = w * force
                lag_normal[i] = -gb / force
        if invalid != 0:
            wp.atomic_add(energy, rod, INF)
            wp.atomic_add(energy_abs, rod, INF)
            return
        en = en + w * b
        g = g + gb * w
        h = h + hb * w
    ml = mu * lam[i]
    if parts >= 2 and ml > f64(0.0):
        dp = p - sample_point(x_ref, a, s)
        ef, gf, hf = friction_potential(dp, lag_normal[i], rod_eps[rod], ml)
        en = en + ef
        g = g + gf
        h = h + hf
    if en != f64(0.0):
        wp.atomic_add(energy, rod, en)
        wp.atomic_add(energy_abs, rod, wp.abs(en))
    if with_grad != 0:
        add_sample(grad, band, node_dof[a], s, g, h, hessian)


@wp.kernel
def contact_lag_kernel(
    wall: WallMesh,
    x: wp.array(dtype=vec3),
    sample_node: wp.array(dtype=wp.int32),
    sample_s: wp.array(dtype=f64),
    sample_w: wp.array(dtype=f64),
    sample_edge: wp.array(dtype=wp.int32),
    edge_rod: wp.array(dtype=wp.int32),
    edge_radius: wp.array(dtype=f64),
    rod_dhat: wp.array(dtype=f64),
    rod_kappa: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    # outputs
    lam: wp.array(dtype=f64),
    lag_normal: wp.array(dtype=vec3),
):
    """Normal force λ = w |∂B/∂p| [N] and unit normal of every sample at x (friction's lagged data)."""
    i = wp.tid()
    e = sample_edge[i]
    rod = edge_rod[e]
    if active[rod] == 0:
        return
    p = sample_point(x, sample_node[i], sample_s[i])
    r = edge_radius[e]
    gh = rod_dhat[rod]
    lam[i] = f64(0.0)
    invalid, b, gb, hb, dmin = wall_barrier(wall, p, r, gh, rod_kappa[rod])
    force = wp.length(gb)
    if invalid != 0 or force <= f64(0.0):
        return
    # the barrier's force −∂B/∂p: its size is the normal force per length, its direction the normal
    lam[i] = sample_w[i] * force
    lag_normal[i] = -gb / force

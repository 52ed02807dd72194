"""Continuous collision check of the contact term: no sample's surface may cross a wall between
the solver's state and its trial (see :mod:`warp_rods.terms.contact`, "No tunnelling"). One
float64 swept-sphere routine (:func:`~warp_rods.terms.contact_geometry.first_wall_contact`) serves
the step limit (radius r) and the trial's crossing check (the centerline: radius 0)."""

from __future__ import annotations

import warp as wp

from .._types import f64, vec3
from ..vessels._query import WallMesh, wall_clearance
from .contact_geometry import first_wall_contact, sample_point

wp.set_module_options({"enable_backward": False})

INF = wp.constant(wp.float64(float("inf")))
#: Fraction of the time of impact a step may go (IPC's 0.8: a fifth of the gap remains).
TOI_FRACTION = wp.constant(wp.float64(0.8))


@wp.func
def clearance_along(w: WallMesh, p: vec3, r: f64, max_g: f64):
    """g = d − r at p, capped at max_g (no wall within r + max_g); −d − r beyond the wall (by the
    pseudo-normal of the closest feature; not through an opening's rim)."""
    found, d, q, outside, rim, face, region, k0, k1 = wall_clearance(w, p, r + max_g)
    if found == 0:
        return max_g
    if outside != 0 and rim == 0:
        return -d - r
    return d - r


@wp.kernel
def contact_limit_kernel(
    w: WallMesh,
    x0: wp.array(dtype=vec3),
    x1: wp.array(dtype=vec3),
    sample_node: wp.array(dtype=wp.int32),
    sample_s: wp.array(dtype=f64),
    sample_edge: wp.array(dtype=wp.int32),
    edge_rod: wp.array(dtype=wp.int32),
    edge_radius: wp.array(dtype=f64),
    rod_dhat: wp.array(dtype=f64),
    near_clear: wp.array(dtype=f64),
    near_exact: int,
    active: wp.array(dtype=wp.int32),
    ball_center: wp.array(dtype=vec3),
    ball_radius: wp.array(dtype=f64),
    # outputs
    limit: wp.array(dtype=f64),
    safe_move: wp.array(dtype=f64),
):
    """Per sample: the admissible fraction of its straight path x0 → x1 (0.8 × time of impact of
    its surface with the wall), reduced into the rod's ``limit`` with an atomic min."""
    i = wp.tid()
    e = sample_edge[i]
    rod = edge_rod[e]
    if active[rod] == 0:
        return
    a = sample_node[i]
    s = sample_s[i]
    p0 = sample_point(x0, a, s)
    dv = sample_point(x1, a, s) - p0
    length = wp.length(dv)
    safe_move[i] = f64(0.0)
    if length <= f64(0.0):
        return
    r = edge_radius[e]
    gh = rod_dhat[rod]
    # (0) both ends in the sample's free ball (contact_kernels.contact_ball_kernel): the ball is
    # convex, so the whole path keeps every wall face farther than r + ĝ > r: no contact
    rb = ball_radius[i]
    if rb > f64(0.0):
        u0 = wp.length(p0 - ball_center[i])
        if u0 < rb and wp.length(p0 + dv - ball_center[i]) < rb:
            safe_move[i] = rb + r + gh - u0  # d(p0) ≥ ρ + r + ĝ − |p0 − c|
            return
    # (1) a path shorter than the clearance cannot reach the wall (d is 1-Lipschitz); the
    # clearance capped at ĝ is known from evaluate() on this state, a query only for longer paths
    # (``near_exact``: those clearances in (0, ĝ) are exact, the barrier's own minimum over the
    # faces within r + ĝ, and a capped one, = ĝ, is a lower bound, raised by the free ball's;
    # only an invalid sample's 0, or without ``near_exact``, is queried. A lower bound g0 only
    # sends more paths to the exact test (2): the limit is the same)
    g0 = near_clear[i]
    if length >= g0:
        if near_exact == 0 or g0 <= f64(0.0):
            g0 = clearance_along(w, p0, r, length)
        elif g0 >= gh and rb > f64(0.0):
            # capped at ĝ: the sample's free ball bounds its clearance from below, g ≥ ρ + ĝ − |p0 − c|
            # (no query; a lower bound only makes the checks below do more, never less)
            g0 = wp.max(g0, rb + gh - wp.length(p0 - ball_center[i]))
    safe_move[i] = g0 + r  # the centerline cannot reach a wall within this distance of p0
    if g0 >= length:
        return
    if g0 <= f64(0.0):
        return  # an invalid starting sample (check_state reports it); nothing admissible to measure
    # (2) exact first contact of the swept sphere (radius r) with every wall face near the path
    toi = first_wall_contact(w, p0, dv, r)
    if toi > f64(1.0):
        return
    # (3) a fraction of the time of impact, its end clearance verified (halving: a safety net)
    ta = TOI_FRACTION * toi
    for k in range(48):
        if clearance_along(w, p0 + dv * ta, r, gh) > f64(0.0):
            break
        ta = ta * f64(0.5)
        if k == 47:
            ta = f64(0.0)
    wp.atomic_min(limit, rod, ta)


@wp.kernel
def contact_path_kernel(
    w: WallMesh,
    x0: wp.array(dtype=vec3),
    x: wp.array(dtype=vec3),
    sample_node: wp.array(dtype=wp.int32),
    sample_s: wp.array(dtype=f64),
    sample_edge: wp.array(dtype=wp.int32),
    edge_rod: wp.array(dtype=wp.int32),
    edge_radius: wp.array(dtype=f64),
    safe_move: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    # outputs
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
):
    """Infinite energy for a rod one of whose samples' surface touches a wall on its straight way
    x0 → x to the trial the solver actually takes (the retraction at a·δ, not the straight chord
    the step limit certified): the same float64 swept-sphere routine and radius r as the step limit."""
    i = wp.tid()
    e = sample_edge[i]
    rod = edge_rod[e]
    if active[rod] == 0:
        return
    a = sample_node[i]
    s = sample_s[i]
    p0 = sample_point(x0, a, s)
    dv = sample_point(x, a, s) - p0
    length = wp.length(dv)
    r = edge_radius[e]
    if length <= f64(0.0) or length <= safe_move[i] - r:
        return  # not moved, or shorter than its clearance (safe_move − r): the sphere touches nothing
    if first_wall_contact(w, p0, dv, r) <= f64(1.0):
        wp.atomic_add(energy, rod, INF)
        wp.atomic_add(energy_abs, rod, INF)


@wp.kernel
def signed_clearance_kernel(
    w: WallMesh,
    x: wp.array(dtype=vec3),
    sample_node: wp.array(dtype=wp.int32),
    sample_s: wp.array(dtype=f64),
    sample_edge: wp.array(dtype=wp.int32),
    edge_radius: wp.array(dtype=f64),
    max_d: f64,
    # outputs
    clearance: wp.array(dtype=f64),
):
    """Signed clearance of every sample [m]: (distance to the nearest wall) − r on the lumen side
    of the wall, −(distance) − r beyond it. The side is the pseudo-normal of the closest wall
    feature, except that a point whose closest feature is the rim of an opening (an edge with one
    wall face, or a vertex of one) has left through the opening, not through the wall: it counts
    as on the lumen side (a rod may pass through an opening)."""
    i = wp.tid()
    p = sample_point(x, sample_node[i], sample_s[i])
    r = edge_radius[sample_edge[i]]
    clearance[i] = clearance_along(w, p, r, max_d)

"""Swept-sphere geometry of the contact term's continuous collision check and the sample points
of a rod (the sampling rule). The float32 ``wp.Mesh`` only *finds* candidate faces; every time of
impact is a float64 root against the float64 triangle (:func:`first_wall_contact`). Clearances and
the barrier are in :mod:`warp_rods.vessels._query` and :mod:`warp_rods.terms.contact_barrier`.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64, vec3
from ..vessels._query import WallMesh, float32_radius

wp.set_module_options({"enable_backward": False})

@wp.func
def sphere_ray_entry(w: vec3, v: vec3, r: f64):
    """First t ≥ 0 with |w + t v| = r (w outside the sphere), or 2 (none in [0, 1])."""
    qa = wp.dot(v, v)
    qb = f64(2.0) * wp.dot(w, v)
    qc = wp.dot(w, w) - r * r
    disc = qb * qb - f64(4.0) * qa * qc
    if qa <= f64(0.0) or disc < f64(0.0):
        return f64(2.0)
    t = (-qb - wp.sqrt(disc)) / (f64(2.0) * qa)
    if t < f64(0.0):
        return f64(2.0)
    return t


@wp.func
def swept_sphere_toi(p0: vec3, v: vec3, r: f64, a: vec3, b: vec3, c: vec3):
    """First time t ∈ [0, 1] at which a sphere of radius r moving along p0 + t v touches triangle
    (a, b, c), or 2 when it does not (exact in float64: the triangle's r-offset is the union of a
    slab over the face, cylinders around the edges and spheres at the vertices). Assumes the
    sphere is clear of the triangle at t = 0."""
    best = f64(2.0)
    # face: the offset planes at ±r, entered from p0's side
    nn = wp.cross(b - a, c - a)
    area2 = wp.length(nn)
    if area2 > f64(0.0):
        n = nn / area2
        s0 = wp.dot(p0 - a, n)
        sv = wp.dot(v, n)
        side = f64(1.0)
        if s0 < f64(0.0) or (s0 == f64(0.0) and sv > f64(0.0)):
            side = f64(-1.0)
        if side * sv < f64(0.0) and side * s0 >= r:
            t = (side * r - s0) / sv
            if t <= best:
                q = p0 + v * t - n * (side * r)
                # barycentric inside test of the touching point
                c0 = wp.dot(wp.cross(b - a, q - a), n)
                c1 = wp.dot(wp.cross(c - b, q - b), n)
                c2 = wp.dot(wp.cross(a - c, q - c), n)
                if c0 >= f64(0.0) and c1 >= f64(0.0) and c2 >= f64(0.0):
                    best = t
    # edges: cylinders of radius r, entered within the segment
    for k in range(3):
        e0 = a
        e1 = b
        if k == 1:
            e0 = b
            e1 = c
        elif k == 2:
            e0 = c
            e1 = a
        e = e1 - e0
        ee = wp.dot(e, e)
        w = p0 - e0
        wp_ = w - e * (wp.dot(w, e) / ee)
        vp = v - e * (wp.dot(v, e) / ee)
        t = sphere_ray_entry(wp_, vp, r)
        if t < best:
            u = wp.dot(w + v * t, e) / ee
            if u >= f64(0.0) and u <= f64(1.0):
                best = t
        # vertex e0 (each vertex is the start of one edge)
        t = sphere_ray_entry(w, v, r)
        if t < best:
            best = t
    return best


@wp.func
def first_wall_contact(w: WallMesh, p0: vec3, dv: vec3, r: f64):
    """First time t ∈ [0, 1] at which a sphere of radius r moving along p0 + t·dv touches any face
    of ``w`` (2 if none): the one collision-check loop of the term (r = the rod radius for the
    step limit, r = 0 for the centerline's crossing check). Candidates are the faces whose float32
    box meets the path's box padded by r (and by float32 rounding); roots are float64."""
    p1 = p0 + dv
    pad = wp.max(float32_radius(p0, r), float32_radius(p1, r))
    lo = wp.vec3(float(wp.min(p0[0], p1[0])) - pad, float(wp.min(p0[1], p1[1])) - pad,
                 float(wp.min(p0[2], p1[2])) - pad)
    hi = wp.vec3(float(wp.max(p0[0], p1[0])) + pad, float(wp.max(p0[1], p1[1])) + pad,
                 float(wp.max(p0[2], p1[2])) + pad)
    query = wp.mesh_query_aabb(w.mesh, lo, hi)
    f = int(0)
    toi = f64(2.0)
    vv = wp.dot(dv, dv)
    while wp.mesh_query_next(query, f):
        a = w.verts[w.faces[3 * f]]
        b = w.verts[w.faces[3 * f + 1]]
        c = w.verts[w.faces[3 * f + 2]]
        # a face inside a ball (centroid, R) farther than R + r from the whole path cannot be
        # touched (a relative 1e-9 above any round-off of the exact test): skip its exact roots
        cen = (a + b + c) / f64(3.0)
        rad = wp.max(wp.length(a - cen), wp.max(wp.length(b - cen), wp.length(c - cen)))
        t = f64(0.0)
        if vv > f64(0.0):
            t = wp.clamp(wp.dot(cen - p0, dv) / vv, f64(0.0), f64(1.0))
        if wp.length(p0 + dv * t - cen) > (rad + r) * f64(1.0 + 1.0e-9) + f64(1.0e-15):
            continue
        toi = wp.min(toi, swept_sphere_toi(p0, dv, r, a, b, c))
    return toi


@wp.func
def sample_point(x: wp.array(dtype=vec3), a: int, s: f64):
    """Point at fraction s of the edge from node a to node a+1 (s = 0: the node itself)."""
    if s == f64(0.0):
        return x[a]
    return x[a] * (f64(1.0) - s) + x[a + 1] * s


def max_sample_spacing(radius, wall_radius: float, depth_fraction: float):
    """Largest admissible distance [m] between neighbouring samples on an edge of radius r:
    min(√(8 R_min δ), 2r), δ = depth_fraction·r. The first bound is the sagitta rule (a chord
    between two samples clear of a convex wall of radius ≥ R_min dips into it by ≤ Δ²/(8R_min) ≤ δ);
    the second is what the swept-sphere collision check needs: neighbouring spheres of radius r
    overlap, so no wall can pass between two samples without touching one of them."""
    r = np.asarray(radius, dtype=np.float64)
    return np.minimum(np.sqrt(8.0 * wall_radius * depth_fraction * r), 2.0 * r)


def samples_per_edge(edge_length, radius, wall_radius: float, depth_fraction: float):
    """Samples per edge (per edge when given arrays) so that neighbouring samples are at most
    :func:`max_sample_spacing` apart."""
    spacing = max_sample_spacing(radius, wall_radius, depth_fraction)
    s = np.maximum(1, np.ceil(np.asarray(edge_length, dtype=np.float64) / spacing - 1e-9)).astype(int)
    return int(s) if s.ndim == 0 else s


def build_samples(model, per_edge: np.ndarray):
    """Sample layout for every rod: S_j points on edge j at s = k/S_j (k = 0…S_j−1, k = 0 is the
    edge's first node) plus each rod's last node. ``per_edge``: S_j per edge (edge_count,), or one S
    per rod (rod_count,, every edge of the rod alike). Weights are the trapezoid rule's arc lengths
    [m] (the barrier is an energy per unit length, so refinement does not change the contact
    force): h_j/S_j inside an edge, half of each neighbouring spacing at a node.

    Returns numpy arrays (node, s, weight, edge, rod) of length sample_count.
    """
    nodes, ss, ws, edges, rods = [], [], [], [], []
    rl = model.rest_length.numpy()
    per_edge = np.asarray(per_edge, dtype=np.int64).reshape(-1)
    per_rod = len(per_edge) != len(rl)  # (equal lengths: one edge per rod, the same either way)
    for r in range(model.rod_count):
        ns = int(model._node_start_np[r])
        es = int(model._edge_start_np[r])
        n = int(model.rod_segments_np[r])
        h = rl[es : es + n]
        counts = np.full(n, int(per_edge[r])) if per_rod else per_edge[es : es + n]
        prev = 0.0  # spacing of the previous edge's samples
        for j in range(n):
            s_count = int(counts[j])
            k = np.arange(s_count)
            spacing = h[j] / s_count
            w = np.full(s_count, spacing)
            w[0] = 0.5 * (spacing + prev)
            prev = spacing
            nodes.append(np.full(s_count, ns + j))
            ss.append(k / s_count)
            ws.append(w)
            edges.append(np.full(s_count, es + j))
            rods.append(np.full(s_count, r))
        nodes.append([ns + n])
        ss.append([0.0])
        ws.append([0.5 * prev])
        edges.append([es + n - 1])
        rods.append([r])
    cat = np.concatenate
    return (cat(nodes).astype(np.int32), cat(ss).astype(np.float64), cat(ws).astype(np.float64),
            cat(edges).astype(np.int32), cat(rods).astype(np.int32))

"""The one wall-clearance routine of the package, shared by the contact term
(:mod:`warp_rods.terms.contact`), :meth:`Lumen.query` and the navigator's
:class:`~warp_rods.navigation.wallcheck.WallCheck`.

The BVH (``wp.Mesh``) holds float32 points: it only *finds* candidate faces; the closest point on a
face and the distance are then recomputed in float64 from the float64 vertices (Ericson, Real-Time
Collision Detection 5.1.5), so a clearance of a few micrometres inside a 0.5 m bounding box is not
swamped by float32 round-off (~3e-8 m there). The float32 pick resolves near-ties only to ~1e-7 of
the coordinates: the float64 nearest face is re-decided among the faces around the pick's vertices.

Side (inside / outside the lumen): the angle-weighted pseudo-normal of the closest FEATURE
(Bærentzen & Aanæs 2005): the face normal in a face region, the sum of the two face normals at an
edge, the sum of the incident face normals weighted by their angles at a vertex. For a closed,
consistently oriented surface and the exact closest point q, sign((p − q)·N) is the side for every
p (the face plane test alone is undecided in the edge and vertex regions, where a point beyond a
convex ridge of the wall lies). Wall normals point OUT of the lumen: (p − q)·N > 0 is outside.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64, vec3

wp.set_module_options({"enable_backward": False})

#: Closest-point region codes.
REGION_FACE = wp.constant(0)
REGION_EDGE = wp.constant(1)
REGION_VERTEX = wp.constant(2)


@wp.struct
class WallMesh:
    """A triangle surface for float64 clearance queries (built on the host by :func:`wall_mesh`).

    ``faces`` (3F) are the indices of the BVH ``mesh`` (face f of the BVH is faces[3f:3f+3]);
    ``face_edges`` (3F) the global edge in slot s of face f (slot 0: vertices (0, 1), 1: (0, 2),
    2: (1, 2)); ``edge_faces`` (E) how many faces share each edge; ``edge_normal`` (E) and
    ``vertex_normal`` (V) the pseudo-normals (not normalised: only their direction is used);
    ``edge_coef`` / ``vertex_coef`` (3F) the inclusion–exclusion weights of the edge in slot s /
    vertex k of face f when f owns it (0 otherwise: every edge and vertex has one owner face);
    ``vf_offsets`` / ``vf_faces`` the faces around each vertex (CSR); ``rim`` (V) 1 on a vertex of
    an edge with one face (the open boundary)."""

    mesh: wp.uint64
    verts: wp.array(dtype=vec3)
    faces: wp.array(dtype=wp.int32)
    face_edges: wp.array(dtype=wp.int32)
    edge_faces: wp.array(dtype=wp.int32)
    edge_normal: wp.array(dtype=vec3)
    vertex_normal: wp.array(dtype=vec3)
    edge_coef: wp.array(dtype=f64)
    vertex_coef: wp.array(dtype=f64)
    vf_offsets: wp.array(dtype=wp.int32)
    vf_faces: wp.array(dtype=wp.int32)
    rim: wp.array(dtype=wp.int32)


def mesh_adjacency(points: np.ndarray, faces: np.ndarray) -> dict:
    """Host-side adjacency of a triangle surface (points (V,3) [m], faces (F,3)): see
    :class:`WallMesh` for the fields. Inclusion–exclusion weights (derivation in
    :mod:`warp_rods.terms.contact_barrier`): an edge shared by n_f(e) faces enters with
    1 − n_f(e) (−1 inside a manifold, 0 on a rim), a vertex with 1 − n_e(v) + n_f(v) (1 inside,
    0 on a rim)."""
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    nv, nf = len(p), len(f)
    slots = np.stack([f[:, [0, 1]], f[:, [0, 2]], f[:, [1, 2]]], axis=1).reshape(-1, 2)
    edges, first, inv, count = np.unique(np.sort(slots, axis=1), axis=0, return_index=True, return_inverse=True,
                                         return_counts=True)
    inv = inv.reshape(-1)
    edge_coef = np.zeros(3 * nf)
    edge_coef[first] = 1.0 - count
    flat = f.reshape(-1)
    nf_v = np.bincount(flat, minlength=nv)
    ne_v = np.bincount(edges.reshape(-1), minlength=nv)
    used, vfirst = np.unique(flat, return_index=True)
    vertex_coef = np.zeros(3 * nf)
    vertex_coef[vfirst] = 1.0 - ne_v[used] + nf_v[used]
    a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    fn = np.cross(b - a, c - a)
    ln = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.divide(fn, ln, out=np.zeros_like(fn), where=ln > 0)
    edge_normal = np.zeros((len(edges), 3))
    np.add.at(edge_normal, inv, np.repeat(fn, 3, axis=0))
    vertex_normal = np.zeros((nv, 3))
    corners = (a, b, c)
    for k in range(3):
        u, w = corners[(k + 1) % 3] - corners[k], corners[(k + 2) % 3] - corners[k]
        cosang = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1),
                                                          1e-300)
        np.add.at(vertex_normal, f[:, k], np.arccos(np.clip(cosang, -1.0, 1.0))[:, None] * fn)
    order = np.argsort(flat, kind="stable")
    offsets = np.zeros(nv + 1, dtype=np.int32)
    np.cumsum(nf_v, out=offsets[1:])
    return {"face_edges": inv.astype(np.int32), "edge_faces": count.astype(np.int32), "edges": edges,
            "edge_normal": edge_normal, "vertex_normal": vertex_normal, "edge_coef": edge_coef,
            "vertex_coef": vertex_coef, "vf_offsets": offsets, "vf_faces": (order // 3).astype(np.int32),
            "rim": np.isin(np.arange(nv), edges[count == 1].reshape(-1)).astype(np.int32)}


def wall_mesh(points: np.ndarray, faces: np.ndarray, device) -> tuple[WallMesh, wp.Mesh, dict]:
    """A :class:`WallMesh` of (points [m], faces (F,3)) on ``device``, its float32 ``wp.Mesh``
    (keep a reference: the struct holds only its id) and the host adjacency."""
    p = np.asarray(points, dtype=np.float64)
    f = np.ascontiguousarray(np.asarray(faces, dtype=np.int32).reshape(-1))
    adj = mesh_adjacency(p, f)
    s = WallMesh()
    s.faces = wp.array(f, dtype=wp.int32, device=device)
    bvh = wp.Mesh(points=wp.array(p.astype(np.float32), dtype=wp.vec3, device=device), indices=s.faces)
    s.mesh = bvh.id
    s.verts = wp.array(p, dtype=vec3, device=device)
    for name in ("face_edges", "edge_faces", "vf_offsets", "vf_faces", "rim"):
        setattr(s, name, wp.array(adj[name], dtype=wp.int32, device=device))
    for name in ("edge_normal", "vertex_normal"):
        setattr(s, name, wp.array(adj[name], dtype=vec3, device=device))
    for name in ("edge_coef", "vertex_coef"):
        setattr(s, name, wp.array(adj[name], dtype=f64, device=device))
    return s, bvh, adj


@wp.func
def closest_point_triangle(p: vec3, a: vec3, b: vec3, c: vec3):
    """Closest point of triangle (a, b, c) to p, its region (face, edge or vertex) and the local
    indices (0–2) of the feature's two end vertices (a vertex: twice; the face: −1, −1)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= f64(0.0) and d2 <= f64(0.0):
        return a, REGION_VERTEX, 0, 0
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= f64(0.0) and d4 <= d3:
        return b, REGION_VERTEX, 1, 1
    vc = d1 * d4 - d3 * d2
    if vc <= f64(0.0) and d1 >= f64(0.0) and d3 <= f64(0.0):
        return a + ab * (d1 / (d1 - d3)), REGION_EDGE, 0, 1
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= f64(0.0) and d5 <= d6:
        return c, REGION_VERTEX, 2, 2
    vb = d5 * d2 - d1 * d6
    if vb <= f64(0.0) and d2 >= f64(0.0) and d6 <= f64(0.0):
        return a + ac * (d2 / (d2 - d6)), REGION_EDGE, 0, 2
    va = d3 * d6 - d5 * d4
    if va <= f64(0.0) and (d4 - d3) >= f64(0.0) and (d5 - d6) >= f64(0.0):
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), REGION_EDGE, 1, 2
    den = f64(1.0) / (va + vb + vc)
    return a + ab * (vb * den) + ac * (vc * den), REGION_FACE, -1, -1


@wp.func
def face_point(w: WallMesh, f: int, p: vec3):
    """Closest point of wall face f to p: (q, region, k0, k1) as :func:`closest_point_triangle`."""
    return closest_point_triangle(p, w.verts[w.faces[3 * f]], w.verts[w.faces[3 * f + 1]],
                                  w.verts[w.faces[3 * f + 2]])


@wp.func
def feature_normal(w: WallMesh, f: int, region: int, k0: int, k1: int):
    """Angle-weighted pseudo-normal (direction only) of the closest feature of face f."""
    if region == REGION_VERTEX:
        return w.vertex_normal[w.faces[3 * f + k0]]
    if region == REGION_EDGE:
        return w.edge_normal[w.face_edges[3 * f + k0 + k1 - 1]]
    a = w.verts[w.faces[3 * f]]
    return wp.cross(w.verts[w.faces[3 * f + 1]] - a, w.verts[w.faces[3 * f + 2]] - a)


@wp.func
def on_rim(w: WallMesh, f: int, region: int, k0: int, k1: int):
    """1 when the closest feature lies on the surface's open boundary (an edge with one face, or a
    vertex of one): the rim of an opening, beyond which a point has not crossed the wall."""
    if region == REGION_EDGE:
        if w.edge_faces[w.face_edges[3 * f + k0 + k1 - 1]] == 1:
            return 1
    if region == REGION_VERTEX:
        return w.rim[w.faces[3 * f + k0]]
    return 0


@wp.func
def float32_radius(p: vec3, radius: f64):
    """A float32 query radius around p that surely contains every face within ``radius`` [m] in
    float64: padded for the rounding of p and the vertices to float32 (half an ulp per coordinate
    each, one ulp ≤ 2⁻²³·|p|: 4·2⁻²³·|p| covers both and the BVH's own float32 arithmetic), which
    dominates for meshes far from the origin (CT scanner coordinates, |p| ≈ 1 m: 0.5 µm), plus a
    relative 1e-4 and 1 nm."""
    pn = float(wp.length(p))
    return float(radius) * 1.0001 + 1.0e-9 + 4.0 * 1.1920929e-7 * pn


@wp.func
def wall_clearance(w: WallMesh, p: vec3, max_d: f64):
    """Float64 distance from p to the nearest face of ``w`` within ``max_d`` [m] and its side.

    Returns (found, d, q, outside, rim, face, region, k0, k1): q the closest point, ``outside`` 1
    when the pseudo-normal of the closest feature says p is beyond the surface, ``rim`` 1 when that
    feature is on the open boundary (see :func:`on_rim`), (region, k0, k1) as
    :func:`closest_point_triangle`."""
    face = int(0)
    u = float(0.0)
    v = float(0.0)
    pf = wp.vec3(float(p[0]), float(p[1]), float(p[2]))
    if not wp.mesh_query_point_no_sign(w.mesh, pf, float32_radius(p, max_d), face, u, v):
        return int(0), max_d, vec3(), int(0), int(0), int(-1), int(-1), int(-1), int(-1)
    q, region, k0, k1 = face_point(w, face, p)
    d = wp.length(p - q)
    f0 = face
    # float64 re-decision among the faces around the pick's vertices (the competitors of a near-tie)
    for k in range(3):
        vtx = w.faces[3 * f0 + k]
        for s in range(w.vf_offsets[vtx], w.vf_offsets[vtx + 1]):
            g = w.vf_faces[s]
            qg, rg, g0, g1 = face_point(w, g, p)
            dg = wp.length(p - qg)
            if dg < d:
                d = dg
                q = qg
                face = g
                region = rg
                k0 = g0
                k1 = g1
    outside = int(0)
    if wp.dot(p - q, feature_normal(w, face, region, k0, k1)) > f64(0.0):
        outside = 1
    return int(1), d, q, outside, on_rim(w, face, region, k0, k1), face, region, k0, k1


@wp.kernel
def lumen_query_kernel(
    full: WallMesh,
    wall: WallMesh,
    wall_face_ids: wp.array(dtype=wp.int32),
    points: wp.array(dtype=vec3),
    clearance: wp.array(dtype=f64),
    inside: wp.array(dtype=wp.int32),
    closest: wp.array(dtype=vec3),
    normal: wp.array(dtype=vec3),
    face_out: wp.array(dtype=wp.int32),
):
    """Signed wall distance of :meth:`Lumen.query`: the distance to the WALL faces, signed by the
    side of the capped (closed) surface (outside beyond a cap too)."""
    i = wp.tid()
    p = points[i]
    big = f64(1.0e30)
    found, d, q, outside, rim, f, region, k0, k1 = wall_clearance(wall, p, big)
    sf, sd, sq, s_out, s_rim, s_f, s_region, s0, s1 = wall_clearance(full, p, big)
    sgn = f64(1.0)
    if s_out != 0:
        sgn = f64(-1.0)
    a = wall.verts[wall.faces[3 * f]]
    fn = wp.normalize(wp.cross(wall.verts[wall.faces[3 * f + 1]] - a, wall.verts[wall.faces[3 * f + 2]] - a))
    n = fn
    # gradient of the distance (towards the wall from inside, away from it outside); the face normal
    # where the point lies on the wall to round-off
    if d > f64(1.0e-12) * (wp.length(wall.verts[wall.faces[3 * f + 1]] - a) + wp.length(wall.verts[wall.faces[3 * f + 2]] - a)):
        n = (q - p) * (sgn / d)
    clearance[i] = sgn * d
    inside[i] = wp.where(sgn > f64(0.0), 1, 0)
    closest[i] = q
    normal[i] = n
    face_out[i] = wall_face_ids[f]

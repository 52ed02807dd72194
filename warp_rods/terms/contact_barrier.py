"""The wall barrier of one contact sample: a function of its DISTANCE to the wall, not of the mesh.

Summing b(d(p, f)) over every face f within reach counts the triangulation: on a finely meshed
floor a sample over a vertex of valence 6 feels 6 b(d) (all six faces share the closest point), and
the sum ripples as the sample slides. IPC's exact remedy, b(min_f d(p, f)), is only C⁰ (its gradient
jumps wherever the closest face changes). Convergent IPC (Li et al. 2023; ipc-toolkit's "improved
max approximator") instead adds each mesh FEATURE (face, edge, vertex) with an inclusion–exclusion
weight, every term always on:

    B(p) = Σ_f b(d(p, f)) + Σ_e (1 − n_f(e)) b(d(p, e)) + Σ_v (1 − n_e(v) + n_f(v)) b(d(p, v)),

n_f(e) the faces sharing edge e, n_e(v) and n_f(v) the edges and faces at vertex v, d to the
closed segment / triangle, b the clamped log barrier of the gap d − r. Derivation (why B = b(d_min)
on any flat patch): every term's distance is the distance to the closest point of its simplex, which
lies in the relative interior of one feature τ; group the terms by that τ. With q the foot of p on
the plane, each feature's net coefficient must be 1 for the feature holding q and 0 for all others:
• τ an interior edge with q in its slab, not on it: one of its two faces (the one across the edge
  from q) and the edge itself have their closest point in τ: 1 + (1 − 2) = 0. A rim edge (one face):
  if q is beyond the rim, τ holds the true closest point and 1 + 0 = 1; otherwise 0 + 0 = 0.
• τ a vertex, q ≠ v, u = q − v: the edges with u·t ≤ 0 (t along the edge from v) and the faces with
  both their edges so have their closest point at v. Inside a manifold these edges form one
  contiguous run of k around v, between which lie k − 1 faces: (k − 1) − k + 1 = 0. On a rim fan
  (not closed) the run contains a rim edge (weight 0) once per end it reaches, and the vertex weight
  1 − n_e + n_f = 0 makes the sum 0 whenever q is on the patch (at a reflex rim corner, with q off the
  patch in the gap, the sum is −b(d_v): not exact, an opening's rim only). q = v: all n_f faces, all
  edges and the vertex: n_f − (interior edges) + (1 − n_e + n_f) = 1 (interior or rim).
So on a flat or smooth patch (and on a convex ridge, where the faces' closest points collapse onto
the ridge in the same way) the sample feels exactly b(d(p, mesh)); at a concave crease, where p lies
in the normal prisms of both faces, B = b(d₀) + b(d₁) − b(d_e), d_e − d₀ = d₀ (1 − cos(θ/2)) for a
crease of turning angle θ: the over-count vanishes as θ², e.g. ≈ 0.5 % of a sample's force on a
32-sided tube of a 2 mm radius at g = ĝ/2 (``tests/test_contact_barrier.py`` quantifies it).
Interior weights are ipc-toolkit's (1.6.1, ``IMPROVED_MAX_APPROX``: an edge −1, a vertex 1 on top
of its faces); on an open rim ipc-toolkit keeps them (it gives 2 b(d) over a rim vertex), here the
rim's own counts give b(d).

Each edge and vertex has one owner face (:func:`warp_rods.vessels._query.mesh_adjacency`): a face
within reach of the sample (the float32 BVH sphere query, padded) adds its own term and those of
the edges and vertices it owns. Nothing is missed: a face is never farther than its edges and
vertices, so the owner of any edge or vertex within reach is within reach too.

Derivatives: a term's gradient is c b'(g) n (n the unit vector from the closest point to p), its
Hessian c [b'' n nᵀ + (b'/d) P] with P = 0 (closest point in a face), I − n nᵀ − t tᵀ (on an edge,
t its unit direction) or I − n nᵀ (a vertex): the exact Hessian of every term. Their signed sum
is projected onto the positive semidefinite cone by a 3×3 symmetric eigendecomposition (cyclic
Jacobi, float64), so the banded LDLᵀ stays positive definite while flat and concave contacts keep
their exact Hessian (on a flat patch the curvature terms cancel, as the energies do).
"""

from __future__ import annotations

import warp as wp

from .._types import f64, mat33, vec3
from ..vessels._query import (REGION_EDGE, REGION_FACE, REGION_VERTEX, WallMesh, face_point, feature_normal,
                              float32_radius, on_rim)

wp.set_module_options({"enable_backward": False})


@wp.func
def barrier(g: f64, gh: f64, kappa: f64):
    """IPC clamped log barrier b(g) = −κ (g − ĝ)² ln(g/ĝ) on 0 < g < ĝ (0 beyond), with b' and b''.

    b, b' and b'' all vanish at g = ĝ (b''' = −6κ/ĝ does not): C² at the activation distance.
    b'' > 0 on (0, ĝ), b' < 0: a convex, repulsive potential that diverges as g → 0⁺."""
    if g >= gh:
        return f64(0.0), f64(0.0), f64(0.0)
    lg = wp.log(g / gh)
    dg = g - gh
    b = -kappa * dg * dg * lg
    b1 = -kappa * (f64(2.0) * dg * lg + dg * dg / g)
    b2 = -kappa * (f64(2.0) * lg + f64(4.0) * dg / g - dg * dg / (g * g))
    return b, b1, b2


@wp.func
def _rotate(a: mat33, v: mat33, p: int, q: int):
    """One Jacobi rotation zeroing a[p, q] (Golub & Van Loan 8.5.2): a ← Jᵀ a J, v ← v J."""
    apq = a[p, q]
    if apq == f64(0.0):
        return a, v
    theta = (a[q, q] - a[p, p]) / (f64(2.0) * apq)
    t = f64(1.0) / (wp.abs(theta) + wp.sqrt(theta * theta + f64(1.0)))
    if theta < f64(0.0):
        t = -t
    c = f64(1.0) / wp.sqrt(t * t + f64(1.0))
    s = t * c
    j = wp.identity(n=3, dtype=f64)
    j[p, p] = c
    j[q, q] = c
    j[p, q] = s
    j[q, p] = -s
    return wp.transpose(j) * a * j, v * j


@wp.func
def psd_project(a: mat33):
    """The positive semidefinite part Σ max(λ_k, 0) v_k v_kᵀ of a symmetric 3×3 matrix."""
    # fast path: all principal minors ≥ 0 ⟺ PSD (Sylvester for semidefinite matrices)
    m01 = a[0, 0] * a[1, 1] - a[0, 1] * a[0, 1]
    m02 = a[0, 0] * a[2, 2] - a[0, 2] * a[0, 2]
    m12 = a[1, 1] * a[2, 2] - a[1, 2] * a[1, 2]
    if (a[0, 0] >= f64(0.0) and a[1, 1] >= f64(0.0) and a[2, 2] >= f64(0.0) and m01 >= f64(0.0)
            and m02 >= f64(0.0) and m12 >= f64(0.0) and wp.determinant(a) >= f64(0.0)):
        return a
    v = wp.identity(n=3, dtype=f64)
    scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
    for sweep in range(16):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        if off <= f64(1.0e-32) * (scale + off):
            break
        a, v = _rotate(a, v, 0, 1)
        a, v = _rotate(a, v, 0, 2)
        a, v = _rotate(a, v, 1, 2)
    out = mat33()
    for k in range(3):
        lk = a[k, k]
        if lk > f64(0.0):
            vk = vec3(v[0, k], v[1, k], v[2, k])
            out = out + wp.outer(vk, vk) * lk
    return out


@wp.func
def feature_term(dv: vec3, region: int, t: vec3, r: f64, gh: f64, kappa: f64, coef: f64):
    """coef·b(|dv| − r) of one feature (dv = p − closest point) with its gradient and exact Hessian
    (see the module docstring); (invalid, e, g, h, d): invalid 1 when the surface touches (g ≤ 0)."""
    d = wp.length(dv)
    gap = d - r
    if gap <= f64(0.0):
        return int(1), f64(0.0), vec3(), mat33(), d
    bb, b1, b2 = barrier(gap, gh, kappa)
    if b2 == f64(0.0):
        return int(0), f64(0.0), vec3(), mat33(), d
    n = dv / d
    nn = wp.outer(n, n)
    h = nn * b2
    if region != REGION_FACE:
        proj = wp.identity(n=3, dtype=f64) - nn
        if region == REGION_EDGE:
            proj = proj - wp.outer(t, t)
        h = h + proj * (b1 / d)
    return int(0), coef * bb, n * (coef * b1), h * coef, d


@wp.func
def segment_point(p: vec3, a: vec3, b: vec3):
    """Closest point of segment ab to p, its region (edge or vertex) and the unit direction of ab."""
    e = b - a
    ee = wp.dot(e, e)
    t = e / wp.sqrt(ee)
    u = wp.dot(p - a, e) / ee
    if u <= f64(0.0):
        return a, REGION_VERTEX, t
    if u >= f64(1.0):
        return b, REGION_VERTEX, t
    return a + e * u, REGION_EDGE, t


@wp.func
def wall_barrier(w: WallMesh, p: vec3, r: f64, gh: f64, kappa: f64):
    """Inclusion–exclusion barrier B(p) of one sample of radius r (module docstring).

    Returns (invalid, B, ∂B/∂p, PSD part of ∂²B/∂p², distance to the nearest face found (capped at
    r + ĝ)): ``invalid`` 1 when the surface touches or crosses the wall (g ≤ 0) or p lies beyond the
    wall by the pseudo-normal of its nearest feature (not at an opening's rim)."""
    reach = r + gh
    pf = wp.vec3(float(p[0]), float(p[1]), float(p[2]))
    # float32 sphere query padded for float32 rounding (float32_radius); a face it misses at the
    # rim has g ≈ ĝ, where b, b', b'' vanish
    query = wp.mesh_query_sphere(w.mesh, pf, float32_radius(p, reach))
    f = int(0)
    en = f64(0.0)
    g = vec3()
    h = mat33()
    dmin = reach
    nf = int(-1)
    nreg = int(0)
    n0 = int(0)
    n1 = int(0)
    nq = vec3()
    while wp.mesh_query_next(query, f):
        q, region, k0, k1 = face_point(w, f, p)
        dv = p - q
        d = wp.length(dv)
        if d < dmin:
            dmin = d
            nf = f
            nreg = region
            n0 = k0
            n1 = k1
            nq = q
        if d >= reach:
            continue
        base = 3 * f
        t = vec3()
        if region == REGION_EDGE:
            t = wp.normalize(w.verts[w.faces[base + k1]] - w.verts[w.faces[base + k0]])
        bad, e1, g1, h1, d1 = feature_term(dv, region, t, r, gh, kappa, f64(1.0))
        if bad != 0:
            return int(1), f64(0.0), vec3(), mat33(), d
        en = en + e1
        g = g + g1
        h = h + h1
        for s in range(3):
            c = w.edge_coef[base + s]
            if c != f64(0.0):
                ia = wp.where(s == 2, 1, 0)
                ib = wp.where(s == 0, 1, 2)
                qe, re, te = segment_point(p, w.verts[w.faces[base + ia]], w.verts[w.faces[base + ib]])
                bad, e1, g1, h1, d1 = feature_term(p - qe, re, te, r, gh, kappa, c)
                en = en + e1
                g = g + g1
                h = h + h1
            cv = w.vertex_coef[base + s]
            if cv != f64(0.0):
                bad, e1, g1, h1, d1 = feature_term(p - w.verts[w.faces[base + s]], REGION_VERTEX, vec3(), r, gh,
                                                   kappa, cv)
                en = en + e1
                g = g + g1
                h = h + h1
    invalid = int(0)
    if nf >= 0:
        if wp.dot(p - nq, feature_normal(w, nf, nreg, n0, n1)) > f64(0.0) and on_rim(w, nf, nreg, n0, n1) == 0:
            invalid = 1  # beyond the wall (not through an opening): outside the lumen
    return invalid, en, g, psd_project(h), dmin

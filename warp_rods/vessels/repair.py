"""Repair of a lumen triangle surface: checks, vertex merging, consistent outward orientation, boundary
loops (openings) and their fan caps. Pure numpy/scipy (no Warp kernel), so bad input is refused before
anything is launched.

Every refusal is a ``ValueError`` whose message starts with ``source`` (the file name, or the mesh
name for arrays) and says what is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

#: Largest out-of-plane deviation of an opening loop from its best-fit plane, as a fraction of the
#: loop's radius. A vessel cut by a plane (the usual CT clipping) is planar to round-off; a coarse
#: loop that follows a bend is a few per cent off; more than this is a hole in the wall, not an opening.
PLANARITY_TOL = 0.1

#: Metres per unit of the mesh files the loader accepts (``units=``).
UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}

#: Relative tolerance of the duplicate-vertex merge, as a fraction of the bounding-box diagonal.
MERGE_TOL = 1e-9

#: A triangle whose area is below this fraction of its longest edge squared is degenerate (zero-area).
DEGENERATE_TOL = 1e-10


@dataclass
class Opening:
    """An opening of the lumen (a boundary loop of the user's mesh, closed by a cap).

    ``index``: position in ``Lumen.openings``; ``center`` (3,) [m]: loop centroid (edge-length weighted);
    ``radius`` [m]: mean distance of the loop vertices to ``center``; ``normal`` (3,): unit normal of
    the loop's best-fit plane pointing INTO the lumen; ``loop`` (K,): vertex indices in order;
    ``planar``: False when the loop deviates from its plane by more than ``PLANARITY_TOL`` x radius
    (or crosses itself in it): still an outlet (fan-capped), but not usable as an inlet;
    ``deviation``: its largest out-of-plane deviation as a fraction of ``radius``.
    """

    index: int
    center: np.ndarray
    radius: float
    normal: np.ndarray
    loop: np.ndarray
    planar: bool = True
    deviation: float = 0.0

    @property
    def diameter(self) -> float:
        """2 × radius [m]."""
        return 2.0 * self.radius

    def __repr__(self) -> str:
        c = ", ".join(f"{x * 1e3:.3f}" for x in self.center)
        n = ", ".join(f"{x:.3f}" for x in self.normal)
        flat = "" if self.planar else f", NOT planar (deviation {self.deviation:.2f} of its radius)"
        return (f"Opening({self.index}: center ({c}) mm, diameter {self.diameter * 1e3:.3f} mm, "
                f"inward normal ({n}), {len(self.loop)} loop vertices{flat})")

    def describe(self, units: str = "mm") -> dict:
        """index, center, radius, inward normal and planarity in mesh ``units`` (for listings and JSON)."""
        s = UNITS[units]
        return {"index": int(self.index), "center": [float(x / s) for x in self.center],
                "radius": float(self.radius / s), "normal": [float(x) for x in self.normal],
                "planar": bool(self.planar), "deviation": float(self.deviation), "units": units}


def at(p, units: str = "m") -> str:
    """A point [m] written in mesh ``units``: "(x, y, z) mm" (where a refusal happened)."""
    s = UNITS.get(units, 1.0)
    return "(" + ", ".join(f"{float(x) / s:.4g}" for x in np.asarray(p, float).reshape(-1)) + f") {units}"


@dataclass
class Repaired:
    vertices: np.ndarray
    faces: np.ndarray
    cap_faces: np.ndarray
    openings: list
    normals_flipped: bool


def _fail(source: str, what: str):
    raise ValueError(f"{source}: {what}")


def check_arrays(vertices, faces, source: str) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        _fail(source, f"vertices must be an (V, 3) array with V >= 3, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1:
        _fail(source, f"faces must be an (F, 3) integer array with F >= 1, got shape {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.all(np.mod(f, 1) == 0):
            _fail(source, "faces must hold integer vertex indices")
        f = f.astype(np.int64)
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        _fail(source, f"faces index vertices outside 0..{len(v) - 1} (min {f.min()}, max {f.max()})")
    bad = ~np.isfinite(v).all(axis=1)
    used_bad = np.flatnonzero(bad[f].any(axis=1))
    if len(used_bad):
        _fail(source, f"{len(used_bad)} triangle(s) have NaN or infinite vertex coordinates "
                      f"(first: triangle {used_bad[0]})")
    return v, f


def merge_vertices(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than MERGE_TOL × bbox diagonal (STL stores each triangle's corners apart);
    drop unreferenced vertices."""
    used = np.unique(f)
    diag = float(np.linalg.norm(v[used].max(0) - v[used].min(0)))
    tol = max(diag * MERGE_TOL, np.finfo(float).tiny)
    key = np.round(v / tol).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    f = inv[f]
    used, f = np.unique(f, return_inverse=True)
    return v[first[used]], f.reshape(-1, 3)


def check_triangles(v: np.ndarray, f: np.ndarray, source: str, units: str = "m") -> None:
    e = v[f[:, [1, 2, 0]]] - v[f]
    area2 = np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1)
    longest2 = (e ** 2).sum(-1).max(1)
    bad = np.flatnonzero((area2 <= 2 * DEGENERATE_TOL * longest2) | (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2])
                         | (f[:, 0] == f[:, 2]))
    if len(bad):
        _fail(source, f"{len(bad)} zero-area (degenerate) triangle(s) after merging duplicate vertices "
                      f"(first: triangle {bad[0]} at {at(v[f[bad[0]]].mean(0), units)})")
    _, first, count = np.unique(np.sort(f, axis=1), axis=0, return_index=True, return_counts=True)
    if (count > 1).any():
        k = int(first[np.flatnonzero(count > 1)[0]])
        _fail(source, f"{int((count > 1).sum())} triangle(s) appear more than once (first: triangle {k} at "
                      f"{at(v[f[k]].mean(0), units)}); a lumen wall is a single sheet")


def edge_table(f: np.ndarray):
    """Directed half-edges (a→b) of each face, the undirected edge id of each, and per-edge use count."""
    he = np.stack([f, np.roll(f, -1, axis=1)], axis=-1).reshape(-1, 2)
    und = np.sort(he, axis=1)
    n = int(f.max()) + 1
    key = und[:, 0].astype(np.int64) * n + und[:, 1]  # 1D keys: np.unique(axis=0) is ~10× slower
    ukey, eid, count = np.unique(key, return_inverse=True, return_counts=True)
    uniq = np.stack([ukey // n, ukey % n], axis=1)
    return he, eid.reshape(-1), uniq, count


def _components(n_vert: int, f: np.ndarray) -> np.ndarray:
    rows = np.repeat(np.arange(len(f)), 3)
    g = coo_matrix((np.ones(len(rows)), (rows, f.reshape(-1))), shape=(len(f), n_vert)).tocsr()
    adj = (g @ g.T).tocsr()  # faces sharing a vertex
    _, labels = connected_components(adj, directed=False)
    return labels


def orient_consistently(f: np.ndarray, source: str, v=None, units: str = "m") -> np.ndarray:
    """Flip faces so that every interior edge is traversed in opposite directions by its two faces.
    Returns the flip mask. Raises for a non-orientable surface."""
    he, eid, uniq, count = edge_table(f)
    if (count > 2).any():
        k = int(np.flatnonzero(count > 2)[0])
        _fail(source, f"{int((count > 2).sum())} non-manifold edge(s) shared by more than two triangles "
                      f"(first: between vertices {uniq[k].tolist()}"
                      + (f" at {at(v[uniq[k]].mean(0), units)})" if v is not None else ")"))
    face_of = np.repeat(np.arange(len(f)), 3)
    order = np.argsort(eid, kind="stable")
    e_sorted = eid[order]
    pair = np.flatnonzero(e_sorted[1:] == e_sorted[:-1])
    h0, h1 = order[pair], order[pair + 1]
    fa, fb = face_of[h0], face_of[h1]
    same = (he[h0, 0] == he[h1, 0]).astype(np.int8)  # both traverse the edge the same way: one must flip
    n = len(f)
    # adjacency weighted 1 (opposite traversal, consistent) or 2 (same traversal: one of the two flips)
    w = same.astype(np.float64) + 1.0
    adj = coo_matrix((np.r_[w, w], (np.r_[fa, fb], np.r_[fb, fa])), shape=(n, n)).tocsr()
    flip = np.zeros(n, dtype=bool)
    seen = np.zeros(n, dtype=bool)
    pieces = 0
    for root in range(n):
        if seen[root]:
            continue
        pieces += 1
        if pieces > 1:
            # the body is vertex-connected (checked before) but not edge-connected
            where = f" at {at(v[f[root]].mean(0), units)}" if v is not None else ""
            _fail(source, "non-manifold vertex: parts of the surface touch at a vertex only (not along "
                          f"an edge), e.g. at triangle {root}{where}")
        order_bfs, pred = breadth_first_order(adj, root, directed=False, return_predecessors=True)
        seen[order_bfs] = True
        nodes = order_bfs[1:]
        must_flip = (np.asarray(adj[nodes, pred[nodes]]).reshape(-1) == 2.0).tolist()
        for node, p, m in zip(nodes.tolist(), pred[nodes].tolist(), must_flip):
            flip[node] = flip[p] ^ m
    if ((same.astype(bool)) != (flip[fa] ^ flip[fb])).any():
        _fail(source, "the surface is not orientable (no consistent inside/outside, e.g. a Möbius-like strip)")
    return flip


def _segments_cross_2d(p: np.ndarray) -> bool:
    """True if the closed 2D polygon p (K,2) has two non-adjacent edges that properly intersect."""
    k = len(p)
    a, b = p, np.roll(p, -1, axis=0)

    def orient(o, u, w):  # sign of (u - o) × (w - o), broadcast over pairs
        return (u[..., 0] - o[..., 0]) * (w[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (w[..., 0] - o[..., 0])

    i, j = np.triu_indices(k, 2)
    keep = ~((i == 0) & (j == k - 1))
    i, j = i[keep], j[keep]
    d1, d2 = orient(a[i], b[i], a[j]), orient(a[i], b[i], b[j])
    d3, d4 = orient(a[j], b[j], a[i]), orient(a[j], b[j], b[i])
    return bool(((d1 * d2 < 0) & (d3 * d4 < 0)).any())


def boundary_loops(f: np.ndarray, source: str, v=None, units: str = "m") -> list[np.ndarray]:
    """Ordered boundary loops, each following the direction of its (consistently oriented) faces."""
    he, eid, _, count = edge_table(f)
    bnd = he[count[eid] == 1]
    if len(bnd) == 0:
        return []
    starts, n_out = np.unique(bnd[:, 0], return_counts=True)
    if (n_out > 1).any():
        vtx = int(starts[np.flatnonzero(n_out > 1)[0]])
        where = f" at {at(v[vtx], units)}" if v is not None else ""
        _fail(source, f"self-intersecting hole: boundary loops touch or cross at vertex {vtx}{where} "
                      f"(a hole must be a simple loop to be an opening)")
    nxt = dict(zip(bnd[:, 0].tolist(), bnd[:, 1].tolist()))
    loops, done = [], set()
    for s in bnd[:, 0].tolist():
        if s in done:
            continue
        loop = [s]
        done.add(s)
        cur = nxt[s]
        while cur != s:
            if cur in done or cur not in nxt:
                _fail(source, f"self-intersecting hole at vertex {cur}")
            loop.append(cur)
            done.add(cur)
            cur = nxt[cur]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def loop_geometry(v: np.ndarray, loop: np.ndarray, source: str, index: int, planarity_tol: float, units="m"):
    """(center, radius, plane normal, planar, deviation/radius) of a boundary loop. A loop off its
    plane by more than ``planarity_tol`` x radius, or crossing itself in it, is flagged (planar False),
    not refused: it is still an outlet, capped by a fan from its centre."""
    x = v[loop]
    if len(loop) < 3:
        _fail(source, f"hole {index} has only {len(loop)} boundary edges")
    seg = np.linalg.norm(np.roll(x, -1, axis=0) - x, axis=1)
    mid = 0.5 * (x + np.roll(x, -1, axis=0))
    center = (mid * seg[:, None]).sum(0) / seg.sum()
    radius = float(np.linalg.norm(x - center, axis=1).mean())
    _, _, vt = np.linalg.svd(x - center)
    normal = vt[2]
    dev = float(np.abs((x - center) @ normal).max()) / max(radius, np.finfo(float).tiny)
    planar = dev <= planarity_tol
    if planar:
        p2 = np.stack([(x - center) @ vt[0], (x - center) @ vt[1]], axis=1)
        planar = not _segments_cross_2d(p2)
    return center, radius, normal, planar, dev


def _segments_hit_triangles(p0, p1, tri) -> bool:
    """True if any segment (p0[i], p1[i]) crosses any triangle tri[j] (proper crossing, Möller–Trumbore)."""
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    d = (p1 - p0)[:, None]
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = (e1 * h).sum(-1)
    ok = np.abs(det) > 1e-30
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    sv = p0[:, None] - a
    u = inv * (sv * h).sum(-1)
    q = np.cross(sv, e1)
    w = inv * (d * q).sum(-1)
    t = inv * (e2 * q).sum(-1)
    eps = 1e-9
    return bool((ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)).any())


def check_caps_apart(v, f, cap_sets, source: str, units: str = "m") -> None:
    """Refuse two openings whose caps cross in space (holes that cross each other)."""
    for i in range(len(cap_sets)):
        for j in range(i + 1, len(cap_sets)):
            (li, gi, fi), (lj, gj, fj) = cap_sets[i], cap_sets[j]
            ri = np.linalg.norm(v[li] - gi[0], axis=1).max()
            rj = np.linalg.norm(v[lj] - gj[0], axis=1).max()
            if np.linalg.norm(gi[0] - gj[0]) > ri + rj:
                continue
            for fa, fb in ((fi, fj), (fj, fi)):
                ta, tb = f[fa], f[fb]
                e = np.concatenate([ta[:, [0, 1]], ta[:, [1, 2]], ta[:, [2, 0]]])
                if _segments_hit_triangles(v[e[:, 0]], v[e[:, 1]], v[tb]):
                    _fail(source, f"the openings around {at(gi[0], units)} and {at(gj[0], units)} cross "
                                  f"each other (their caps intersect): the mesh's holes overlap there")


def signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def repair(vertices, faces, *, source: str, cap_faces=None, planarity_tol: float = PLANARITY_TOL,
           units: str = "m") -> Repaired:
    """Checks, merges, orients outward and caps a lumen surface (see the module docstring). ``vertices``
    are in metres; ``units`` is only how refusals write the place they name."""
    v, f = check_arrays(vertices, faces, source)
    caps_in = None
    if cap_faces is not None:
        caps_in = np.asarray(cap_faces, dtype=bool).reshape(-1)
        if caps_in.shape != (len(f),):
            _fail(source, f"cap_faces must be a bool array of length F = {len(f)}, got shape {caps_in.shape}")
    v, f = merge_vertices(v, f)
    check_triangles(v, f, source, units)
    labels = _components(len(v), f)
    n_bodies = int(labels.max()) + 1
    if n_bodies > 1:
        sizes = np.bincount(labels)
        second = int(np.argsort(sizes)[-2])
        _fail(source, f"the mesh has {n_bodies} disjoint bodies (triangle counts {sorted(sizes.tolist(), reverse=True)[:6]}; "
                      f"the second largest around {at(v[np.unique(f[labels == second])].mean(0), units)}): "
                      f"a lumen must be one connected surface")
    flip = orient_consistently(f, source, v, units)
    f_in = f.copy()
    f = np.where(flip[:, None], f[:, ::-1], f)
    loops = boundary_loops(f, source, v, units)
    geo = [loop_geometry(v, lp, source, i, planarity_tol, units) for i, lp in enumerate(loops)]
    is_cap = np.zeros(len(f), dtype=bool) if caps_in is None else caps_in.copy()
    if loops:
        new_v, new_f = [v], [f]
        nv = len(v)
        for lp, (center, *_) in zip(loops, geo):
            a, b = lp, np.roll(lp, -1)
            # the loop runs along its faces' edges a→b, so the cap traverses them b→a
            new_f.append(np.stack([b, a, np.full(len(lp), nv)], axis=1))
            new_v.append(center[None])
            nv += 1
        v = np.concatenate(new_v)
        f = np.concatenate(new_f)
        is_cap = np.concatenate([is_cap, np.ones(len(f) - len(is_cap), dtype=bool)])
    # the surface is now closed and consistently oriented: make it outward
    if signed_volume(v, f) < 0:
        f = f[:, ::-1].copy()
        flip = ~flip
    if loops:
        # a cap's own edges must be manifold too (two loops sharing no vertex may still overlap in space,
        # which the BVH tolerates but the user should hear about: keep it simple and refuse crossing caps)
        he, eid, _, count = edge_table(f)
        if (count != 2).any():
            _fail(source, "capping the holes did not close the surface (a hole touches another)")
    # the user's triangles were flipped if most of their area had to be reversed
    n_in = len(f_in)
    e = np.cross(v[f_in[:, 1]] - v[f_in[:, 0]], v[f_in[:, 2]] - v[f_in[:, 0]])
    area = np.linalg.norm(e, axis=1)
    normals_flipped = bool(area[flip[:n_in]].sum() > 0.5 * area.sum())
    openings = []
    cap_sets = []  # (loop, geometry, indices of its cap faces): flagged patches first, then new caps
    if caps_in is not None and caps_in.any():
        # openings given as flagged cap patches: each patch's boundary is its loop
        cap_idx = np.flatnonzero(caps_in)
        lab = _components(len(v), f[cap_idx])
        for k in range(int(lab.max()) + 1):
            mine = cap_idx[lab == k]
            lps = boundary_loops(f[mine], source)
            if len(lps) != 1:
                _fail(source, f"cap patch {k} has {len(lps)} boundary loops (a cap must be a disc)")
            cap_sets.append((lps[0], loop_geometry(v, lps[0], source, k, np.inf, units), mine))
    if loops:
        first = len(f) - sum(len(lp) for lp in loops)
        for lp, g in zip(loops, geo):
            cap_sets.append((lp, g, np.arange(first, first + len(lp))))
            first += len(lp)
    check_caps_apart(v, f, cap_sets, source, units)
    for i, (lp, (center, radius, normal, planar, dev), mine) in enumerate(cap_sets):
        fc = f[mine]
        out = np.cross(v[fc[:, 1]] - v[fc[:, 0]], v[fc[:, 2]] - v[fc[:, 0]]).sum(0)  # cap's outward area vector
        n = -normal if np.dot(normal, out) > 0 else normal
        openings.append(Opening(index=i, center=center, radius=radius, normal=n / np.linalg.norm(n), loop=lp,
                                planar=bool(planar), deviation=float(dev)))
    return Repaired(vertices=v, faces=f.astype(np.int32), cap_faces=is_cap, openings=openings,
                    normals_flipped=normals_flipped)

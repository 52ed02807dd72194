"""Cutting a lumen open at an inlet: the plane through a point, normal to the insertion direction.

A closed (watertight) segmentation, as CT/MR tools export it, has no opening to insert through. Given
an inlet point ``p`` inside the lumen near the end of a vessel and the insertion direction ``d`` (into
the lumen), :func:`cut_open` removes the LOCAL piece of surface beyond the plane ``(x - p)·d = 0``: the
cross-section loop of the plane around ``p`` is found (the plane may cross other vessels elsewhere;
those are left alone), and the faces on the far side that are connected to that loop (the cap or end
of the vessel there) are removed; the triangles the loop passes through are split at the plane. The
result has one new planar boundary loop, which the repair caps as an :class:`~.repair.Opening`.

Lengths in metres; ``units`` only sets how refusals write the places they name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .repair import at, edge_table

#: Plane offsets tried, as fractions of the local edge length: a plane through mesh vertices (a voxel
#: staircase lies on lattice planes; a flat cap lies in the plane itself) would make zero-area slivers,
#: so the plane is moved by the first offset that keeps every vertex of the cut faces MIN_GAP away.
OFFSETS = (0.0, 0.13, -0.13, 0.29, -0.29, 0.41, 0.57)
MIN_GAP = 0.02


@dataclass
class Cut:
    """What :func:`cut_open` removed. ``point`` (3,) [m] and ``normal`` (3,) (into the lumen): the plane
    used (``point`` is the inlet point moved along ``normal`` by ``offset`` [m]); ``faces_removed``,
    ``faces_split``; ``depth`` [m]: how far the removed piece reached beyond the plane; ``center``,
    ``radius`` [m]: the new opening (set once the repair capped it)."""

    point: np.ndarray
    normal: np.ndarray
    offset: float
    faces_removed: int
    faces_split: int
    depth: float
    center: np.ndarray | None = None
    radius: float = 0.0

    def describe(self, units: str = "mm") -> str:
        """One sentence: what was cut, in mesh ``units``."""
        from .repair import UNITS

        s = UNITS[units]
        where = f" around {at(self.center, units)}, radius {self.radius / s:.4g} {units}" if self.center is not None else ""
        return (f"cut open by the plane through {at(self.point, units)} normal to {np.round(self.normal, 4).tolist()}: "
                f"{self.faces_removed} faces removed (the end of the vessel, up to {self.depth / s:.4g} {units} beyond "
                f"the plane), {self.faces_split} split; new opening{where}")


def _loops(f, neg, strad, eid, count):
    """Connected groups of straddling faces (one per cross-section loop of the plane)."""
    idx = np.flatnonzero(strad)
    if len(idx) == 0:
        return idx, np.zeros(0, np.int64)
    he_face = np.repeat(np.arange(len(f)), 3)
    crossing = neg[f].reshape(-1) != neg[np.roll(f, -1, axis=1)].reshape(-1)  # half-edge crosses the plane
    e = eid[crossing]
    fc = he_face[crossing]
    order = np.argsort(e, kind="stable")
    e, fc = e[order], fc[order]
    pair = np.flatnonzero(e[1:] == e[:-1])
    n = len(f)
    adj = coo_matrix((np.ones(len(pair)), (fc[pair], fc[pair + 1])), shape=(n, n))
    _, lab = connected_components(adj, directed=False)
    return idx, lab[idx]


def _segments(v, f, s, faces_idx):
    """Per straddling face, its crossing segment (a, b) in the plane, oriented by the face's winding."""
    seg = []
    for k in faces_idx.tolist():
        tri = f[k]
        pts = []
        for j in range(3):
            a, b = tri[j], tri[(j + 1) % 3]
            if (s[a] < 0) != (s[b] < 0):
                t = s[a] / (s[a] - s[b])
                pts.append(v[a] + t * (v[b] - v[a]))
        seg.append(pts[:2])
    return np.asarray(seg)  # (K, 2, 3)


def _contains(seg, p, d, u, w):
    """Even-odd test of ``p`` against the closed polyline made of ``seg`` (projected on the plane (u, w))."""
    a = np.stack([(seg[:, 0] - p) @ u, (seg[:, 0] - p) @ w], 1)
    b = np.stack([(seg[:, 1] - p) @ u, (seg[:, 1] - p) @ w], 1)
    # ray from the origin along +u: count segments crossing it
    straddle = (a[:, 1] > 0) != (b[:, 1] > 0)
    t = a[:, 1] / np.where(straddle, a[:, 1] - b[:, 1], 1.0)
    x = a[:, 0] + t * (b[:, 0] - a[:, 0])
    area = 0.5 * abs(float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()))
    return bool((straddle & (x > 0)).sum() % 2 == 1), area


def cut_open(vertices, faces, cap_faces, point, direction, *, source: str, units: str = "m"):
    """Cut the closed, consistently oriented surface (vertices [m], faces) open at ``point`` [m] across
    ``direction`` (into the lumen). Returns ``(vertices, faces, cap_faces, Cut)``; the new boundary loop
    is left open (the caller's repair caps it). ``ValueError`` (one sentence naming the place) when the
    plane does not cross the vessel around the point, or when the piece beyond it is not the end of
    one vessel (it reaches another cross-section or an existing opening's cap)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    caps = np.asarray(cap_faces, bool)
    p = np.asarray(point, np.float64).reshape(3)
    d = np.asarray(direction, np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    u = np.cross(d, np.eye(3)[int(np.argmin(np.abs(d)))])
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    cent = v[f].mean(1)
    near = np.argsort(np.linalg.norm(cent - p, axis=1))[:200]
    h = float(np.median(np.linalg.norm(v[f[near]] - v[np.roll(f[near], -1, axis=1)], axis=2)))
    he, eid, uniq, count = edge_table(f)
    chosen = None
    nearest = None
    for frac in OFFSETS:
        delta = frac * h
        s = (v - p) @ d - delta
        neg = s < 0
        nneg = neg[f].sum(1)
        strad = (nneg > 0) & (nneg < 3)
        idx, lab = _loops(f, neg, strad, eid, count)
        best = None
        for k in np.unique(lab):
            mine = idx[lab == k]
            seg = _segments(v, f, s, mine)
            inside, area = _contains(seg, p + delta * d, d, u, w)
            c = seg.reshape(-1, 3).mean(0)
            if nearest is None or np.linalg.norm(c - p) < np.linalg.norm(nearest - p):
                nearest = c
            if inside and (best is None or area < best[1]):
                best = (mine, area)
        if best is None:
            continue
        gap = np.abs(s[np.unique(f[best[0]])]).min()
        if gap >= MIN_GAP * h:
            chosen = (best[0], s, neg, delta)
            break
    if chosen is None:
        also = f" (the nearest cross-section is around {at(nearest, units)})" if nearest is not None else ""
        raise ValueError(f"{source}: the plane through the inlet point {at(p, units)} normal to inlet_dir "
                         f"{np.round(d, 4).tolist()} does not cross the vessel around that point{also}: put the "
                         f"inlet point inside the lumen near the end to cut open")
    loop_faces, s, neg, delta = chosen
    # the piece beyond the plane connected to this loop: faces with a vertex on the far side, joined
    # across edges that have an end there (their far-side parts touch)
    nneg = neg[f].sum(1)
    he_face = np.repeat(np.arange(len(f)), 3)
    order = np.argsort(eid, kind="stable")
    e_s = eid[order]
    pair = np.flatnonzero(e_s[1:] == e_s[:-1])
    fa, fb = he_face[order[pair]], he_face[order[pair + 1]]
    edge_neg = neg[uniq[e_s[pair], 0]] | neg[uniq[e_s[pair], 1]]
    ok = edge_neg & (nneg[fa] > 0) & (nneg[fb] > 0)
    n = len(f)
    adj = coo_matrix((np.ones(int(ok.sum())), (fa[ok], fb[ok])), shape=(n, n))
    _, lab = connected_components(adj, directed=False)
    removed = np.isin(lab, np.unique(lab[loop_faces])) & (nneg > 0)
    strad = (nneg > 0) & (nneg < 3)
    other = np.flatnonzero(removed & strad & ~np.isin(np.arange(n), loop_faces))
    if len(other):
        raise ValueError(f"{source}: the plane through {at(p, units)} normal to inlet_dir {np.round(d, 4).tolist()} "
                         f"also crosses the vessel around {at(v[f[other]].mean((0, 1)), units)} on the side that "
                         f"would be cut off: put the inlet point nearer the end of the vessel")
    if (removed & caps).any():
        raise ValueError(f"{source}: cutting at {at(p, units)} normal to inlet_dir {np.round(d, 4).tolist()} would cut "
                         f"off an opening around {at(v[f[removed & caps]].mean((0, 1)), units)}: insert through "
                         f"that opening instead")
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    if area[removed].sum() > area[~removed].sum():
        raise ValueError(f"{source}: inlet_dir {np.round(d, 4).tolist()} at {at(p, units)} points out of the vessel "
                         f"(the cut would keep the smaller part, {area[~removed].sum() / area.sum():.0%} of the "
                         f"surface): reverse it")
    new_pts, key = [], {}

    def cross(a, b):
        k = (min(a, b), max(a, b))
        if k not in key:
            t = s[a] / (s[a] - s[b])
            key[k] = len(v) + len(new_pts)
            new_pts.append(v[a] + t * (v[b] - v[a]))
        return key[k]

    pieces = []
    for k in loop_faces.tolist():
        tri = f[k].tolist()
        sg = [not neg[i] for i in tri]  # True: kept side
        lone = next(j for j in range(3) if sum(sg) == 1 and sg[j] or sum(sg) == 2 and not sg[j])
        a, b, c = tri[lone], tri[(lone + 1) % 3], tri[(lone + 2) % 3]
        xab, xca = cross(a, b), cross(c, a)
        if sum(sg) == 1:  # only a is kept
            pieces.append((a, xab, xca))
        else:  # b and c kept: the quad (xab, b, c, xca)
            pieces += [(xab, b, c), (xab, c, xca)]
    keep = ~removed
    out_v = np.concatenate([v, np.asarray(new_pts).reshape(-1, 3)])
    out_f = np.concatenate([f[keep], np.asarray(pieces, np.int64).reshape(-1, 3)])
    out_c = np.concatenate([caps[keep], np.zeros(len(pieces), bool)])
    depth = float(max(0.0, -s[np.unique(f[removed])].min()))
    cut = Cut(point=p + delta * d, normal=d, offset=float(delta), faces_removed=int(removed.sum()) - len(loop_faces),
              faces_split=len(loop_faces), depth=depth)
    return out_v, out_f, out_c, cut

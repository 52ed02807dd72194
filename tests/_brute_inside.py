"""An independent inside-the-lumen check of a rod's centreline: numpy only, no warp and none of
:mod:`warp_rods.vessels._query` (whose ``wall_clearance`` is behind the contact term, ``Lumen.query``
and the navigator's ``WallCheck`` alike, so none of those is an independent reference).

* Check points: the nodes and ``ceil(h / (0.5 r))`` intervals on every edge of length h, so that
  consecutive points are at most r/2 apart along the whole centreline.
* Distance: brute force, float64 point–triangle distance (Ericson, Real-Time Collision Detection
  5.1.5, written out here in numpy) to every triangle whose centroid is within (reach + its largest
  circumradius) of the point (a scipy KD-tree only picks candidates; a triangle can be no closer
  than its centroid minus its circumradius, so none within ``reach`` is missed).
* Side: the generalised winding number (Van Oosterom & Strackee solid angles over ALL faces of the
  closed surface, caps included) of the first node only. Why one point suffices: if every check
  point is at distance ≥ r from every face and consecutive points are < r apart, the segment between
  two consecutive points lies inside the union of their two wall-free balls of radius r, so it
  crosses no face: all check points (the whole centreline) are on the first node's side.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def check_points(x: np.ndarray, radius: float, spacing_fraction: float = 0.5) -> np.ndarray:
    """The nodes of the polyline ``x`` (N+1, 3) and ceil(h/(fraction·r)) intervals on each edge, in
    order along the centreline (consecutive points ≤ fraction·r apart)."""
    x = np.asarray(x, float)
    pts = [x[:1]]
    for a, b in zip(x[:-1], x[1:]):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / (spacing_fraction * radius))))
        t = np.arange(1, k + 1)[:, None] / k
        pts.append(a + t * (b - a))
    return np.concatenate(pts)


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Float64 distance from points p (M, 3) to triangles (a, b, c) (M, 3 each), row by row."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    q = np.empty_like(p)
    done = np.zeros(len(p), bool)

    def put(mask, val):
        m = mask & ~done
        q[m] = val[m]
        done[m] = True

    put((d1 <= 0) & (d2 <= 0), a)
    put((d3 >= 0) & (d4 <= d3), b)
    put((d6 >= 0) & (d5 <= d6), c)
    with np.errstate(divide="ignore", invalid="ignore"):
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / (d1 - d3))[:, None])
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / (d2 - d6))[:, None])
        put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
            b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None])
        den = 1.0 / (va + vb + vc)
        put(np.ones(len(p), bool), a + ab * (vb * den)[:, None] + ac * (vc * den)[:, None])
    return np.linalg.norm(p - q, axis=1)


def winding_number(p: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> float:
    """Generalised winding number of the point p about the triangle surface (1 inside a closed,
    outward-oriented surface, 0 outside)."""
    t = np.asarray(vertices, float)[np.asarray(faces)] - np.asarray(p, float)
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
           + np.einsum("ij,ij->i", c, a) * lb)
    return float(np.sum(2.0 * np.arctan2(num, den)) / (4.0 * np.pi))


class BruteWall:
    """Brute-force distances to a triangle surface (vertices [m], faces (F, 3)), see the module."""

    def __init__(self, vertices, faces):
        self.vertices = np.asarray(vertices, float)
        self.faces = np.asarray(faces, np.int64).reshape(-1, 3)
        tri = self.vertices[self.faces]
        self.centroid = tri.mean(axis=1)
        self.circum = float(np.max(np.linalg.norm(tri - self.centroid[:, None], axis=2)))
        self.tree = cKDTree(self.centroid)

    def distance(self, points, reach: float) -> np.ndarray:
        """Distance of each point to the surface [m], capped at ``reach`` (no face nearer)."""
        p = np.asarray(points, float)
        cand = self.tree.query_ball_point(p, reach + self.circum)
        rows = np.repeat(np.arange(len(p)), [len(c) for c in cand])
        cols = np.concatenate([np.asarray(c, np.int64) for c in cand]) if len(rows) else np.zeros(0, np.int64)
        out = np.full(len(p), float(reach))
        if len(rows):
            tri = self.vertices[self.faces[cols]]
            d = point_triangle_distance(p[rows], tri[:, 0], tri[:, 1], tri[:, 2])
            np.minimum.at(out, rows, d)
        return out

    def rod_inside(self, centerline, radius: float, reach: float | None = None):
        """(inside, clearance): ``inside`` True when every check point of the centreline is ≥ r from
        every face and the first node's winding number is 1 (to 1e-6): the whole centreline is on
        the lumen side and its surface clears the wall at every check point; ``clearance`` the
        smallest distance − r over the check points [m] (capped at reach − r)."""
        pts = check_points(centerline, radius)
        d = self.distance(pts, reach if reach is not None else 4.0 * radius)
        wn = winding_number(pts[0], self.vertices, self.faces)
        clear = float(np.min(d) - radius)
        return bool(clear >= 0.0 and abs(wn - 1.0) < 1e-6), clear

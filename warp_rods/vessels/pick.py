"""A target from a click: the ray a viewer casts through the vessel, and the lumen point on it.

A click on a vessel drawn from outside casts a ray that enters the lumen through the wall and
leaves it through the wall opposite; the target is the point of that chord farthest from the wall
(the local centre of the vessel as seen along the ray), so the target is inside the vessel the
user clicked, not on its wall. Cap faces (openings) are not walls: a ray through an opening enters
the lumen there. NumPy only (float64 Möller–Trumbore over every wall face; ~20 ms for 400k faces).
"""

from __future__ import annotations

import numpy as np

#: Points sampled along the chord to find the one farthest from the wall.
CHORD_SAMPLES = 65


def ray_hits(vertices: np.ndarray, faces: np.ndarray, origin, direction) -> np.ndarray:
    """Ray parameters t > 0 [units of ``direction``] of every crossing of the ray with the
    triangles ``faces`` of ``vertices``, sorted (Möller–Trumbore, float64)."""
    o = np.asarray(origin, float)
    d = np.asarray(direction, float)
    v0, v1, v2 = (np.asarray(vertices, float)[np.asarray(faces)[:, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-30 * np.maximum(np.einsum("ij,ij->i", e1, e1), 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - v0
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0)
    return np.sort(t[hit])


def target_on_ray(lumen, origin, direction, *, min_clearance: float = 0.0) -> np.ndarray:
    """The lumen point [m] a click casting the ray ``origin`` + t·``direction`` (metres, world
    frame) selects: on the first stretch of the ray inside the lumen, the point farthest from the
    wall. ``ValueError`` when the ray misses the vessel or that point's clearance is at most
    ``min_clearance`` [m] (e.g. the rod radius: the tip could not get there)."""
    o = np.asarray(origin, float).reshape(3)
    d = np.asarray(direction, float).reshape(3)
    n = float(np.linalg.norm(d))
    if not (np.all(np.isfinite(o)) and np.isfinite(n) and n > 0.0):
        raise ValueError(f"the click's ray must have a finite origin and a nonzero direction, got {o}, {d}")
    d = d / n
    walls = np.asarray(lumen.faces)[~np.asarray(lumen.cap_faces, bool)]
    t = ray_hits(lumen.vertices, walls, o, d)
    if len(t) == 0:
        raise ValueError("the click is not on the vessel: its ray crosses no wall")
    # stretches between successive crossings (from the origin if it lies inside): the first whose
    # midpoint is inside the lumen is where the ray runs through the vessel
    bounds = np.concatenate([[0.0], t])
    # a ray through a mesh edge or vertex crosses every triangle there at (nearly) the same t: one
    # crossing, not a stretch of zero length between two
    extent = float(np.max(np.ptp(np.asarray(lumen.vertices, float), axis=0)))
    bounds = bounds[np.concatenate([[True], np.diff(bounds) > 1e-9 * max(extent, float(t[-1]))])]
    if len(bounds) < 2:
        raise ValueError("the click is not on the vessel: its ray crosses no wall")
    mids = o + 0.5 * (bounds[:-1] + bounds[1:])[:, None] * d
    inside = np.asarray(lumen.query(mids).inside, bool)
    k = int(np.argmax(inside)) if inside.any() else -1
    if k < 0:
        raise ValueError("the click's ray does not pass through the lumen (it only grazes the wall)")
    s = np.linspace(bounds[k], bounds[k + 1], CHORD_SAMPLES)[1:-1]
    pts = o + s[:, None] * d
    q = lumen.query(pts)
    clear = np.where(np.asarray(q.inside, bool), np.asarray(q.clearance, float), -np.inf)
    j = int(np.argmax(clear))
    if not clear[j] > min_clearance:
        raise ValueError(f"the clicked vessel is too narrow there: {clear[j] * 1e3:.3g} mm from the wall at its "
                         f"centre, at most the rod radius {min_clearance * 1e3:.3g} mm")
    return pts[j]


__all__ = ["CHORD_SAMPLES", "ray_hits", "target_on_ray"]

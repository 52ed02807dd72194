"""Boundaries of simulated workspaces (host side, NumPy/SciPy).

* Planar (φ × Λ grid): the boundary is the image of the parameter rectangle's edges — the φ_max
  (φ = 180°: inner) trajectory, the Λ_max iso-load curve (outer), and the φ_min and Λ_min edges
  near (1, 0) — because the map (φ, Λ) → tip is one-to-one over the workspace (its Jacobian has
  one sign, as :func:`analytic.inverse` notes): :func:`planar_boundary`.
* 3D: a point cloud has no unique surface; we give the *convex hull per slice* along the rod axis
  x (:func:`slice_hulls`: the outer surface) and the *radial profile* r_min(x), r_max(x) of the
  distance from the axis (:func:`radial_profile`: for an axially magnetised rod the workspace is a
  solid of revolution about x, and this profile is its meridian, the planar band).
"""

from __future__ import annotations

import numpy as np

__all__ = ["planar_boundary", "polyline_distance", "boundary_distance", "radial_profile", "slice_hulls"]


def planar_boundary(wmap) -> np.ndarray:
    """(k, 2) closed polygon (not repeated) of a planar sweep's workspace, counter-clockwise from
    (1, 0): the φ_min trajectory, the Λ_max curve over increasing φ, the φ_max trajectory back
    and the Λ_min curve over decreasing φ."""
    sw = wmap.sweep
    phi = np.arctan2(sw.directions[:, 1], sw.directions[:, 0])
    order = np.argsort(phi)
    tips = wmap.grid("tip_over_L")[order][..., :2]  # (rods by φ, loads, 2)
    low_phi = tips[0]
    outer = tips[1:, -1]
    high_phi = tips[-1, ::-1][1:]
    low_load = tips[-2:0:-1, 0]
    return np.vstack([low_phi, outer, high_phi, low_load])


def polyline_distance(points, polyline, *, closed: bool = True) -> np.ndarray:
    """Distance of each point (n, 2|3) to the polyline (m, 2|3) (segments, closed if asked)."""
    p = np.asarray(points, dtype=float)
    a = np.asarray(polyline, dtype=float)
    b = np.roll(a, -1, axis=0) if closed else a[1:]
    a = a if closed else a[:-1]
    ab = b - a
    den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    best = np.full(len(p), np.inf)
    for chunk in range(0, len(p), 2048):
        q = p[chunk : chunk + 2048, None, :]
        t = np.clip(np.einsum("nij,ij->ni", q - a[None], ab) / den, 0.0, 1.0)
        d = np.linalg.norm(q - (a[None] + t[..., None] * ab[None]), axis=2)
        best[chunk : chunk + 2048] = d.min(axis=1)
    return best


def boundary_distance(simulated, reference) -> dict:
    """Largest distances between two closed boundaries: of simulated vertices from the reference
    polygon, of reference vertices from the simulated polygon, and their max (Hausdorff)."""
    s2r = float(polyline_distance(simulated, reference).max())
    r2s = float(polyline_distance(reference, simulated).max())
    return {"simulated_to_reference": s2r, "reference_to_simulated": r2s, "hausdorff": max(s2r, r2s)}


def radial_profile(points, bins: int = 24, axis: int = 0) -> dict:
    """Slices along ``axis``: centre, r_min and r_max of the distance from that axis per slice."""
    p = np.asarray(points, dtype=float)
    x = p[:, axis]
    r = np.linalg.norm(np.delete(p, axis, axis=1), axis=1)
    edges = np.linspace(x.min(), x.max(), bins + 1)
    idx = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    out = {"x": [], "r_min": [], "r_max": [], "count": []}
    for k in range(bins):
        sel = idx == k
        if not np.any(sel):
            continue
        out["x"].append(0.5 * (edges[k] + edges[k + 1]))
        out["r_min"].append(float(r[sel].min()))
        out["r_max"].append(float(r[sel].max()))
        out["count"].append(int(sel.sum()))
    return {k: np.asarray(v) for k, v in out.items()}


def slice_hulls(points, bins: int = 12, axis: int = 0) -> list[dict]:
    """Convex hull of the cross-section of the point cloud in each of ``bins`` slices along
    ``axis``: a list of {"x": slice centre, "polygon": (k, 2) hull vertices (the other two
    coordinates, counter-clockwise)}; slices with fewer than 3 non-collinear points are skipped."""
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(points, dtype=float)
    x = p[:, axis]
    rest = np.delete(p, axis, axis=1)
    edges = np.linspace(x.min(), x.max(), bins + 1)
    idx = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    hulls = []
    for k in range(bins):
        q = rest[idx == k]
        if len(q) < 3:
            continue
        try:
            h = ConvexHull(q)
        except QhullError:
            continue
        hulls.append({"x": 0.5 * (edges[k] + edges[k + 1]), "polygon": q[h.vertices]})
    return hulls

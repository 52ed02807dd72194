"""Fast wall-clearance checks of rod sample points, on preallocated arrays.

The navigation checks every increment (and every slid warm start) that the rod's surface stays
inside the lumen. This is the package's one clearance routine
(:func:`warp_rods.vessels._query.wall_clearance`, also behind :meth:`Lumen.query` and the contact
term): the float64 distance to the nearest WALL face, and, where asked (``signed=True``), the side
of the capped surface by the pseudo-normal of its closest feature (as :meth:`Lumen.query`: a point
beyond an opening's cap is outside). Clearance g = d − r [m], negative when the surface pokes out.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64, vec3
from ..vessels._query import WallMesh, wall_clearance

wp.set_module_options({"enable_backward": False})


@wp.kernel
def wall_clearance_kernel(
    wall: WallMesh,
    full: WallMesh,
    points: wp.array(dtype=vec3),
    radius: f64,
    max_dist: f64,
    with_sign: int,
    # outputs
    clearance: wp.array(dtype=f64),
):
    i = wp.tid()
    p = points[i]
    found, d, q, outside, rim, f, region, k0, k1 = wall_clearance(wall, p, max_dist)
    if with_sign != 0:
        # the side of the capped surface (as Lumen.query): outside beyond a cap too. The capped
        # surface holds the wall's faces, so its nearest face is no farther than the wall face
        # found: a query bounded by that distance finds the same nearest face as an unbounded
        # one, at a fraction of the cost (unbounded only for a point with no wall within reach)
        bound = f64(1.0e30)
        if found != 0:
            bound = d
        sf, sd, sq, s_out, s_rim, s_f, s_region, s0, s1 = wall_clearance(full, p, bound)
        if s_out != 0:
            d = -d
    clearance[i] = d - radius


class WallCheck:
    """Clearance of up to ``capacity`` points against ``lumen``'s wall (see the module docstring)."""

    def __init__(self, lumen, capacity: int, radius: float, device: str = "cpu"):
        self.lumen = lumen
        self.device = device
        self.radius = float(radius)
        c = lumen._warp_cache(device)
        self._full, self._wall = c["full_query"], c["wall_query"]
        ext = np.ptp(lumen.vertices, axis=0)
        self._max_dist = float(2.0 * np.linalg.norm(ext) + 1.0)
        self.capacity = int(capacity)
        self._points = wp.zeros(self.capacity, dtype=vec3, device=device)
        self._out = wp.zeros(self.capacity, dtype=f64, device=device)

    def clearance(self, points: np.ndarray, *, signed: bool = True, reach: float | None = None) -> np.ndarray:
        """g = wall distance − rod radius [m] for ``points`` (M, 3). ``reach`` [m]: only walls within
        this distance are looked for (the BVH search stays local, ~20× faster); farther points get
        g = reach − r. ``signed``: the side from the winding number (slower)."""
        p = np.ascontiguousarray(points, dtype=np.float64)
        m = len(p)
        if m > self.capacity:
            self.capacity = m
            self._points = wp.zeros(m, dtype=vec3, device=self.device)
            self._out = wp.zeros(m, dtype=f64, device=self.device)
        self._points.assign(np.vstack([p, np.zeros((self.capacity - m, 3))]) if m < self.capacity else p)
        wp.launch(wall_clearance_kernel, dim=m, device=self.device,
                  inputs=[self._wall, self._full, self._points, f64(self.radius),
                          f64(self._max_dist if reach is None else reach), int(signed)],
                  outputs=[self._out])
        return self._out.numpy()[:m].copy()


__all__ = ["WallCheck"]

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
from ..vessels._query import WallMesh, face_point, wall_clearance
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})


#: Neighbours on either side whose side balls a node may use (:func:`wall_clearance_kernel`).
SIDE_WINDOW = wp.constant(4)


@wp.kernel
def wall_clearance_kernel(
    wall: WallMesh,
    full: WallMesh,
    points: wp.array(dtype=vec3),
    radius: f64,
    max_dist: f64,
    with_sign: int,
    hint: wp.array(dtype=wp.int32),
    side_p: wp.array(dtype=vec3),
    side_d: wp.array(dtype=f64),
    side_out: wp.array(dtype=wp.int32),
    use_hint: int,
    known: wp.array(dtype=f64),
    use_known: int,
    # outputs
    clearance: wp.array(dtype=f64),
):
    i = wp.tid()
    p = points[i]
    found = int(0)
    d = max_dist
    if use_known != 0:
        # the unsigned clearance of this very point, capped at max_dist − radius, is known (the
        # same point's sample in the check just made, :func:`wall_clearance_ball_kernel`): only
        # the side is decided here
        if known[i] < max_dist - radius:
            found = 1
            d = known[i] + radius
    else:
        found, d, q, outside, rim, f, region, k0, k1 = wall_clearance(wall, p, max_dist)
    if with_sign != 0 and use_hint != 0:
        # a point closer to where its side was last decided than that point's distance to the
        # capped (closed) surface cannot have crossed it: the same side (a relative 1e-9 margin)
        # (its own or one of its neighbours' in the array: a rod sliding along itself; any such
        # ball, decided earlier or in this launch, is a ball of one side)
        n = side_d.shape[0]
        for k in range(2 * SIDE_WINDOW + 1):
            j = i + wp.where(k % 2 == 0, k / 2, -(k + 1) / 2)  # i, i+1, i−1, ...
            if j >= 0 and j < n:
                rs = side_d[j]
                if rs > f64(0.0) and wp.length(p - side_p[j]) < rs * f64(1.0 - 1.0e-9):
                    out_j = side_out[j]
                    if j != i:
                        side_p[i] = side_p[j]
                        side_d[i] = rs
                        side_out[i] = out_j
                    if out_j != 0:
                        d = -d
                    clearance[i] = d - radius
                    if use_known != 0 and out_j == 0:
                        clearance[i] = known[i]  # bitwise the sample's value
                    return
    if with_sign != 0:
        # the side of the capped surface (as Lumen.query): outside beyond a cap too. The capped
        # surface holds the wall's faces, so its nearest face is no farther than the wall face
        # found: a query bounded by that distance finds the same nearest face as an unbounded
        # one, at a fraction of the cost (unbounded only for a point with no wall within reach)
        bound = f64(1.0e30)
        if found != 0:
            bound = d
        if use_hint != 0 and hint[i] >= 0:
            # or by the distance to the capped surface's face nearest to this point last time
            hq, hr, h0, h1 = face_point(full, hint[i], p)
            bound = wp.min(bound, wp.length(p - hq))
        sf, sd, sq, s_out, s_rim, s_f, s_region, s0, s1 = wall_clearance(full, p, bound)
        if use_hint != 0:
            hint[i] = s_f
            side_p[i] = p
            side_d[i] = f64(0.0)
            if sf != 0:
                side_d[i] = sd
            side_out[i] = s_out
        if s_out != 0:
            d = -d
    clearance[i] = d - radius
    if use_known != 0 and d > f64(0.0):
        clearance[i] = known[i]  # bitwise the sample's value


@wp.kernel
def wall_clearance_ball_kernel(
    wall: WallMesh,
    points: wp.array(dtype=vec3),
    radius: f64,
    reach: f64,
    # the free balls of the last call (radius 0: none), and this call's
    old_center: wp.array(dtype=vec3),
    old_radius: wp.array(dtype=f64),
    window: int,
    # certified points of the last exact call (a point and a lower bound of its clearance there)
    lb_point: wp.array(dtype=vec3),
    lb_value: wp.array(dtype=f64),
    above: wp.array(dtype=f64),
    use_lb: int,
    # outputs
    ball_center: wp.array(dtype=vec3),
    ball_radius: wp.array(dtype=f64),
    clearance: wp.array(dtype=f64),
):
    """Unsigned clearance capped at ``reach`` − r, as :func:`wall_clearance_kernel`, skipping the
    query for a point inside its free ball: a ball, taken where an earlier query of this point
    found no wall face within (reach + its radius), has every point farther than ``reach`` from
    the wall (the distance is 1-Lipschitz), where the capped clearance is reach − r exactly. A
    point outside its ball is queried within 2·reach and takes a new ball there. The balls of
    the ``window`` neighbours on either side count too (a ball is valid for any point in it: a
    rod sliding along itself moves its samples into their neighbours' balls).

    ``use_lb`` = 0 (exact): every point also records itself and a certified lower bound of its
    clearance (``lb_point``, ``lb_value``: the value less the rounding allowance ε). ``use_lb`` = 1
    (only whether every clearance exceeds ``above[0]`` is wanted): a point outside the balls whose
    clearance is certified above ``above[0]`` by a recorded point q of itself or a ``window``
    neighbour, lb(q) − |p − q| > above (1-Lipschitz), gets that lower bound instead of a query
    (and no ball); every value that is ≤ ``above`` is exact, so the minimum's test against it is."""
    i = wp.tid()
    p = points[i]
    n = points.shape[0]
    for k in range(2 * window + 1):
        j = i + wp.where(k % 2 == 0, k / 2, -(k + 1) / 2)  # i, i+1, i−1, i+2, ...
        if j >= 0 and j < n and j < old_radius.shape[0]:
            rb = old_radius[j]
            if rb > f64(0.0) and wp.length(p - old_center[j]) < rb:
                clearance[i] = reach - radius
                ball_center[i] = old_center[j]
                ball_radius[i] = rb
                if use_lb == 0:
                    lb_point[i] = p
                    lb_value[i] = reach - radius  # every point of the ball is farther than reach
                return
    if use_lb != 0:
        best = f64(-1.0e30)
        for k in range(2 * window + 1):
            j = i + wp.where(k % 2 == 0, k / 2, -(k + 1) / 2)
            if j >= 0 and j < n and j < lb_value.shape[0]:
                best = wp.max(best, lb_value[j] - wp.length(p - lb_point[j]))
        if best > above[0]:
            clearance[i] = best
            ball_center[i] = p
            ball_radius[i] = f64(0.0)
            return
    bound = f64(2.0) * reach
    found, d, q, outside, rim, f, region, k0, k1 = wall_clearance(wall, p, bound)
    if found == 0:
        d = bound
    # float32 rounding of the BVH's pick (8 ulp of |p|) and a relative 1e-4
    eps = f64(1.0e-4) * d + f64(1.0e-9) + f64(8.0 * 1.1920929e-7) * wp.length(p)
    ball_center[i] = p
    ball_radius[i] = wp.max(d - reach - eps, f64(0.0))
    clearance[i] = wp.min(d, reach) - radius
    if use_lb == 0:
        lb_point[i] = p
        lb_value[i] = wp.min(d, reach) - radius - eps


#: Neighbours on either side whose free balls a point may use (:func:`wall_clearance_ball_kernel`).
BALL_WINDOW = 12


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
        self._balls = {}
        self._hints = {}
        self._known = None
        self._views = {}  # m → view of the first m points
        self._above = wp.zeros(1, dtype=f64, device=device)
        self._no_known = wp.zeros(1, dtype=f64, device=device)
        self._no_hint = (wp.zeros(1, dtype=wp.int32, device=device), wp.zeros(1, dtype=vec3, device=device),
                         wp.zeros(1, dtype=f64, device=device), wp.zeros(1, dtype=wp.int32, device=device))

    def clearance(self, points: np.ndarray, *, signed: bool = True, reach: float | None = None,
                  balls: str | None = None, known: np.ndarray | None = None,
                  above: float | None = None) -> np.ndarray:
        """g = wall distance − rod radius [m] for ``points`` (M, 3). ``reach`` [m]: only walls within
        this distance are looked for (the BVH search stays local, ~20× faster); farther points get
        g = reach − r. ``signed``: the side from the capped surface's pseudo-normal (slower). ``balls`` (unsigned,
        with ``reach``): the name of a set of points queried again and again (the rod's samples,
        same order each call): each keeps a free ball (:func:`wall_clearance_ball_kernel`) in
        which it needs no query; signed: each remembers its nearest face of the capped surface,
        whose distance bounds the next sign query; same values either way. ``known`` (signed, with
        ``reach``): the unsigned clearances of these very points, capped at ``reach`` − r (an
        unsigned call with the same ``reach`` just made, e.g. on the rod's samples that include
        them): the wall query is skipped and only the side decided (a point inside gets exactly
        its ``known`` value). ``above`` [m] (unsigned, with ``balls``): only whether every value
        exceeds it is wanted: a point certified above it by one the last exact call of the same
        ``balls`` recorded (itself or a neighbour, by the 1-Lipschitz distance) is not queried and
        gets that lower bound; every value ≤ ``above`` is exact (:func:`wall_clearance_ball_kernel`)."""
        p = np.ascontiguousarray(points, dtype=np.float64)
        m = len(p)
        if m > self.capacity:
            self.capacity = m
            self._points = wp.zeros(m, dtype=vec3, device=self.device)
            self._out = wp.zeros(m, dtype=f64, device=self.device)
        view = self._views.get(m)
        if view is None or view.ptr != self._points.ptr:
            view = self._views[m] = self._points[:m]  # kept: ``launch`` replays for the objects it has seen
        view.assign(p)  # (the rows beyond m are not read: every launch has dim m)
        if balls is not None and not signed and reach is not None:
            cache = self._balls.get(balls)
            if cache is None or cache[0].shape[0] != m or cache[4] != reach:
                z = lambda dtype: wp.zeros(m, dtype=dtype, device=self.device)  # noqa: E731
                cache = [z(vec3), z(f64), z(vec3), z(f64), reach, z(vec3),
                         wp.full(m, -np.inf, dtype=f64, device=self.device)]
                self._balls[balls] = cache
            if above is not None:
                self._above.assign(np.array([float(above)]))  # (an array: the launch is replayed)
            # (the kept view of the first m points: ``launch`` replays a recorded launch only for the
            # array objects it has seen, a new slice each call would record a new launch)
            launch(wall_clearance_ball_kernel, dim=m, device=self.device,
                      inputs=[self._wall, view, f64(self.radius), f64(reach), cache[0], cache[1],
                              BALL_WINDOW, cache[5], cache[6], self._above, int(above is not None)],
                      outputs=[cache[2], cache[3], self._out])
            cache[0], cache[1], cache[2], cache[3] = cache[2], cache[3], cache[0], cache[1]
            return self._out.numpy()[:m].copy()
        hint = self._no_hint
        if balls is not None and signed:
            # the signed side of points queried again and again: each remembers its nearest face
            # of the capped surface, whose distance bounds the next query (same nearest face),
            # and where its side was decided (no query while it stays closer to there than the
            # surface was)
            hint = self._hints.get(balls)
            if hint is None or hint[0].shape[0] != m:
                hint = (wp.full(m, -1, dtype=wp.int32, device=self.device), wp.zeros(m, dtype=vec3, device=self.device),
                        wp.zeros(m, dtype=f64, device=self.device), wp.zeros(m, dtype=wp.int32, device=self.device))
                self._hints[balls] = hint
        use_known = known is not None and signed and reach is not None
        if use_known:
            if self._known is None or self._known.shape[0] < m:
                self._known = wp.zeros(self.capacity, dtype=f64, device=self.device)
            self._known[:m].assign(np.ascontiguousarray(known, dtype=np.float64))
        launch(wall_clearance_kernel, dim=m, device=self.device,
                  inputs=[self._wall, self._full, self._points, f64(self.radius),
                          f64(self._max_dist if reach is None else reach), int(signed), *hint,
                          int(hint is not self._no_hint), self._known if use_known else self._no_known,
                          int(use_known)],
                  outputs=[self._out])
        return self._out.numpy()[:m].copy()


__all__ = ["WallCheck"]

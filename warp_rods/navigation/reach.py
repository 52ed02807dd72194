""""Reached", honestly: the tip's arc length along the route at the target, inside the target's vessel.

A Euclidean ball around the target (the old criterion: max(2 mm, the target's clearance)) is also
satisfied by a tip in a neighbouring vessel that passes within the ball. Here the tip is projected
onto the route (the navigator's windowed projection, so it stays on the branch it followed):

* its **arc length** s_tip is the projection's, extended past the route's end along the last
  segment (a tip beyond the target is beyond it, not "at" the end);
* it counts as **inside the target's vessel** when its distance to the route is at most the local
  lumen radius (the route's wall clearance at s_tip) plus ``margin`` (default the rod radius: the
  centre of a tip inside a round lumen is at most clearance − r from its centreline, so the margin
  only absorbs a route that is not exactly central);
* **reached** when |s_tip − s_target| ≤ ``tolerance`` and inside.

The report gives both the arc-length error and the Euclidean distance to the target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ReachStatus:
    """Where the tip is relative to the target (SI)."""

    reached: bool
    s_tip: float  # tip arc length along the route [m] (extended past the end)
    s_target: float  # target arc length [m]
    arc_error: float  # |s_tip − s_target| [m]
    euclidean: float  # |tip − target| [m]
    route_distance: float  # distance of the tip from the route [m]
    lumen_radius: float  # route clearance at s_tip [m]
    inside: bool  # within lumen_radius + margin of the route

    def as_dict(self) -> dict:
        return {k: (bool(v) if isinstance(v, (bool, np.bool_)) else float(v)) for k, v in self.__dict__.items()}


def extended_arc_length(path, p, s_proj: float) -> float:
    """``s_proj`` [m], or past the route's end: L + (p − end)·t_end when p lies beyond it."""
    if s_proj >= path.length - 1e-12:
        beyond = float(np.dot(np.asarray(p, float) - path.points[-1], path.tangent_at(path.length)))
        return path.length + max(beyond, 0.0)
    return float(s_proj)


def reach_status(path, tip, target, *, tolerance: float, margin: float, s_hint: float | None = None,
                 window: float | None = None, s_target: float | None = None) -> ReachStatus:
    """The tip's :class:`ReachStatus` on ``path`` (a :class:`~warp_rods.navigation.steering.RoutePath`
    ending at the target unless ``s_target`` says where the target lies); ``s_hint``/``window``:
    the windowed projection (m)."""
    if not (np.isfinite(tolerance) and tolerance > 0.0):
        raise ValueError(f"reach tolerance must be > 0 (m), got {tolerance}")
    if not (np.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"reach margin must be >= 0 (m), got {margin}")
    tip = np.asarray(tip, float)
    s_proj, dist = path.project(tip, s_hint, window)
    s_tip = extended_arc_length(path, tip, s_proj)
    st = path.length if s_target is None else float(s_target)
    if s_tip > path.length:
        # beyond the end the projection's distance includes the overshoot: the lateral part counts
        d = tip - path.points[-1]
        t = path.tangent_at(path.length)
        dist = float(np.linalg.norm(d - np.dot(d, t) * t))
    radius = path.clearance_at(min(s_tip, path.length))
    inside = bool(dist <= radius + margin)
    err = abs(s_tip - st)
    return ReachStatus(reached=bool(err <= tolerance and inside), s_tip=s_tip, s_target=st, arc_error=err,
                       euclidean=float(np.linalg.norm(tip - np.asarray(target, float))), route_distance=float(dist),
                       lumen_radius=float(radius), inside=inside)


__all__ = ["ReachStatus", "reach_status", "extended_arc_length"]

"""The steering's one set of limits and gains: field strength and slew, magnet workspace, damping.

Every number the controller may not exceed lives in :class:`SteeringLimits` (retries included:
a retry changes the lookahead and the closed-form overshoot, never a limit). Defaults and why
(chosen parameters, not a device's datasheet):

* ``max_field`` 30 mT, ``min_field`` 2 mT (feedforward floor only): the range of clinical
  electromagnetic navigation systems' uniform fields and of Kim et al. 2019 (tens of mT).
* ``max_field_step`` 3 mT and ``max_turn_deg`` 15° per increment: an electromagnetic system
  slews its coil currents at a finite rate, and a field that turns or grows without bound between
  two quasi-static increments is not one a system can produce. At the viewer's 10 mm/s and 1 mm
  increments these are 30 mT/s and 150°/s; the default navigation's bifurcations (60° over
  ~6 mm) need about 10° per millimetre.
* Magnet: centre ``min_distance`` 60 mm (a Ø 50 mm magnet next to the head) to ``max_distance``
  300 mm from the tip, and never closer than the distance where its largest field is
  ``max_field`` (91 mm for the default N52 Ø 50 × 50 mm magnet at 30 mT: one |B| bound for both sources), at most ``max_magnet_step`` 10 mm of translation and ``max_turn_deg`` of
  axis rotation per increment (a robot arm carrying the magnet moves continuously: no jumps).
* ``damping`` 20 rad/T: the Levenberg damping λ of the closed-loop update in units of the tip
  sensitivity (a free 5 mm tip turns ~50–90 rad/T), so the update takes ~75–95 % of the
  Gauss–Newton step where the tip is free and little where contact pins it (there the
  sensitivity is small and the step would be large and unreliable). ``prior_weight`` [rad/T]
  pulls the command toward the closed-form elastica's (0: pure feedback).
* ``max_heading_step_deg`` 30°: the heading error one update tries to remove (a trust region:
  the sensitivity is a linearisation).
* ``lookahead_radii`` 3: the aim point lies this many local lumen radii (route clearance) ahead
  of the tip's route projection, within [``min_lookahead``, ``max_lookahead``] = [2, 15] mm.

Magnet parameters are scaled by the current standoff (positions in units of the magnet's
distance to the tip), so one damping serves both sources.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


def _check(name: str, value: float, lo: float, hi: float, unit: str, *, open_lo: bool = False) -> float:
    v = float(value)
    ok = math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi
    if not ok:
        br = "(" if open_lo else "["
        raise ValueError(f"{name} must be in {br}{lo:g}, {hi:g}] {unit}, got {value!r}")
    return v


@dataclass(frozen=True)
class SteeringLimits:
    """Limits and gains of the steering controller (SI; see the module docstring for defaults).

    Attributes:
        max_field, min_field: |B| bounds [T] (``min_field``: the closed-form feedforward's floor).
        max_field_step: largest |B_k − B_{k−1}| per increment [T].
        max_turn_deg: largest angle between successive field directions (or magnet axes) [deg].
        min_distance, max_distance: magnet centre to tip distance bounds [m].
        max_magnet_step: largest magnet translation per increment [m].
        damping: Levenberg λ [rad/T] of the closed-loop update.
        prior_weight: weight [rad/T] of the closed-form command in the update (0: feedback only).
        max_heading_step_deg: heading error removed per update at most [deg].
        lookahead_radii, min_lookahead, max_lookahead: aim distance ahead of the tip [-, m, m].
        closed_loop: False uses the closed-form elastica command alone (still rate limited).
    """

    max_field: float = 30e-3
    min_field: float = 2e-3
    max_field_step: float = 3e-3
    max_turn_deg: float = 15.0
    min_distance: float = 0.06
    max_distance: float = 0.30
    max_magnet_step: float = 0.01
    damping: float = 20.0
    prior_weight: float = 10.0
    max_heading_step_deg: float = 30.0
    lookahead_radii: float = 3.0
    min_lookahead: float = 2e-3
    max_lookahead: float = 15e-3
    closed_loop: bool = True

    def __post_init__(self):
        _check("max_field", self.max_field, 0.0, 1.0, "T", open_lo=True)
        _check("min_field", self.min_field, 0.0, self.max_field, "T (at most max_field)", open_lo=True)
        _check("max_field_step", self.max_field_step, 0.0, 1.0, "T per increment", open_lo=True)
        _check("max_turn_deg", self.max_turn_deg, 0.0, 180.0, "deg per increment", open_lo=True)
        _check("min_distance", self.min_distance, 0.0, 10.0, "m", open_lo=True)
        _check("max_distance", self.max_distance, self.min_distance, 10.0, "m (at least min_distance)")
        _check("max_magnet_step", self.max_magnet_step, 0.0, 1.0, "m per increment", open_lo=True)
        _check("damping", self.damping, 0.0, 1e6, "rad/T", open_lo=True)
        _check("prior_weight", self.prior_weight, 0.0, 1e6, "rad/T")
        _check("max_heading_step_deg", self.max_heading_step_deg, 0.0, 180.0, "deg", open_lo=True)
        _check("lookahead_radii", self.lookahead_radii, 0.0, 100.0, "lumen radii", open_lo=True)
        _check("min_lookahead", self.min_lookahead, 0.0, 1.0, "m", open_lo=True)
        _check("max_lookahead", self.max_lookahead, self.min_lookahead, 1.0, "m (at least min_lookahead)")

    def as_dict(self) -> dict:
        return asdict(self)

    def lookahead(self, clearance: float) -> float:
        """Aim distance [m] for a local lumen radius ``clearance`` [m]."""
        c = float(clearance) if math.isfinite(clearance) else self.max_lookahead
        return float(np.clip(self.lookahead_radii * c, self.min_lookahead, self.max_lookahead))


def _rotate_toward(a: np.ndarray, b: np.ndarray, max_angle: float) -> np.ndarray:
    """Unit ``b`` if within ``max_angle`` [rad] of unit ``a``, else ``a`` turned by ``max_angle`` toward it."""
    c = float(np.clip(np.dot(a, b), -1.0, 1.0))
    ang = math.acos(c)
    if ang <= max_angle:
        return b
    perp = b - c * a
    n = float(np.linalg.norm(perp))
    if n < 1e-12:  # antiparallel: any perpendicular turns it
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        n = float(np.linalg.norm(perp))
    return math.cos(max_angle) * a + math.sin(max_angle) * perp / n


def limit_field(b_prev, b_new, limits: SteeringLimits) -> np.ndarray:
    """``b_new`` [T] within the limits relative to ``b_prev``: direction turned by at most
    ``max_turn_deg``, strength changed by at most ``max_field_step`` and at most ``max_field``,
    and the vector change at most ``max_field_step`` (a small-field start ramps up)."""
    b_prev = np.asarray(b_prev, float)
    b_new = np.asarray(b_new, float)
    n_prev, n_new = float(np.linalg.norm(b_prev)), float(np.linalg.norm(b_new))
    out = b_new
    if n_prev > 0.0 and n_new > 0.0:
        d = _rotate_toward(b_prev / n_prev, b_new / n_new, math.radians(limits.max_turn_deg))
        out = d * n_new
    n = min(float(np.linalg.norm(out)), limits.max_field)
    out = out * (n / max(float(np.linalg.norm(out)), 1e-300))
    step = out - b_prev
    s = float(np.linalg.norm(step))
    if s > limits.max_field_step:
        out = b_prev + step * (limits.max_field_step / s)
    return out


def field_distance(moment: float, strength: float) -> float:
    """Distance [m] at which a point dipole of ``moment`` [A·m²] has the on-axis field ``strength``
    [T] (μ0·2|m|/(4π D³)): its largest field at that distance, in any direction."""
    return (1.0e-7 * 2.0 * float(moment) / float(strength)) ** (1.0 / 3.0)  # μ0/(4π) = 1e-7 T·m/A


def limit_magnet(pos_prev, axis_prev, pos_new, axis_new, tip, limits: SteeringLimits,
                 moment: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Magnet (position [m], unit axis) within the limits: the axis turned by at most
    ``max_turn_deg``, the translation at most ``max_magnet_step``, and the centre kept within
    [``min_distance``, ``max_distance``] of ``tip`` (radially) as far as the translation limit
    allows: the translation limit is never exceeded. With the dipole ``moment`` [A·m²] the lower
    bound is raised to :func:`field_distance` at ``max_field``, so that |B| at the tip stays at most
    ``max_field`` (a dipole's field at distance D is largest on its axis). Returns the limited pose."""
    pos_prev, pos_new, tip = (np.asarray(v, float) for v in (pos_prev, pos_new, tip))
    a_prev = np.asarray(axis_prev, float) / np.linalg.norm(axis_prev)
    a_new = np.asarray(axis_new, float) / np.linalg.norm(axis_new)
    axis = _rotate_toward(a_prev, a_new, math.radians(limits.max_turn_deg))
    axis = axis / np.linalg.norm(axis)

    lo = limits.min_distance
    if moment is not None:
        lo = min(max(lo, field_distance(moment, limits.max_field)), limits.max_distance)

    def in_bounds(p):
        r = p - tip
        d = float(np.linalg.norm(r))
        if d < 1e-12:
            return p
        return tip + r * (float(np.clip(d, lo, limits.max_distance)) / d)

    def clamp(p):
        step = p - pos_prev
        s = float(np.linalg.norm(step))
        return p if s <= limits.max_magnet_step else pos_prev + step * (limits.max_magnet_step / s)

    # alternating projections on the shell (not convex: the inner ball is excluded) and on the
    # step ball, ending with the step ball: the translation limit holds exactly, the shell to
    # within what one increment's motion allows
    p = clamp(in_bounds(pos_new))
    for _ in range(8):
        q = clamp(in_bounds(p))
        if float(np.linalg.norm(q - p)) < 1e-12:
            break
        p = q
    return p, axis


__all__ = ["SteeringLimits", "field_distance", "limit_field", "limit_magnet"]

"""Automatic magnetic steering: the field that makes the magnetised tip follow a planned route.

At every insertion increment the controller

1. projects the body–tip junction and the tip onto the route (a windowed projection that only
   searches near the previous arc length, so that a route folding back near itself cannot make
   the progress jump), giving ``s_junction`` and ``s_tip``;
2. aims at the route point a ``lookahead`` ahead of the tip's projection (by default a few local
   lumen radii, :meth:`SteeringLimits.lookahead`) and takes the bend the tip needs, θ = angle
   between the junction tangent t₀ and the aim direction d from the junction (in the plane of
   t₀ and d);
3. chooses the field from the closed form of the hard-magnetic elastica for the tip as a
   cantilever clamped at the junction (eq. 41, Λ = ½Φ²(φ, θ_L)): the torque m×B turns the
   axially magnetised tip toward B, so a field at angle φ > θ from t₀ with load
   Λ = M·B·A·L_tip²/(E·I) bends the free tip by θ_L(φ, Λ). The controller takes φ = ``overshoot``·θ
   (default 1.3: more makes the tip bounce from wall to wall in wide vessels; at least θ + 10°,
   at most 165°) and the load that gives θ_L = θ; the strength is
   B = Λ·E·I/(M·A·L_tip²), bounded to [``min_field``, ``max_field``] of the
   :class:`~warp_rods.navigation.limits.SteeringLimits` (default 2–30 mT). When the bound binds,
   φ is raised (bisection) until the bounded load gives θ where it can;
4. for a permanent magnet (``source="magnet"``): a point dipole of the moment of an N52 cylinder
   (Ø 50 mm × 50 mm, Br = 1.45 T, |m| = Br·V/μ0 ≈ 113 A·m², the magnet size Kim et al. used) is
   placed on the line through the junction along the wanted field direction b̂, moment ∥ b̂, at the
   standoff D where its on-axis field μ0·2|m|/(4π·D³) has the wanted strength (D within the
   limits' distance bounds): on the dipole's axis the field is parallel to the moment, so the
   junction sees B ∥ b̂ (elsewhere the field and its gradient differ, and the simulation uses the
   full dipole field).

This closed form is the **feedforward** (and the first command). The navigator then closes the
loop (:meth:`SteeringController.closed_loop`, :mod:`warp_rods.navigation.closedloop`): from the
converged equilibrium's sensitivity of the simulated tip tangent to the control (contact, graded
body and gradient force included) a damped least-squares update turns the tip toward the route
heading, and :meth:`SteeringController.limit` keeps every command within the field rate limits
or the magnet workspace.

Wrong-branch and stall detection (:meth:`SteeringController.check`): the tip has left the
route's tube when its distance from the route exceeds the local lumen radius (the route's largest
clearance over the last two lookaheads, plus the rod radius) plus ``off_route_margin``; it is off
the route when, in addition, a wall lies between it and its route point (``line_of_sight``) or it
is beyond twice that tube (a tip in the wide lumen of a fork or pushed into a blind pouch there
is not in another vessel: if it is stuck, the stall test catches it); progress has stalled when the
tip's arc length advanced less than ``stall_fraction`` of the insertion over the last
``stall_window`` of insertion. Either asks the navigator to retract and retry with the next
entry of :data:`RETRY_SCHEDULE` (lookahead and overshoot changed; the limits, ``max_field``
included, are the same for every try).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .closedloop import dls_step, heading_error
from .limits import SteeringLimits, limit_field, limit_magnet

MU0 = 4.0e-7 * math.pi  # vacuum permeability [T·m/A]

#: N52 cylinder of Ø 50 mm × 50 mm (remanence 1.45 T): equivalent dipole moment [A·m²].
MAGNET_REMANENCE = 1.45  # T
MAGNET_DIAMETER = 0.05  # m
MAGNET_HEIGHT = 0.05  # m
MAGNET_MOMENT = MAGNET_REMANENCE * math.pi * (0.5 * MAGNET_DIAMETER) ** 2 * MAGNET_HEIGHT / MU0

#: Successive tries after a wrong branch or a stall: (lookahead factor, overshoot). No entry
#: changes a limit: ``SteeringLimits.max_field`` bounds every try.
RETRY_SCHEDULE = ((1.0, 1.3), (0.5, 1.3), (0.6, 2.0), (1.6, 1.3), (0.8, 2.5), (0.4, 1.6), (1.3, 1.0))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    n = float(np.linalg.norm(v))
    return v / n if n > 0.0 else v


class RoutePath:
    """Arc-length parametrisation of a route polyline (M, 3) [m], with a windowed projection."""

    def __init__(self, points, clearance=None):
        p = np.asarray(points, float)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
            raise ValueError(f"route points must be an (M >= 2, 3) array in m, got shape {p.shape}")
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 0.0])
        p = p[keep]
        self.points = p
        self.seg_len = np.linalg.norm(np.diff(p, axis=0), axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self.length = float(self.s[-1])
        c = np.full(len(keep), np.inf) if clearance is None else np.asarray(clearance, float)
        self.clearance = c[keep]

    def point_at(self, s: float) -> np.ndarray:
        s = min(max(float(s), 0.0), self.length)
        return np.array([np.interp(s, self.s, self.points[:, k]) for k in range(3)])

    def tangent_at(self, s: float) -> np.ndarray:
        s = min(max(float(s), 0.0), self.length)
        i = int(np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.seg_len) - 1))
        return (self.points[i + 1] - self.points[i]) / self.seg_len[i]

    def clearance_at(self, s: float) -> float:
        return float(np.interp(min(max(float(s), 0.0), self.length), self.s, self.clearance))

    def project(self, p, s_hint: float | None = None, window: float | None = None) -> tuple[float, float]:
        """(arc length of the closest route point, distance [m]); with ``s_hint``/``window`` only
        segments overlapping [s_hint − window, s_hint + window] are searched."""
        p = np.asarray(p, float)
        key = (p.tobytes(), s_hint, window)
        last = getattr(self, "_last_projection", None)
        if last is not None and last[0] == key:
            # the same point and window as the last call (the navigator's reach check of the tip,
            # then the next command's projection of that same tip): the same answer
            return last[1]
        a, b = self.points[:-1], self.points[1:]
        lo, hi = 0, len(a)
        if s_hint is not None and window is not None:
            lo = int(max(0, np.searchsorted(self.s, s_hint - window, side="right") - 1))
            hi = int(min(len(a), np.searchsorted(self.s, s_hint + window, side="left") + 1))
            hi = max(hi, lo + 1)
        a, b, ln = a[lo:hi], b[lo:hi], self.seg_len[lo:hi]
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / ln**2, 0.0, 1.0)
        q = a + t[:, None] * (b - a)
        d = np.linalg.norm(q - p, axis=1)
        k = int(np.argmin(d))
        out = (float(self.s[lo + k] + t[k] * ln[k]), float(d[k]))
        self._last_projection = (key, out)
        return out


@dataclass
class SteeringCommand:
    """What the controller chose for one increment (SI, world frame)."""

    field: np.ndarray  # B at the junction [T]
    direction: np.ndarray  # unit field direction
    strength: float  # |B| [T]
    s_tip: float  # tip arc length on the route [m]
    s_junction: float
    tip_distance_from_route: float  # [m]
    aim_point: np.ndarray
    bend_angle: float  # wanted tip bend θ [rad]
    field_angle: float  # φ from the junction tangent [rad]
    magnet_position: np.ndarray | None = None  # magnet source only [m]
    magnet_moment: np.ndarray | None = None  # [A·m²]
    desired_heading: np.ndarray | None = None  # unit direction the tip should point [world]
    heading_error: float = math.nan  # angle of the simulated tip tangent from it [rad]
    mode: str = "feedforward"  # "feedforward" (closed form) or "closed loop"
    limited: bool = False  # a rate limit or the workspace changed the command

    @property
    def magnet_axis(self) -> np.ndarray | None:
        if self.magnet_moment is None:
            return None
        return self.magnet_moment / np.linalg.norm(self.magnet_moment)


#: Distance [rad] from the root φ* beyond which :meth:`SteeringController._bend_field` decides a
#: bisection test by the side of φ* (φ* is found to ~1e-13; tip_angle changes by ≥ 3e-12 there, its
#: slope dθ/dφ at the navigation's bound load being 0.35–0.74, ≥ 3000× its round-off of ~1e-15;
#: was 1e-9: the same answers, checked on 800 bends, in fewer tip_angle evaluations).
ROOT_MARGIN = 1e-11


def _bend_root(load_for_tip_angle, lam: float, theta: float, lo: float, hi: float):
    """φ* in [lo, hi] with tip_angle(φ*, λ) = θ, or None where it is not bracketed: found as the root
    of λ − load_for_tip_angle(φ, θ) (brentq), the same equation (eq. 41) in its closed-form
    direction (λ = Φ²(φ, θ)/2, no inner root solve: ~7× cheaper per evaluation than tip_angle); the
    load bending the tip by θ falls as φ grows, so the two are bracketed alike."""
    from scipy.optimize import brentq

    f = lambda p: lam - float(load_for_tip_angle(p, theta))  # noqa: E731
    try:
        if not (f(lo) < 0.0 <= f(hi)):
            return None
        return float(brentq(f, lo, hi, xtol=1e-13, rtol=1e-15))
    except (ValueError, RuntimeError):
        return None


@dataclass
class SteeringController:
    """Chooses the field every increment so that the tip follows ``route`` (see the module docstring).

    Args:
        route: a :class:`RoutePath` (or anything with ``points``/``clearance``; wrapped).
        tip_length: length of the magnetised segment L_tip [m].
        tip_stiffness: E·I of the tip [N·m²].
        tip_moment_per_field: M·A [A·m] (load Λ = M·A·B·L_tip²/(E·I)).
        rod_radius: [m] (the route tube's radius is the route clearance plus this).
        source: ``"uniform"`` (an electromagnetic navigation system's uniform field) or ``"magnet"``.
        lookahead: aim distance ahead of the tip's route projection [m] (default: from the local
            lumen radius, :meth:`SteeringLimits.lookahead`).
        limits: the :class:`~warp_rods.navigation.limits.SteeringLimits` (field bounds and slew,
            magnet workspace, damping); ``min_field``/``max_field`` read them.
        overshoot: φ/θ, the field angle over the wanted bend.
        line_of_sight: ``f(tip, route_point) -> bool``, True when the straight segment between them
            crosses no wall (the navigator passes its wall check); None: the tube test alone.
    """

    route: RoutePath
    tip_length: float
    tip_stiffness: float
    tip_moment_per_field: float
    rod_radius: float
    source: str = "uniform"
    lookahead: float | None = None
    limits: SteeringLimits | None = None
    overshoot: float = 1.3
    aim: str = "point"
    off_route_margin: float | None = None
    stall_window: float = 0.02
    stall_fraction: float = 0.1
    attempt: int = 0
    line_of_sight: object = None
    _s_tip: float = 0.0
    _s_junction: float = 0.0
    _history: list = field(default_factory=list)

    def __post_init__(self):
        if not isinstance(self.route, RoutePath):
            self.route = RoutePath(self.route.points, getattr(self.route, "clearance", None))
        if self.source not in ("uniform", "magnet"):
            raise ValueError(f"source must be 'uniform' or 'magnet', got {self.source!r}")
        if self.limits is None:
            self.limits = SteeringLimits()
        if not isinstance(self.limits, SteeringLimits):
            self.limits = SteeringLimits(**dict(self.limits))
        self._fixed_lookahead = self.lookahead
        self._look_factor = 1.0
        if self.lookahead is None:
            self.lookahead = self.limits.lookahead(self.route.clearance_at(0.0))
        if self.off_route_margin is None:
            self.off_route_margin = 2.0 * self.rod_radius
        self._base_overshoot = float(self.overshoot)

    @property
    def min_field(self) -> float:
        return self.limits.min_field

    @property
    def max_field(self) -> float:
        return self.limits.max_field

    def _update_lookahead(self, s_tip: float) -> None:
        base = (self._fixed_lookahead if self._fixed_lookahead is not None
                else self.limits.lookahead(self.route.clearance_at(s_tip)))
        self.lookahead = base * self._look_factor

    # -- retries -------------------------------------------------------------------------------
    def retune(self, attempt: int) -> None:
        """Switch to entry ``attempt`` of :data:`RETRY_SCHEDULE` (cyclic)."""
        self.attempt = attempt
        la, ov = RETRY_SCHEDULE[attempt % len(RETRY_SCHEDULE)]
        self._look_factor = la
        self.overshoot = ov * self._base_overshoot / RETRY_SCHEDULE[0][1]
        self._update_lookahead(self._s_tip)

    def reset_progress(self, s_tip: float) -> None:
        """Forget the stall history (after a retraction), keeping the projection hint at ``s_tip``."""
        self._history.clear()
        self._s_tip = s_tip

    # -- the field -----------------------------------------------------------------------------
    def _bend_field(self, theta: float) -> tuple[float, float]:
        """(field angle φ [rad], strength [T]) that bend a clamped tip by θ (closed form, eq. 41)."""
        from analytic.elastica import load_for_tip_angle, tip_angle

        theta = min(max(theta, 0.0), math.radians(150.0))
        scale = self.tip_stiffness / (self.tip_moment_per_field * self.tip_length**2)  # B per unit Λ
        phi = min(max(self.overshoot * theta, theta + math.radians(10.0)), math.radians(165.0))
        if theta <= 1e-6:
            return phi, self.min_field
        load = float(load_for_tip_angle(phi, theta))
        b = load * scale
        if b <= self.max_field:
            return phi, max(b, self.min_field)
        # the strength bound binds: raise φ until the bounded load bends the tip by θ (or φ = 165°)
        lam = self.max_field / scale
        lo, hi = phi, math.radians(165.0)
        if float(tip_angle(hi, lam)) < theta:
            return hi, self.max_field
        # bisection (40 halvings); its tests tip_angle(mid) < θ are decided by the root φ* of
        # tip_angle(·, λ) = θ (tip_angle increases with φ) where mid lies clearly to one side of
        # it, and evaluated as such only near it: the same answer in about half the evaluations
        root = _bend_root(load_for_tip_angle, lam, theta, lo, hi)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if root is not None and abs(mid - root) > ROOT_MARGIN:
                below = mid < root
            else:
                below = float(tip_angle(mid, lam)) < theta
            if below:
                lo = mid
            else:
                hi = mid
        return hi, self.max_field

    def command(self, x: np.ndarray, junction_node: int) -> SteeringCommand:
        """The field for node positions ``x`` (N+1, 3) [m]; the tip is the last node."""
        x = np.asarray(x, float)
        route = self.route
        window = self.window
        s_tip, dist = route.project(x[-1], self._s_tip, window)
        s_j, _ = route.project(x[junction_node], self._s_junction, window)
        self._s_tip, self._s_junction = s_tip, s_j
        self._update_lookahead(s_tip)
        t0 = _unit(x[junction_node + 1] - x[junction_node - 1])
        look = self.lookahead
        aim = route.point_at(max(s_tip, s_j) + look)
        d = _unit(aim - x[junction_node])
        if float(np.linalg.norm(aim - x[junction_node])) < 1e-9:
            d = route.tangent_at(s_j)
        if self.aim == "tangent":
            # the route's direction where the tip should be next, steered back toward the route
            # by the tip's offset from it (pure pursuit with a heading term)
            s_a = s_tip + 0.5 * look
            d = _unit(route.tangent_at(s_a) + (route.point_at(s_a) - x[-1]) / look)
        c = float(np.clip(np.dot(t0, d), -1.0, 1.0))
        theta = math.acos(c)
        perp = d - c * t0
        if float(np.linalg.norm(perp)) < 1e-12:
            perp = np.cross(t0, [0.0, 0.0, 1.0]) if abs(t0[2]) < 0.9 else np.cross(t0, [1.0, 0.0, 0.0])
        perp = _unit(perp)
        phi, strength = self._bend_field(theta)
        b_dir = math.cos(phi) * t0 + math.sin(phi) * perp
        cmd = SteeringCommand(field=strength * b_dir, direction=b_dir, strength=strength, s_tip=s_tip,
                              s_junction=s_j, tip_distance_from_route=dist, aim_point=aim, bend_angle=theta,
                              field_angle=phi)
        cmd.desired_heading = self.desired_heading(x)
        if self.source == "magnet":
            standoff = float(np.clip((MU0 * 2.0 * MAGNET_MOMENT / (4.0 * math.pi * strength)) ** (1.0 / 3.0),
                                     self.limits.min_distance, self.limits.max_distance))
            cmd.magnet_position = x[junction_node] + standoff * b_dir
            cmd.magnet_moment = MAGNET_MOMENT * b_dir
            cmd.strength = MU0 * 2.0 * MAGNET_MOMENT / (4.0 * math.pi * standoff**3)
            cmd.field = cmd.strength * b_dir
        return cmd

    @property
    def window(self) -> float:
        """Half-width [m] of the windowed route projection around the last arc length."""
        return max(4.0 * self.lookahead, 0.02)

    def desired_heading(self, x: np.ndarray) -> np.ndarray:
        """Unit direction from the tip (last node of ``x``) to the route point a lookahead ahead of its
        projection (the route's end tangent once that point is the end and the tip is there)."""
        x = np.asarray(x, float)
        aim = self.route.point_at(self._s_tip + self.lookahead)
        v = aim - x[-1]
        if float(np.linalg.norm(v)) < 1e-9:
            return self.route.tangent_at(self.route.length)
        return _unit(v)

    def closed_loop(self, ff: SteeringCommand, x: np.ndarray, previous: SteeringCommand,
                    jt: np.ndarray, jx: np.ndarray | None = None) -> SteeringCommand:
        """The damped least-squares update of the applied control ``previous`` toward the desired
        heading (see :mod:`~warp_rods.navigation.closedloop`), ``jt`` the tip tangent's sensitivity
        at the current equilibrium (uniform: per tesla; magnet: position columns per standoff,
        then the axis), ``jx`` the tip position's (same columns, m per unit): the desired heading
        points from the tip to the aim point ρ ahead, so it turns by −(I − d dᵀ)·J_x/ρ when the
        tip moves, and the heading error's Jacobian is J_t + (I − d dᵀ)·J_x/ρ (without it a tip
        on a long free body, which moves as it turns, is over-corrected and oscillates).
        ``ff``: this increment's closed-form command (the prior). Not yet limited."""
        x = np.asarray(x, float)
        lim = self.limits
        t = _unit(x[-1] - x[-2])
        d = ff.desired_heading
        e, ang = heading_error(t, d, math.radians(lim.max_heading_step_deg))
        if jx is not None:
            rho = float(np.linalg.norm(self.route.point_at(self._s_tip + self.lookahead) - x[-1]))
            if rho > 1e-9:
                jt = np.asarray(jt, float) + (np.eye(3) - np.outer(d, d)) @ np.asarray(jx, float) / rho
        cmd = SteeringCommand(**{k: getattr(ff, k) for k in ff.__dataclass_fields__})
        cmd.heading_error, cmd.mode = ang, "closed loop"
        if self.source == "uniform":
            b = previous.field + dls_step(jt, e, lim.damping, lim.prior_weight, ff.field - previous.field)
            cmd.field = b
            cmd.strength = float(np.linalg.norm(b))
            cmd.direction = _unit(b)
            return cmd
        d = float(np.linalg.norm(previous.magnet_position - x[-1]))
        p_prev = np.concatenate([previous.magnet_position / d, previous.magnet_axis])
        p_ff = np.concatenate([ff.magnet_position / d, ff.magnet_axis])
        p = p_prev + dls_step(jt, e, lim.damping, lim.prior_weight, p_ff - p_prev)
        cmd.magnet_position = p[:3] * d
        cmd.magnet_moment = MAGNET_MOMENT * _unit(p[3:])
        return cmd

    def limit(self, cmd: SteeringCommand, previous: SteeringCommand | None, x: np.ndarray) -> SteeringCommand:
        """``cmd`` within the :class:`SteeringLimits` relative to the applied ``previous`` command
        (uniform: from a zero field when None; magnet: None places it as commanded — the start
        pose, set before the insertion begins). Sets ``cmd.limited``."""
        lim = self.limits
        if self.source == "uniform":
            b_prev = np.zeros(3) if previous is None else previous.field
            b = limit_field(b_prev, cmd.field, lim)
            cmd.limited = bool(np.linalg.norm(b - cmd.field) > 1e-12 * max(lim.max_field, 1.0))
            cmd.field, cmd.strength = b, float(np.linalg.norm(b))
            cmd.direction = _unit(b) if cmd.strength > 0.0 else cmd.direction
            return cmd
        if previous is None:
            return cmd
        pos, axis = limit_magnet(previous.magnet_position, previous.magnet_axis, cmd.magnet_position,
                                 cmd.magnet_axis, np.asarray(x, float)[-1], lim, MAGNET_MOMENT)
        cmd.limited = bool(np.linalg.norm(pos - cmd.magnet_position) > 1e-12
                           or np.linalg.norm(axis - cmd.magnet_axis) > 1e-12)
        cmd.magnet_position, cmd.magnet_moment = pos, MAGNET_MOMENT * axis
        return cmd

    # -- supervision ---------------------------------------------------------------------------
    def check(self, cmd: SteeringCommand, inserted: float, tip=None) -> str | None:
        """``None`` while on track; ``"off route"`` or ``"stalled"`` when the tip should be retracted.
        ``tip`` (3,) [m]: the tip position, for :attr:`line_of_sight` (see the module docstring)."""
        # the lumen around the tip: the widest clearance over the last two lookaheads of route, so
        # that a tip still in a wide parent vessel at a branch's ostium is not yet "off the route"
        r = self.route
        lo = int(np.searchsorted(r.s, cmd.s_tip - 2.0 * self.lookahead))
        hi = int(np.searchsorted(r.s, cmd.s_tip, side="right"))
        local = max(r.clearance_at(cmd.s_tip), float(np.max(r.clearance[lo:hi])) if hi > lo else 0.0)
        tube = local + self.rod_radius + self.off_route_margin
        dist = cmd.tip_distance_from_route
        if dist > tube and cmd.s_tip < self.route.length - 1e-9:
            # beyond the tube: off the route unless the tip still sees its route point through the
            # lumen (no wall between them) and lies within twice the tube — the wide, non-round
            # lumen of a fork or a blind pouch at it, where the route's clearance (distance to the
            # nearest wall) understates the vessel; a jammed tip there is caught as a stall below
            sees = (self.line_of_sight is not None and tip is not None and dist <= 2.0 * tube
                    and bool(self.line_of_sight(np.asarray(tip, float), r.point_at(cmd.s_tip))))
            if not sees:
                return "off route"
        self._history.append((inserted, cmd.s_tip))
        while len(self._history) > 2 and self._history[-1][0] - self._history[1][0] >= self.stall_window:
            self._history.pop(0)
        (i0, s0), (i1, s1) = self._history[0], self._history[-1]
        if i1 - i0 >= self.stall_window and s1 - s0 < self.stall_fraction * (i1 - i0):
            return "stalled"
        return None


__all__ = ["RoutePath", "SteeringController", "SteeringCommand", "SteeringLimits", "RETRY_SCHEDULE", "MAGNET_MOMENT",
           "MU0"]

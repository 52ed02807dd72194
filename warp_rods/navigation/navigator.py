"""The navigation loop: insertion increments, the steering controller, retraction and retry.

:class:`Navigator` owns an :class:`~warp_rods.navigation.insertion.Insertion` and a
:class:`~warp_rods.navigation.steering.SteeringController` and advances one increment per
:meth:`Navigator.step`:

* **inserting**: the controller sets the field from the current shape — the closed-form
  feedforward, then (once an equilibrium has converged) the closed-loop update from the tip's
  sensitivity, within the :class:`~warp_rods.navigation.limits.SteeringLimits` — and the clamp
  advances by ``increment`` (the last increments by the arc length left to the target, pulled
  back if the tip is past it); the target is **reached** when the tip's arc length along the route
  is within ``reach_tolerance`` (default 2 mm) of the target's and the tip is inside the target's
  vessel (:mod:`~warp_rods.navigation.reach`: a tip in a neighbouring vessel near the target is
  not there);
* when the controller reports the tip off the route or stalled, the navigator **retracts** by
  ``retract_length`` (default max(15 mm, 3·L_tip)) plus the slack (insertion beyond the tip's
  arc length along the route: the buckled body behind a jammed tip), then retries with the controller's next
  setting (:data:`~warp_rods.navigation.steering.RETRY_SCHEDULE`); ``max_retractions`` ends it;
* a relaxation that fails (after the insertion's own halvings; the state stays at the last
  converged equilibrium) is recorded in :attr:`Navigator.events` and treated like a jammed tip:
  retract and retry (a failure while retracting: the next retraction increment starts again
  from the last equilibrium); more than 10 failures end the run as ``failed`` with the message.
  The rod being pushed in completely ends it as ``exhausted``.
* every run that does not reach the target ends with the reason (:attr:`NavigationResult.message`)
  and the furthest point reached (route arc length and tip position);
* every increment is recorded (:mod:`~warp_rods.navigation.record`): the control, the wall's
  largest and total force, the proximal insertion force, the depth, the tip's route arc length
  and the events (retract, retry, failures), in :attr:`Navigator.history`.

A scene may also drive it by hand (:meth:`Navigator.step` with ``auto=False``, a field and a
signed increment): the viewer's insert/retract buttons do that.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .insertion import IncrementReport, Insertion
from .robot import GuidewireSpec
from .limits import SteeringLimits
from .reach import ReachStatus, reach_status
from .record import increment_row
from .steering import RoutePath, SteeringCommand, SteeringController


@dataclass
class NavigationResult:
    """Summary of a navigation run (SI)."""

    reached: bool
    outcome: str  # "reached", "failed", "exhausted", "gave up", "step limit", "running"
    message: str  # the reason, for any outcome but "reached"
    tip_position: np.ndarray
    tip_distance_to_target: float  # Euclidean [m]
    tip_arc_error: float  # |s_tip − s_target| along the route [m]
    furthest_s: float  # largest tip arc length along the route reached in the run [m]
    furthest_position: np.ndarray  # the tip position there [m]
    insertion_length: float
    retractions: int
    steps: int
    relaxes: int
    iterations: int
    max_penetration: float
    min_clearance: float
    wall_time_s: float
    solve_time_s: float
    centerline: np.ndarray
    trail: np.ndarray


class Navigator:
    """Automatic (or manual) navigation of a guidewire to ``target`` along ``route``.

    Args:
        spec: the guidewire.
        lumen, inlet: the vessel (metres) and its inlet opening.
        route: the planned :class:`~warp_rods.vessels.Route` from the inlet to the target.
        target: target point (3,) [m].
        source: ``"uniform"`` or ``"magnet"``.
        increment: insertion per step [m] (default 1 mm).
        friction: Coulomb coefficient μ.
        reach_tolerance: arc-length distance along the route of tip to target that counts as
            reached [m] (default 2 mm); ``reach_margin``: how far beyond the local lumen radius the
            tip may lie from the route and still be in the target's vessel [m] (default r).
        retract_length, max_retractions: see the module docstring.
        limits: the :class:`SteeringLimits` (or a dict of its fields).
        steering: keyword overrides of :class:`SteeringController`.
        command_hook: ``hook(navigator, command) -> command | None``, called on every automatic
            command before the limits (a disturbance or an operator's override: tests force a
            wrong branch or a jammed tip with it); None keeps the controller's.
        record_forces: measure wall and insertion forces every increment (costs two extra
            evaluations of the contact term per increment).
    """

    def __init__(self, spec: GuidewireSpec, lumen, inlet, route, target, *, source: str = "uniform",
                 increment: float = 1e-3, friction: float = 0.05, reach_tolerance: float | None = None,
                 retract_length: float | None = None, max_retractions: int = 6, device: str = "cpu",
                 force_tolerance: float = 1e-2, steering: dict | None = None, contact_options: dict | None = None,
                 warm_start: str = "slide", insertion_options: dict | None = None,
                 limits: SteeringLimits | dict | None = None, reach_margin: float | None = None,
                 command_hook=None, record_forces: bool = True):
        import warp_rods as wr
        from ..fields import DipoleField
        from .steering import MAGNET_MOMENT

        if not (math.isfinite(increment) and increment > 0.0):
            raise ValueError(f"increment must be > 0 (m), got {increment}")
        self.spec = spec
        self.target = np.asarray(target, float)
        self.route = route
        self.path = RoutePath(route.points, route.clearance)
        self.source = source
        if source == "uniform":
            self.field = wr.UniformField([0.0, 0.0, 0.0], 1, device)
        elif source == "magnet":
            far = np.asarray(inlet.center, float) - 1.0 * np.asarray(inlet.normal, float)
            self.field = DipoleField([0.0, 0.0, MAGNET_MOMENT], far, 1, device)
        else:
            raise ValueError(f"source must be 'uniform' or 'magnet', got {source!r}")
        # Barrier: the activation distance ĝ grows with the lumen, 5 % of the median lumen radius
        # along the route within [0.1 r, r] (0.09 mm in the 2–5 mm phantom, r in an aorta: a
        # wider band is smoother and converges in ~10× fewer iterations on coarse meshes). The
        # stiffness, the solver's metric and μ0 are the defaults: they come from each edge's own
        # stiffness and run (warp_rods.rod.scales), so the graded wire needs no overrides.
        dhat = float(np.clip(0.05 * np.median(route.clearance), 0.1 * spec.radius, spec.radius))
        contact = {"activation_distance": dhat}
        contact.update(contact_options or {})
        insertion = dict(insertion_options or {})
        # The residual is per DOF in its own part's units (the tip's force over E·I_tip/ℓ_tip²):
        # ``force_tolerance`` is the tolerance itself.
        tolerance = force_tolerance
        self.insertion = Insertion(spec, lumen, inlet, field=self.field, friction=friction, device=device,
                                   tolerance=tolerance, contact_options=contact, warm_start=warm_start, **insertion)
        gw = self.insertion.guidewire
        sec = spec.section
        if limits is None:
            limits = SteeringLimits()
        elif not isinstance(limits, SteeringLimits):
            limits = SteeringLimits(**dict(limits))
        self.limits = limits
        self.controller = SteeringController(
            self.path, tip_length=spec.tip_length, tip_stiffness=spec.tip_modulus * sec.second_moments[0],
            tip_moment_per_field=spec.magnetization * sec.area, rod_radius=spec.radius, source=source,
            limits=limits, **(steering or {}))
        self.controller.line_of_sight = self._line_of_sight
        self.junction = gw.tip_base_node
        self.increment = float(increment)
        lq = lumen.query(self.target[None])
        self.target_clearance = float(lq.clearance[0])
        self.reach_tolerance = 2e-3 if reach_tolerance is None else float(reach_tolerance)
        self.reach_margin = spec.radius if reach_margin is None else float(reach_margin)
        if not (math.isfinite(self.reach_tolerance) and self.reach_tolerance > 0.0):
            raise ValueError(f"reach_tolerance must be > 0 (m), got {reach_tolerance}")
        if not (math.isfinite(self.reach_margin) and self.reach_margin >= 0.0):
            raise ValueError(f"reach_margin must be >= 0 (m), got {reach_margin}")
        self.command_hook = command_hook
        self.record_forces = bool(record_forces)
        self.retract_length = max(15e-3, 3.0 * spec.tip_length) if retract_length is None else float(retract_length)
        self.max_retractions = int(max_retractions)
        self.retractions = 0
        self.relax_failures = 0
        self.max_relax_failures = 10
        self.steps = 0
        self.mode = "inserting"
        self.outcome = "running"
        self.message = ""
        self._retract_left = 0.0
        self._warm_up_command()
        self._t0 = time.perf_counter()
        self._solve_time = 0.0
        self.trail = [self.tip.copy()]
        self.last_command: SteeringCommand | None = None
        self.applied: SteeringCommand | None = None  # the command in the field now (limited)
        self.last_report: IncrementReport | None = None
        self.events: list[dict] = []
        self.history: list[dict] = []
        self.sensitivity_failures = 0
        self.reach: ReachStatus | None = None
        self._update_reach()
        self.furthest_s, self.furthest_position = self.reach.s_tip, self.tip

    def _warm_up_command(self) -> None:
        """The command path's one-time costs at set-up rather than in the first increments (as
        :meth:`Insertion.warm_up` does for the solver): the closed-form feedforward's modules
        (``analytic``, which imports ``scipy.integrate``: ~60–110 ms) and, for the uniform source,
        the closed loop's sensitivity module, its unit-field columns' cache and its tip-rows solve
        (~20 ms). Nothing here touches the state, the field or the controller's progress."""
        self.controller._bend_field(math.radians(60.0))  # pure: imports and runs the closed form
        if self.source != "uniform" or not self.limits.closed_loop:
            return
        from .closedloop import tip_sensitivity

        try:
            # with the factor the insertion's warm-up left (its scratch relax), not factored again:
            # only the kernels' modules and the solve's buffers are wanted here, the result is dropped
            tip_sensitivity(self.insertion, "uniform", self.field, refresh=False)
        except ValueError:
            pass

    # -- read-outs -----------------------------------------------------------------------------
    @property
    def tip(self) -> np.ndarray:
        return self.insertion.state.x.numpy()[-1].copy()

    @property
    def tip_distance(self) -> float:
        return float(np.linalg.norm(self.tip - self.target))

    @property
    def done(self) -> bool:
        return self.outcome != "running"

    def _line_of_sight(self, a: np.ndarray, b: np.ndarray) -> bool:
        """True when the segment a → b [m] crosses no wall: its points, at most half a rod radius
        apart, all lie farther than a quarter radius from the wall (a crossing between two of them
        would put one within r/4 of it), by the insertion's wall check."""
        r = self.spec.radius
        n = max(2, int(math.ceil(float(np.linalg.norm(b - a)) / (0.5 * r))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        g = self.insertion.wallcheck.clearance(a + t * (b - a), signed=False, reach=2.0 * r)
        return bool(np.min(g) > -0.75 * r)

    def _apply_field(self, cmd: SteeringCommand) -> None:
        if self.source == "magnet":
            self.field.set(moment=cmd.magnet_moment, position=cmd.magnet_position)
        else:
            self.field.set(cmd.field)

    def set_field(self, b) -> None:
        """Manual field [T] (uniform source; for the magnet source: the magnet placed as the
        controller would place it for that field at the junction)."""
        b = np.asarray(b, float)
        if self.source == "uniform":
            self.field.set(b)
            return
        from .steering import MAGNET_MOMENT, MU0

        strength = float(np.linalg.norm(b))
        if strength == 0.0:
            return
        d = b / strength
        standoff = float(np.clip((MU0 * 2.0 * MAGNET_MOMENT / (4.0 * math.pi * strength)) ** (1.0 / 3.0),
                                 self.limits.min_distance, self.limits.max_distance))
        x = self.insertion.state.x.numpy()
        self.field.set(moment=MAGNET_MOMENT * d, position=x[self.junction] + standoff * d)

    # -- one increment -------------------------------------------------------------------------
    def _update_reach(self) -> None:
        c = self.controller
        self.reach = reach_status(self.path, self.tip, self.target, tolerance=self.reach_tolerance,
                                  margin=self.reach_margin, s_hint=c._s_tip, window=c.window)

    def _command(self, x: np.ndarray) -> SteeringCommand:
        """This increment's command: the closed-form feedforward, the closed-loop update from the
        converged equilibrium's sensitivity, the hook, the limits (see the module docstring)."""
        from .closedloop import tip_sensitivity

        ctl = self.controller
        ff = ctl.command(x, self.junction)
        cmd = ff
        prev = self.applied
        converged = self.last_report is not None and self.last_report.converged
        if self.limits.closed_loop and prev is not None and converged:
            try:
                if self.source == "uniform":
                    jt, jx = tip_sensitivity(self.insertion, "uniform", self.field)
                else:
                    d = float(np.linalg.norm(prev.magnet_position - x[-1]))
                    p = np.concatenate([prev.magnet_position, prev.magnet_axis])
                    jt, jx = tip_sensitivity(self.insertion, "magnet", self.field, p, scale=d)
                if not (np.all(np.isfinite(jt)) and np.all(np.isfinite(jx))):
                    raise ValueError("non-finite tip sensitivity")
                cmd = ctl.closed_loop(ff, x, prev, jt, jx)
            except ValueError as exc:  # a marginally stable equilibrium: the feedforward alone
                self.sensitivity_failures += 1
                self.events.append({"step": self.steps + 1, "event": "sensitivity unavailable", "message": str(exc)})
        if self.command_hook is not None:
            cmd = self.command_hook(self, cmd) or cmd
        return ctl.limit(cmd, prev, x)

    def _approach(self) -> float:
        """This inserting increment [m]: ``increment``, or, where the target lies closer along the
        route than one increment (or the tip is past it), the signed remaining arc length, so that
        the tip lands on the target rather than stepping over the ±``reach_tolerance`` window (5 mm
        increments passed a 4 mm window), never shorter than half the tolerance."""
        r = self.reach
        remaining = r.s_target - r.s_tip
        if not r.inside or abs(remaining) >= self.increment:
            return self.increment
        return math.copysign(max(abs(remaining), 0.5 * self.reach_tolerance), remaining)

    def _apply(self, cmd: SteeringCommand) -> None:
        self._apply_field(cmd)
        self.applied = cmd

    def _record(self, cmd, events: list[str]) -> None:
        self.history.append(increment_row(self, cmd, events, self.record_forces))

    def _event(self, name: str, **info) -> str:
        self.events.append({"step": self.steps, "event": name, "inserted": self.insertion.inserted,
                            "s_tip": self.reach.s_tip, **info})
        return name

    def step(self, *, auto: bool = True, delta: float | None = None) -> IncrementReport | None:
        """One increment: automatic (controller + insertion/retraction) or manual (``delta`` [m],
        field as last set). Returns the insertion's report (None once done in automatic mode)."""
        if auto and self.done:
            return None
        x = self.insertion.state.x.numpy()
        cmd = None
        if auto:
            cmd = self._command(x)
            self.last_command = cmd
            self._apply(cmd)
            d = -min(self.increment, self._retract_left) if self.mode == "retracting" else self._approach()
        else:
            d = self.increment if delta is None else float(delta)
        report = self.insertion.advance(d)
        self.last_report = report
        self._solve_time += report.solve_time_s
        self.steps += 1
        self.trail.append(self.tip.copy())
        self._update_reach()
        if self.reach.s_tip > self.furthest_s and self.reach.inside:
            self.furthest_s, self.furthest_position = self.reach.s_tip, self.tip
        events: list[str] = []
        try:
            self._advance_mode(report, auto, events)
        finally:
            self._record(cmd, events)
        return report

    def _advance_mode(self, report, auto: bool, events: list[str]) -> None:
        if not report.converged:
            # the state is still the last converged equilibrium (the insertion restored it): in
            # automatic mode a relaxation that fails even at 1/8 of the increment is treated like a
            # jammed tip — reported as an event, retracted and retried; otherwise the run stops
            self.relax_failures += 1
            events.append(self._event("relaxation failed", message=report.message))
            if not auto or self.relax_failures > self.max_relax_failures:
                self._fail("failed", f"relaxation failed: {report.message}")
                return
            if self.mode == "retracting":
                return  # the next retraction increment starts again from the last equilibrium
            if self.retractions >= self.max_retractions:
                self._fail("failed", f"relaxation failed after {self.retractions} retractions: {report.message}")
                return
            self._start_retraction(events)
            return
        if not auto:
            return
        if self.reach.reached:
            self.outcome = "reached"
            self.message = (f"tip {self.reach.arc_error * 1e3:.2f} mm along the route from the target "
                            f"({self.reach.euclidean * 1e3:.2f} mm straight) after {self.steps} increments")
            return
        if self.mode == "retracting":
            self._retract_left -= -report.applied
            if self._retract_left <= 1e-9 or self.insertion.inserted <= 0.0:
                self.mode = "inserting"
                self.controller.retune(self.retractions)
                x = self.insertion.state.x.numpy()
                s_tip, _ = self.path.project(x[-1])
                self.controller.reset_progress(s_tip)
                self._update_reach()
                events.append(self._event("retry", attempt=self.retractions))
            return
        verdict = self.controller.check(self.last_command, self.insertion.inserted, self.tip)
        if verdict is not None:
            events.append(self._event(verdict))
            if self.retractions >= self.max_retractions:
                self._fail("gave up", f"{verdict} again after {self.retractions} retractions")
                return
            self._start_retraction(events)
            return
        if self.insertion.inserted >= self.spec.length - 2.0 * self.spec.tip_length:
            self._fail("exhausted", "the guidewire is fully inserted without reaching the target")

    def _start_retraction(self, events: list[str]) -> None:
        # pull back the slack too (the rod pushed in beyond the tip's progress along the route: a
        # jammed tip's buckled body), so that the tip itself comes back by ``retract_length``
        slack = max(0.0, self.insertion.inserted - max(self.reach.s_tip, 0.0))
        self.retractions += 1
        self.mode = "retracting"
        self._retract_left = self.retract_length + slack
        events.append(self._event("retract", length=self._retract_left, slack=slack))

    def _fail(self, outcome: str, reason: str) -> None:
        self.outcome = outcome
        past = self.furthest_s - self.reach.s_target
        where = (f"{past * 1e3:.1f} mm past the target" if past > self.reach_tolerance else
                 f"{self.furthest_s * 1e3:.1f} mm of the {self.path.length * 1e3:.1f} mm route")
        self.message = f"{reason}; furthest point reached: {where}"

    def run(self, max_steps: int | None = None, *, progress: bool = False, callback=None) -> NavigationResult:
        """Step automatically until done (or ``max_steps``); ``callback(navigator)`` after each step."""
        if max_steps is None:
            max_steps = int(4.0 * self.spec.length / self.increment) + 50
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round(self.route.length * 1e3, 1), desc="navigating", unit="mm", leave=False)
        while not self.done and self.steps < max_steps:
            self.step()
            if bar is not None:
                s = self.last_command.s_tip if self.last_command is not None else 0.0
                bar.n = round(min(s, self.route.length) * 1e3, 1)
                bar.set_postfix(retractions=self.retractions, refresh=False)
                bar.refresh()
            if callback is not None:
                callback(self)
        if bar is not None:
            bar.close()
        if not self.done:
            self._fail("step limit", f"not reached after {self.steps} increments")
        return self.result()

    def result(self) -> NavigationResult:
        ins = self.insertion
        return NavigationResult(
            reached=self.outcome == "reached", outcome=self.outcome, message=self.message, tip_position=self.tip,
            tip_distance_to_target=self.tip_distance, tip_arc_error=self.reach.arc_error,
            furthest_s=self.furthest_s, furthest_position=np.asarray(self.furthest_position),
            insertion_length=ins.inserted, retractions=self.retractions,
            steps=self.steps, relaxes=ins.total_relaxes, iterations=ins.total_iterations,
            max_penetration=ins.worst_penetration, min_clearance=ins.min_clearance_seen,
            wall_time_s=time.perf_counter() - self._t0, solve_time_s=self._solve_time,
            centerline=ins.positions, trail=np.array(self.trail))


__all__ = ["Navigator", "NavigationResult"]

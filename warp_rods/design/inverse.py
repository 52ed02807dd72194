"""Inverse design by simulation: the control that puts the tip at a target.

Given a target tip position (and optionally a tip direction) for the reference cantilever
(clamped at the origin along +x), find a uniform field (direction, strength) or a magnet pose
(position, axis) that reaches it:

1. start from the nearest sample of a workspace map (:mod:`warp_rods.design.workspace`, cached on disk
   by the callers), then
2. refine by Levenberg–Marquardt through the equilibrium: each iterate relaxes the rod
   (warm-started from the last accepted equilibrium, so it stays on the branch that the map's
   continuation from the straight state found), the tip Jacobian comes from the implicit
   function theorem with the converged Hessian factor (:mod:`warp_rods.design.sensitivity`), and
   the step solves (JᵀJ + λ diag JᵀJ) Δp = −Jᵀr within the parameter bounds.
3. The answer is checked by an independent solve: a fresh straight rod, load ramped from 0 to
   the found control on the maps' schedule (:func:`warp_rods.design.workspace.continuation_loads`,
   or the magnet sweeps' equal steps); its tip is what is reported.

Parameters. Uniform field: p = (φ, ψ, Λ) with the field direction
d = (cos φ, sin φ cos ψ, sin φ sin ψ) — φ ∈ [0, π] the angle from the rod axis +x, ψ the
azimuth about it (ψ = 0: the xy-plane, bending towards +y) — and the load Λ = M|B|A L²/(E I) ∈
(0, max_load]. Planar targets (z = 0, axial magnetisation) keep ψ fixed (0, or π below the x axis).
Magnet: p = (position [m], polar and azimuthal angle of its axis [rad]), 5 parameters for 3
(or 5) residuals: LM takes the smallest step (a minimum-norm Gauss–Newton step as λ → 0).

A target is *unreachable* when LM stops (no decrease, or a bound holds) with the tip farther
than ``tolerance`` from it: the result says so and carries the closest point reached and its
control — never a silent best effort.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field as dc_field

import numpy as np

from ..validation import check_finite, check_int_at_least, check_positive

__all__ = ["InverseResult", "UniformInverse", "MagnetInverse", "solve", "solve_from_starts", "field_direction",
           "direction_angles", "check_target"]


def field_direction(phi: float, psi: float) -> np.ndarray:
    """Unit field direction at angle ``phi`` from +x and azimuth ``psi`` about +x (from +y towards +z)."""
    return np.array([math.cos(phi), math.sin(phi) * math.cos(psi), math.sin(phi) * math.sin(psi)])


def direction_angles(d) -> tuple[float, float]:
    """(φ, ψ) of a direction (inverse of :func:`field_direction`)."""
    d = np.asarray(d, dtype=float) / np.linalg.norm(d)
    return math.acos(max(-1.0, min(1.0, float(d[0])))), math.atan2(float(d[2]), float(d[1]))


def check_target(target, name: str = "target") -> np.ndarray:
    t = np.asarray(target, dtype=float)
    if t.shape != (3,):
        raise ValueError(f"{name} must be 3 numbers (x, y, z)/L, got {target!r}")
    check_finite(name, t)
    return t


@dataclass
class InverseResult:
    """Outcome of an inverse solve (lengths / L, world frame).

    ``reachable``: the verified tip is within ``tolerance`` of the target (and of the tip
    direction, if one was asked for). ``tip_position_over_L`` / ``tip_direction`` /
    ``position_error_over_L`` are those of the independent solve from the straight state
    (``branch_error_over_L``: its distance to LM's warm-started equilibrium; ≈ 0 unless the
    continuation from straight lands on another branch). ``control``: the parameters found
    (for an unreachable target: those of the closest point). ``history``: |r| per accepted iterate.
    """

    reachable: bool
    target_over_L: np.ndarray
    tip_position_over_L: np.ndarray
    tip_direction: np.ndarray
    position_error_over_L: float
    direction_error: float | None
    branch_error_over_L: float
    iterations: int
    relaxations: int
    wall_time_s: float
    control: dict
    start: dict
    reason: str
    history: list = dc_field(default_factory=list)


class _Problem:
    """What the LM driver needs from a control family (one rod, one model, warm state)."""

    def __init__(self, spec, *, solver_tolerance: float, max_iterations: int):
        from ..rod.presets import cantilever_model

        self.spec = spec
        self.length = spec.length
        self.model = cantilever_model(spec)
        self.mag0 = self.model.magnetization.numpy().copy()
        self.solver_tolerance = solver_tolerance
        self.max_iterations = max_iterations

    # subclass hooks ----------------------------------------------------------------------
    def set_control(self, p) -> None:
        raise NotImplementedError

    def feasible(self, p) -> bool:
        return True

    def columns(self, state, p) -> np.ndarray:
        """∂g/∂p at the equilibrium ``state``, (dof_count, P)."""
        raise NotImplementedError

    def describe(self, p) -> dict:
        raise NotImplementedError

    # shared --------------------------------------------------------------------------------
    def _setup_solver(self, control):
        from ..solvers import SolverImplicit
        from ..terms import default_terms

        self.control = control
        self.terms = default_terms(self.model, control)
        self.solver = SolverImplicit(self.model, self.terms, tolerance=self.solver_tolerance,
                                     max_iterations=self.max_iterations)

    def relax(self, state, p):
        self.set_control(p)
        self.model.magnetization.assign(self.mag0)
        return self.solver.relax(state, self.control)

    def ramp_scales(self, p) -> np.ndarray:
        """Load scales (0, 1] of the continuation from straight to ``p`` (the maps' schedule)."""
        raise NotImplementedError

    def ramp(self, p):
        """A fresh straight rod relaxed with the load ramped from 0 to ``p`` (:meth:`ramp_scales`)."""
        state = self.model.state()
        self.set_control(p)
        try:
            res = None
            for s in self.ramp_scales(p):
                self.model.magnetization.assign(self.mag0 * s)
                res = self.solver.relax(state, self.control)
                if not res.converged:
                    break
        finally:
            self.model.magnetization.assign(self.mag0)
        return state, res

    def tip(self, state) -> tuple[np.ndarray, np.ndarray]:
        x = state.x.numpy()
        n = self.model.rod_segments_np[0]
        t = state.tangent.numpy()[n - 1]
        return x[n] / self.length, t.copy()

    def jacobian(self, state, p, *, factor_is_current: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(d tip/dp / L, d tangent/dp) at the equilibrium ``state`` of control ``p``.

        ``factor_is_current``: the solver's last relaxation converged to ``state`` (its factor is
        reused); otherwise (e.g. after a rejected trial) H is factored again at ``state``.
        """
        from .sensitivity import equilibrium_sensitivity, refactor, tip_jacobian

        self.set_control(p)
        if not factor_is_current or np.any(self.solver.negative_pivots.numpy() != 0):
            refactor(self.solver, state, self.control, self.terms)
        dq = equilibrium_sensitivity(self.solver, self.control, self.columns(state, p))
        j_tip, j_dir = tip_jacobian(self.model, state, dq)
        return j_tip / self.length, j_dir


class UniformInverse(_Problem):
    """Inverse problem for a uniform field: p = (φ, ψ, Λ) (see the module docstring)."""

    def __init__(self, spec, *, max_load: float = 1000.0, tolerance: float = 1e-10, max_iterations: int = 500):
        super().__init__(spec, solver_tolerance=tolerance, max_iterations=max_iterations)
        from ..fields import UniformField

        self.max_load = check_positive("max_load", max_load)
        self.b_per_load = spec.field_for_load(1.0)
        self.field = UniformField([self.b_per_load, 0.0, 0.0], 1, self.model.device)
        self._setup_solver(self.model.control(self.field))
        self.lower = np.array([0.0, -math.inf, 1e-9])
        # φ stops short of π: exactly antiparallel the branch from straight is a symmetric bifurcation
        self.upper = np.array([math.pi - 1e-4, math.inf, self.max_load])

    def ramp_scales(self, p) -> np.ndarray:
        from .workspace import continuation_loads

        return continuation_loads([p[2]]) / p[2]

    def field_vector(self, p) -> np.ndarray:
        return field_direction(p[0], p[1]) * (p[2] * self.b_per_load)

    def set_control(self, p) -> None:
        self.field.set(self.field_vector(p))

    def columns(self, state, p) -> np.ndarray:
        from .sensitivity import uniform_field_columns

        phi, psi, lam = p
        b = self.b_per_load
        db = np.column_stack([
            lam * b * np.array([-math.sin(phi), math.cos(phi) * math.cos(psi), math.cos(phi) * math.sin(psi)]),
            lam * b * np.array([0.0, -math.sin(phi) * math.sin(psi), math.sin(phi) * math.cos(psi)]),
            b * field_direction(phi, psi),
        ])
        return uniform_field_columns(self.model, state) @ db

    def describe(self, p) -> dict:
        b = self.field_vector(p)
        return {"field_direction": field_direction(p[0], p[1]).tolist(), "field_T": b.tolist(),
                "field_mt": float(np.linalg.norm(b) * 1e3), "load": float(p[2]), "phi_deg": math.degrees(p[0]),
                "psi_deg": math.degrees(p[1])}

    def start_from_map(self, wmap, target, direction=None) -> np.ndarray:
        return self.starts_from_map(wmap, target, direction, count=1)[0]

    def starts_from_map(self, wmap, target, direction=None, *, count: int = 3) -> list[np.ndarray]:
        """Parameters of the ``count`` nearest converged samples, from distinct field directions."""
        d = np.linalg.norm(wmap.tip_over_L - np.asarray(target, float), axis=1)
        if direction is not None:
            d = d + 0.5 * np.linalg.norm(wmap.tangent - np.asarray(direction, float), axis=1)
        d[wmap.status != 1] = np.inf
        out, seen = [], set()
        for k in np.argsort(d):
            r = int(wmap.rod[k])
            if r in seen or not np.isfinite(d[k]):
                continue
            seen.add(r)
            phi, psi = direction_angles(wmap.sweep.directions[r])
            out.append(np.array([phi, psi, float(wmap.load[k])]))
            if len(out) == count:
                break
        return out


class MagnetInverse(_Problem):
    """Inverse problem for a finite magnet: p = (x, y, z [m], polar θ, azimuth ψ of its axis [rad]).

    The magnet's field is sampled once, in the magnet's frame, on a box holding the rod's reach
    around the start pose's relative position plus a margin (``margin`` [m], default 70 % of the
    gap between the magnet and the rod's reach): any pose that keeps the rod's base within the
    margin of where it was *in the magnet frame* is covered, whatever the absolute pose. LM
    rejects poses outside that region and poses whose magnet comes within the rod's reach.
    """

    def __init__(self, spec, magnet, start_position, start_axis, *, margin: float | None = None,
                 spacing: float | None = None, ramp_steps: int = 6, tolerance: float = 1e-10,
                 max_iterations: int = 500):
        super().__init__(spec, solver_tolerance=tolerance, max_iterations=max_iterations)
        self.ramp_steps = check_int_at_least("ramp_steps", ramp_steps, 1)
        from ..fields import MagnetField, check_magnet_clearance, rotation_from_axis
        from .workspace import REACH_MARGIN, ROD_BASE

        self.magnet = magnet
        self.reach = (1.0 + REACH_MARGIN) * spec.length
        p0 = check_target(start_position, "start_position")
        a0 = check_target(start_axis, "start_axis")
        a0 = a0 / np.linalg.norm(a0)
        check_magnet_clearance(magnet, p0, rotation_from_axis(a0), ROD_BASE, self.reach)
        self.local0 = rotation_from_axis(a0).T @ (np.asarray(ROD_BASE) - p0)
        gap = float(np.linalg.norm(np.maximum(np.abs(self.local0) - magnet.half_extent, 0.0))) - self.reach
        if spacing is None:
            spacing = float(np.clip(gap / 5.0, spec.length / 60.0, spec.length / 10.0))
        spacing = check_positive("spacing", spacing, "m")
        room = gap - 3.0 * spacing  # the field pads the box by 2 cells
        self.margin = 0.7 * room if margin is None else check_positive("margin", margin, "m")
        if not 0.0 < self.margin < room:
            raise ValueError(f"margin must be in (0, {room:.4g}) m (the room between the magnet and the rod's reach "
                             f"at the start pose), got {self.margin:.4g}")
        r = self.reach + self.margin
        self.bounds = np.column_stack([self.local0 - r, self.local0 + r])
        self.field = MagnetField(magnet, p0, axis=a0, bounds=self.bounds, spacing=spacing, rod_count=1,
                                 device=self.model.device)
        self._setup_solver(self.model.control(self.field))
        self.lower = np.array([-np.inf, -np.inf, -np.inf, 1e-6, -np.inf])
        self.upper = np.array([np.inf, np.inf, np.inf, math.pi - 1e-6, np.inf])

    def ramp_scales(self, p) -> np.ndarray:
        return np.arange(1, self.ramp_steps + 1) / self.ramp_steps

    @staticmethod
    def _axis(theta: float, psi: float) -> np.ndarray:
        return np.array([math.sin(theta) * math.cos(psi), math.sin(theta) * math.sin(psi), math.cos(theta)])

    @staticmethod
    def _axis_angles(a) -> tuple[float, float]:
        a = np.asarray(a, float) / np.linalg.norm(a)
        return math.acos(max(-1.0, min(1.0, float(a[2])))), math.atan2(float(a[1]), float(a[0]))

    def set_control(self, p) -> None:
        self.field.set(position=p[:3], axis=self._axis(p[3], p[4]))

    def feasible(self, p) -> bool:
        from ..fields import check_magnet_clearance, rotation_from_axis
        from .workspace import ROD_BASE

        local = rotation_from_axis(self._axis(p[3], p[4])).T @ (np.asarray(ROD_BASE) - np.asarray(p[:3]))
        if np.max(np.abs(local - self.local0)) > self.margin:
            return False  # the sampled box would not hold the rod's reach
        try:
            check_magnet_clearance(self.magnet, p[:3], rotation_from_axis(self._axis(p[3], p[4])), ROD_BASE,
                                   self.reach)
        except ValueError:
            return False
        return True

    def columns(self, state, p) -> np.ndarray:
        from .sensitivity import field_parameter_columns

        steps = np.array([1e-5 * self.length] * 3 + [1e-5, 1e-5])
        return field_parameter_columns(self.model, state, self.control, self.set_control, np.asarray(p), steps)

    def describe(self, p) -> dict:
        axis = self._axis(p[3], p[4])
        return {"magnet_position_m": list(map(float, p[:3])), "magnet_axis": axis.tolist()}


def solve_from_starts(problem: _Problem, target_over_L, starts, **options) -> InverseResult:
    """:func:`solve` from each start in turn until one reaches the target; else the closest.

    Several starts guard against a valley: the tip can be nearly insensitive to a combination
    of the controls (e.g. a transverse-magnetised rod mostly twists), and LM from a start on the
    wrong side of it crawls. Times and relaxations add up over the starts tried."""
    best, wall, relax = None, 0.0, 0
    for p0 in starts:
        res = solve(problem, target_over_L, p0, **options)
        wall += res.wall_time_s
        relax += res.relaxations
        if best is None or res.position_error_over_L < best.position_error_over_L:
            best = res
        if res.reachable:
            break
    best.wall_time_s, best.relaxations = wall, relax
    return best


def solve(problem: _Problem, target_over_L, p0, *, target_direction=None, direction_weight: float = 1.0,
          tolerance: float = 1e-6, max_iterations: int = 40, fixed=()) -> InverseResult:
    """Levenberg–Marquardt from ``p0`` to the control placing the tip at ``target_over_L``.

    ``tolerance``: on |tip − target| / L (and on ``direction_weight``·|t − target direction|
    when a direction is given). ``fixed``: indices of parameters held at p0 (planar: ψ).
    """
    t0 = time.perf_counter()
    target = check_target(target_over_L)
    tdir = None
    if target_direction is not None:
        tdir = check_target(target_direction, "target_direction")
        if np.linalg.norm(tdir) == 0.0:
            raise ValueError("target_direction must be a nonzero vector")
        tdir = tdir / np.linalg.norm(tdir)
    tolerance = check_positive("tolerance", tolerance)
    max_iterations = check_int_at_least("max_iterations", max_iterations, 1)
    free = np.array([k for k in range(len(p0)) if k not in set(fixed)])
    lo, hi = problem.lower, problem.upper
    p = np.clip(np.asarray(p0, dtype=float), lo, hi)
    start = problem.describe(p)

    def residual(state):
        tip, t = problem.tip(state)
        r = tip - target
        if tdir is not None:
            r = np.concatenate([r, direction_weight * (t - tdir)])
        return r, tip, t

    # the start: a continuation from straight (the branch the map sampled)
    state, res = problem.ramp(p)
    relaxations = len(problem.ramp_scales(p))
    r, tip, _ = residual(state)
    history = [float(np.linalg.norm(r))]
    lam = 1e-3
    it = 0
    reason = "tolerance reached"
    trial = problem.model.state()
    factor_is_current = True  # the solver's factor belongs to ``state``
    while True:
        if np.linalg.norm(r[:3]) <= tolerance and (tdir is None or np.linalg.norm(r[3:]) <= tolerance):
            break
        if it >= max_iterations:
            reason = f"iteration cap ({max_iterations}) reached"
            break
        it += 1
        try:
            j_tip, j_dir = problem.jacobian(state, p, factor_is_current=factor_is_current)
        except ValueError as exc:  # a marginally stable equilibrium: dq/dp undefined there
            reason = f"sensitivity undefined at the iterate ({exc})"
            break
        jac = j_tip if tdir is None else np.vstack([j_tip, direction_weight * j_dir])
        jac = jac[:, free]
        a = jac.T @ jac
        g = jac.T @ r
        accepted = False
        while lam < 1e12:
            step = np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-12 * np.trace(a)), -g)
            pn = p.copy()
            pn[free] = np.clip(p[free] + step, lo[free], hi[free])
            if np.allclose(pn, p, rtol=0.0, atol=1e-15):
                break
            if problem.feasible(pn):
                trial.assign(state)
                rr = problem.relax(trial, pn)
                relaxations += 1
                factor_is_current = False
                if rr.converged:
                    rn, _, _ = residual(trial)
                    if np.linalg.norm(rn) < np.linalg.norm(r):
                        p, r = pn, rn
                        state, trial = trial, state
                        factor_is_current = True
                        lam = max(lam / 5.0, 1e-9)
                        accepted = True
                        break
            lam *= 4.0
        if not accepted:
            reason = "no further decrease (closest reachable point within the bounds)"
            break
        history.append(float(np.linalg.norm(r)))
        if len(history) > 3 and history[-1] > 0.999 * history[-4]:
            reason = "stalled (closest reachable point within the bounds)"
            break
    lm_tip, _ = problem.tip(state)
    # independent check: a fresh straight rod ramped to the found control
    vstate, vres = problem.ramp(p)
    relaxations += len(problem.ramp_scales(p))
    vtip, vdir = problem.tip(vstate)
    err = float(np.linalg.norm(vtip - target))
    derr = None if tdir is None else float(np.linalg.norm(vdir - tdir))
    reachable = bool(vres is not None and vres.converged and err <= tolerance
                     and (derr is None or direction_weight * derr <= tolerance))
    if not reachable and reason == "tolerance reached":
        reason = "the fresh solve from the straight state lands elsewhere (another branch)"
    problem.set_control(p)
    return InverseResult(reachable, target, vtip, vdir, err, derr, float(np.linalg.norm(vtip - lm_tip)), it,
                         relaxations, time.perf_counter() - t0, problem.describe(p), start, reason, history)

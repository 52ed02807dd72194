"""What the stability cases share: constants, the :class:`Case`/:class:`Check`/:class:`Stage`
records, and helpers that relax a cantilever and measure it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

EPS = float(np.finfo(float).eps)
PHI_REF = math.radians(135.0)  # field angle of the reference cells [rad]
LOAD_REF = 10.0  # dimensionless load Λ of the reference cells
LENGTH_STIFF = 0.1  # m: rod length of the stiffness-ratio sweep (radius varied)
TOL = 1e-8  # requested residual tolerance (the solvers' default)




# --------------------------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One cell of the matrix.

    Attributes:
        name: unique id (also the row label).
        group: which sweep it belongs to.
        expected: statuses physics predicts (``"converged"``, ``"not converged"``, ``"diverged"``,
            ``"failed"``).
        reason: the physical reason for ``expected`` (and for the bound of any check).
        run: ``run(device) -> dict`` with the measurements (see :func:`measure`).
        quick: part of the CI subset (``--quick`` and the tests).
        solver: ``"implicit"`` or ``"explicit"``.
    """

    name: str
    group: str
    expected: tuple[str, ...]
    reason: str
    run: Callable[[str], dict]
    quick: bool = False
    solver: str = "implicit"


@dataclass
class Check:
    """An accuracy or branch check: ``value <= bound`` (``what`` says what is compared)."""

    what: str
    value: float
    bound: float

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.value) and self.value <= self.bound)

    def as_dict(self) -> dict:
        return {"what": self.what, "value": self.value, "bound": self.bound, "ok": self.ok}


@dataclass
class Stage:
    """What one relaxation returned (one cell may chain several, e.g. a field reversal)."""

    model: object
    state: object
    control: object
    result: object
    extra: dict = field(default_factory=dict)


# ------------------------------------------------------------------------------------------ helpers
def warp_rods_module():
    import warp_rods

    return warp_rods


def cantilever_spec(**kw):
    from warp_rods.rod.presets import CantileverSpec

    return CantileverSpec(**kw)


def stiff_spec(ratio: float, segments: int = 100):
    """L = 0.1 m, circular section with E·A·L²/(E·I) = 4 (L/r)² = ``ratio``: r = 2 L / √ratio."""
    return cantilever_spec(length=LENGTH_STIFF, radius=2.0 * LENGTH_STIFF / math.sqrt(ratio), segments=segments)


def relax(model, control, device, *, state=None, explicit=False, max_steps=50_000, **solver_kw) -> Stage:
    wr = warp_rods_module()
    state = model.state() if state is None else state
    if explicit:
        result = wr.SolverExplicit(model, **solver_kw).relax(state, control, max_iterations=max_steps)
    else:
        result = wr.SolverImplicit(model, **solver_kw).relax(state, control)
    return Stage(model, state, control, result)


def planar(spec, phi, load, device, *, state=None, model=None, **kw) -> Stage:
    from warp_rods.rod.presets import cantilever_model, planar_field

    model = cantilever_model(spec, device=device) if model is None else model
    control = model.control(planar_field(spec, phi, load, device))
    return relax(model, control, device, state=state, **kw)


def tip_angle(stage: Stage) -> float:
    from warp_rods import analysis

    return analysis.planar_tip_angle(stage.model, stage.state)


def tip_over_l(stage: Stage, length: float) -> np.ndarray:
    from warp_rods import analysis

    return analysis.tip_position(stage.model, stage.state) / length


def closed_form(phi: float, load: float, sign: float = 1.0) -> tuple[float, np.ndarray]:
    """Tip angle [rad] and tip position / L of eq. 41 / eq. 46 (mirrored when ``sign`` < 0)."""
    import analytic

    th = float(analytic.tip_angle(phi, load))
    dx, dy = (float(v) for v in analytic.tip_position(phi, load))
    return sign * th, np.array([dx, sign * dy, 0.0])


def measure(stage: Stage, *, tip_error_deg=None, tip_error_l=None, checks=(), extra=None) -> dict:
    from warp_rods import analysis

    r = stage.result
    x = stage.state.x.numpy()
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(stage.state.theta.numpy())))
    strain = analysis.max_axial_strain(stage.model, stage.state) if finite else float("nan")
    return {
        "status": r.status[0],
        "residual": float(r.residual[0]),
        "tolerance": float(r.tolerance[0]),
        "iterations": int(r.iterations[0]),
        "escapes": int(r.escapes[0]),
        "wall_s": float(r.solve_time_s),
        "max_axial_strain": strain,
        "state_finite": finite,
        "stiffness_ratio": float(stage.model.rod_stiffness_ratio_np[0]),
        "segments": int(stage.model.rod_segments_np[0]),
        "tip_error_deg": tip_error_deg,
        "tip_error_L": tip_error_l,
        "checks": [c.as_dict() for c in checks],
        "extra": dict(stage.extra, **(extra or {})),
    }


def planar_cell(spec, phi, load, device, *, angle_bound_deg, iter_bound=None, **kw) -> dict:
    """Planar cantilever against the closed form (eq. 41 tip angle, eq. 46 tip position)."""
    st = planar(spec, phi, load, device, **kw)
    th_ref, tip_ref = closed_form(phi, load)
    err = abs(math.degrees(tip_angle(st) - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    checks = [Check("tip angle error [deg] vs eq. 41", err, angle_bound_deg)]
    if iter_bound is not None:
        checks.append(Check("iterations", float(st.result.iterations[0]), iter_bound))
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks)


# Second order in h (clamp acts exactly at s = 0, turning-angle curvature): the tip-angle error at
# φ = 135°, Λ = 10 is 1.7e-3° at N = 100 and 0.64° at N = 5 (c·h² with c ≈ 17°); the bound allows 2.4×.
def h2_bound_deg(segments: int) -> float:
    return 4e-3 * (100.0 / segments) ** 2


ITER_BOUND = 50  # Newton-like convergence: 11-21 iterations measured at every ratio and E; 50 leaves room

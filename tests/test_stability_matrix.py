"""Numerical stability on stiff and extreme cases: the CI subset of ``bench/stability/``
(each cell asserts the outcome physics predicts, with the reason stated in the case), the measured
round-off floor against the solver's, and solver guards: non-finite states are never accepted, the
iteration cap reports NOT_CONVERGED honestly, accepted steps never raise the energy.

Cells that fail for a reason in the core (``KNOWN_ISSUES`` in the bench, each with a proposed patch)
are strict xfails, so they turn into failures the moment the core is fixed and the mark can go.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `bench` is a package at the repository root, not an installed one
    sys.path.insert(0, str(ROOT))

import warp_rods as wr  # noqa: E402
from bench import stability as sm  # noqa: E402
from warp_rods.rod.presets import cantilever_model, planar_field  # noqa: E402
from warp_rods.solvers import CONVERGED, DIVERGED, FAILED, NOT_CONVERGED  # noqa: E402

EPS = float(np.finfo(float).eps)
_ASCII = {"Λ": "Lambda", "φ": "phi", "β": "beta", "°": "deg", "→": "to", "−": "-", "×": "x", "·": "*",
          "²": "2", " ": "_", "|": "", ",": ""}


def _ascii(name: str) -> str:
    return "".join(_ASCII.get(ch, ch) for ch in name)


def _param(case):
    marks = []
    if case.name in sm.KNOWN_ISSUES:
        marks.append(pytest.mark.xfail(reason=sm.KNOWN_ISSUES[case.name], strict=True))
    return pytest.param(case, id=_ascii(case.name), marks=marks)


@pytest.mark.parametrize("case", [_param(c) for c in sm.QUICK_CASES])
def test_matrix_cell(case):
    """Each cell's status is one the physics predicts (reason in ``case.reason``) and its accuracy /
    branch checks hold (each bound documented where the check is built in the bench). Whatever the
    status, a CONVERGED cell has a finite state and a residual within the tolerance it reports."""
    cell = sm.run_case(case, "cpu")
    if cell["status"] == "converged":
        assert cell["state_finite"], "a non-finite state was reported converged"
        assert cell["residual"] <= cell["tolerance"], (cell["residual"], cell["tolerance"])
    assert cell["status"] in case.expected, f"{case.name}: {cell['status']!r} not in {case.expected} ({case.reason})"
    failed = [f"{c['what']} = {c['value']:.3g} > {c['bound']:.3g}" for c in cell["checks"] if not c["ok"]]
    assert not failed, f"{case.name}: " + "; ".join(failed)


def test_quick_subset_covers_every_group():
    """The CI subset samples every sweep of the full matrix (so a regression anywhere shows in CI)."""
    assert {c.group for c in sm.QUICK_CASES} == {c.group for c in sm.CASES}
    assert len({c.name for c in sm.CASES}) == len(sm.CASES)
    for c in sm.CASES:
        assert c.reason and set(c.expected) <= {"converged", "not converged", "diverged", "failed"}


@pytest.mark.parametrize(
    "segments, ratio",
    [
        pytest.param(100, 1e8, id="N100-ratio1e8"),
        pytest.param(500, 1e4, id="N500-ratio1e4"),
    ],
)
def test_round_off_floor_sits_above_measured_noise(segments, ratio):
    """The tolerance floor must exceed the residual noise Newton's method actually reaches after
    converging (median over its plateau, tolerance disabled) by at least 2×, or a rod converges only
    by luck. Reference: the noise scales as ε·N³ (bending) and ε·ratio·N (stretching), coefficients
    0.3-0.95 measured by bench/stability/floor.py; the solver's floor is 10·ε·max(N³, ratio·N)."""
    f = sm.measure_floor(segments, ratio)
    assert f["noise_median"] > 0.0
    assert f["solver_floor"] >= 2.0 * f["noise_median"], f


# ------------------------------------------------------------------------------------- guards
def _energy_and_scale(model, state, control):
    """Energy per rod [J] and its round-off scale Σ|E_i| (the ``energy_abs`` the accept test uses)."""
    import warp as wp

    from warp_rods.terms import default_terms

    e = wp.zeros(model.rod_count, dtype=wp.float64, device=model.device)
    ea = wp.zeros(model.rod_count, dtype=wp.float64, device=model.device)
    active = wp.ones(model.rod_count, dtype=wp.int32, device=model.device)
    for t in default_terms(model, control):
        t.energy(model, state, control, e, ea, active)
    return float(e.numpy()[0]), float(ea.numpy()[0])


@pytest.mark.parametrize("field_t", [1e20, 1e150, 1e300, 1.7e308])
@pytest.mark.parametrize("explicit", [False, True], ids=["implicit", "explicit"])
def test_huge_field_never_returns_a_non_finite_shape_as_converged(field_t, explicit):
    """A field so large that energies, forces or the first trial step overflow. Whatever happens,
    a non-finite state must come with DIVERGED or FAILED, and CONVERGED only with a finite state whose
    residual is within its tolerance. The implicit solver's energy guard (accept_kernel: a trial with a
    non-finite energy is never committed) must in addition return a finite state every time."""
    spec = sm.cantilever_spec(segments=20)
    model = cantilever_model(spec)
    b = field_t * np.array([math.cos(sm.PHI_REF), math.sin(sm.PHI_REF), 0.0])
    control = model.control(wr.UniformField(b))
    state = model.state()
    if explicit:
        result = wr.SolverExplicit(model).relax(state, control, max_steps=500)
    else:
        result = wr.SolverImplicit(model, max_iterations=100).relax(state, control)
    finite = bool(np.all(np.isfinite(state.x.numpy())) and np.all(np.isfinite(state.theta.numpy())))
    code = int(result.status_codes[0])
    if not finite:
        assert code in (DIVERGED, FAILED), result.status
    if code == CONVERGED:
        assert finite and result.residual[0] <= result.tolerance[0]
    if not explicit:
        assert finite, "the implicit energy guard committed a non-finite trial state"


@pytest.mark.parametrize("explicit", [False, True], ids=["implicit", "explicit"])
def test_non_finite_initial_state_is_diverged(explicit):
    """A NaN in the starting positions: the solver must say DIVERGED (init_rods_kernel for the implicit
    solver, the residual check for FIRE), never iterate it into a 'converged' answer."""
    spec = sm.cantilever_spec(segments=10)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, sm.PHI_REF, 1.0))
    state = model.state()
    x = state.x.numpy()
    x[5, 1] = np.nan
    state.x.assign(x)
    solver = wr.SolverExplicit(model) if explicit else wr.SolverImplicit(model)
    result = solver.relax(state, control, **({"max_steps": 200} if explicit else {}))
    assert result.status_codes[0] == DIVERGED, result.status


@pytest.mark.parametrize("explicit", [False, True], ids=["implicit", "explicit"])
def test_iteration_cap_is_not_converged_honestly(explicit):
    """Stopped by the cap on a stiff rod (ratio 1e8): NOT_CONVERGED, the reported residual really is above
    the reported tolerance, the count equals the cap, the state is finite, raise_if_failed raises."""
    spec = sm.stiff_spec(1e8, segments=20)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, sm.PHI_REF, sm.LOAD_REF))
    state = model.state()
    if explicit:
        result, cap = wr.SolverExplicit(model).relax(state, control, max_steps=200), 200
    else:
        result, cap = wr.SolverImplicit(model, max_iterations=3).relax(state, control), 3
    assert result.status_codes[0] == NOT_CONVERGED, result.status
    assert result.residual[0] > result.tolerance[0]
    assert result.iterations[0] == cap
    assert np.all(np.isfinite(state.x.numpy()))
    with pytest.raises(RuntimeError, match="did not converge"):
        result.raise_if_failed()


@pytest.mark.parametrize(
    "name, ratio, phi_deg, load, start",
    [
        ("stiff ratio 1e8", 1e8, 135.0, 10.0, None),
        ("escape from the antiparallel saddle", None, 180.0, 2.6, None),
        ("field reversal", None, -90.0, 10.0, (90.0, 10.0)),
        ("field x100 step", None, 135.0, 1000.0, (135.0, 10.0)),
    ],
    ids=["stiff", "escape", "reversal", "step"],
)
def test_accepted_steps_never_increase_energy(name, ratio, phi_deg, load, start):
    """Dissipation along the damped iteration: the committed energy is non-increasing to round-off.
    Reference: accept_kernel commits a damped step only for gain ratio ρ > 0, or (model change below
    round-off) when the energy rose by at most 64 ε Σ|E_i|, and an escape only for a strict decrease;
    the bound below is that allowance plus the same again for evaluating E twice."""
    spec = sm.cantilever_spec(segments=50) if ratio is None else sm.stiff_spec(ratio, segments=50)
    model = cantilever_model(spec)
    state = model.state()
    if start is not None:
        c0 = model.control(planar_field(spec, math.radians(start[0]), start[1]))
        assert wr.SolverImplicit(model).relax(state, c0).converged
    control = model.control(planar_field(spec, math.radians(phi_deg), load))
    solver = wr.SolverImplicit(model, use_graph=False)
    solver.prepare(state, control)
    energies, scales = [], []
    e0, s0 = _energy_and_scale(model, state, control)
    energies.append(e0)
    scales.append(s0)
    for _ in range(300):
        solver.step(state, control)
        e, s = _energy_and_scale(model, state, control)
        energies.append(e)
        scales.append(s)
        if solver.status.numpy()[0] != 0:
            break
    assert solver.status.numpy()[0] == CONVERGED, name
    e = np.array(energies)
    bound = 128.0 * EPS * np.maximum(np.array(scales[:-1]), np.array(scales[1:]))
    rises = np.diff(e) - bound
    assert np.all(rises <= 0.0), f"{name}: energy rose by {np.max(np.diff(e)):.3e} J (bound {bound.max():.3e})"
    assert e[-1] < e[0]
    assert np.all(np.isfinite(e))

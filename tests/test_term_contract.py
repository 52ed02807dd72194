"""The Term contract's hooks and metadata as the solvers and diagnostics use them."""

import numpy as np
import warp as wp

import warp_rods as wr
from warp_rods.analysis import checks
from warp_rods.fields import DipoleField
from warp_rods.rod.presets import CantileverSpec, cantilever_model
from warp_rods.terms import default_terms
from warp_rods.terms.magnetic import MagneticTerm, MagneticTorqueTerm

SPEC = CantileverSpec(segments=10)


def _setup():
    model = cantilever_model(SPEC)
    control = model.control(DipoleField([0.0, -14.0, 3.0], [SPEC.length, -0.07, 0.01]))
    rng = np.random.default_rng(5)
    d = rng.normal(size=model.dof_count) * 3e-3 * SPEC.length
    d[model.dof_fixed_np == 1] = 0.0
    return model, control, checks.displaced(model, model.state(), control, d), checks.displaced(
        model, model.state(), control, 2.0 * d)


def _energy(term, model, state, control) -> np.ndarray:
    """The term's energy-only kernel at ``state`` [J per rod]."""
    out = wp.zeros(model.rod_count, dtype=wp.float64)
    out_abs = wp.zeros(model.rod_count, dtype=wp.float64)
    term.energy(model, state, control, out, out_abs, wp.ones(model.rod_count, dtype=wp.int32))
    return out.numpy().copy()


def test_lagged_field_is_taken_in_begin_step_not_by_call_order():
    """The lagged torque-only term freezes B where begin_step was called: its energy at a trial
    state is the same whether or not evaluate ran in between (it used to re-sample B inside
    evaluate, so the lag depended on the order of calls), and differs from the energy with B
    frozen at the trial itself (the lag is real: relative difference > 1e-6)."""
    import warp as wp

    model, control, state, trial = _setup()
    active = wp.ones(model.rod_count, dtype=wp.int32)
    term = MagneticTorqueTerm()
    term.begin_step(model, state, control, active)
    e_direct = _energy(term, model, trial, control)
    out = wr.terms.Assembly(model)
    out.zero()
    term.evaluate(model, state, control, out, active, False)
    term.evaluate(model, trial, control, out, active, False)  # evaluating elsewhere does not move the lag
    e_after = _energy(term, model, trial, control)
    np.testing.assert_array_equal(e_after, e_direct)
    term.begin_step(model, trial, control, active)
    e_at_trial = _energy(term, model, trial, control)
    assert abs(e_at_trial[0] - e_direct[0]) > 1e-6 * abs(e_direct[0])


def test_torque_only_is_asked_for_one_way():
    """default_terms(gradient_force=False) selects the lagged term in a non-uniform field and the
    plain torque in a uniform one; the metadata says what each term is."""
    model, control, _, _ = _setup()
    terms = default_terms(model, control, gradient_force=False)
    mag = [t for t in terms if t.field_linear]
    assert len(mag) == 1 and isinstance(mag[0], MagneticTorqueTerm) and not mag[0].conservative
    uniform = model.control(wr.UniformField([0.0, 0.01, 0.0]))
    mag = [t for t in default_terms(model, uniform, gradient_force=False) if t.field_linear]
    assert len(mag) == 1 and type(mag[0]) is MagneticTerm and mag[0].conservative
    assert [t.internal for t in terms] == [True, True, False]

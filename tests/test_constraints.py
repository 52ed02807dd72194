"""Boundary conditions that change in time: the base pose, the fixed DOFs and prescribed node
positions live in the Control, so changing them changes data (no new Model, no re-recorded
graph), and a moved base carries the whole state rigidly as the warm start."""

import math

import numpy as np
import pytest

import warp_rods as wr
from warp_rods import analysis
from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field

SPEC = CantileverSpec(segments=24)
L = SPEC.length


def _rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def test_moved_base_warm_start_is_the_rigidly_carried_equilibrium():
    """Relax a bent cantilever; then translate and rotate its base and rotate the (uniform) field
    with it: the problem is the same one in the moved frame. Relaxing the same state again
    carries it rigidly to the new base (not node 0 alone), so it starts at the equilibrium and
    converges in fewer iterations than a relax from rest under the moved control, to the same
    shape: R(x − p0) + p1 to 1e-7 L (both stop at residual ≤ 1e-8 E·I/L², i.e. positions within
    ~1e-8 L of the exact discrete equilibrium; 10× margin)."""
    model = cantilever_model(SPEC)
    field = planar_field(SPEC, math.radians(120.0), 6.0)
    control = model.control(field)
    solver = wr.SolverImplicit(model)
    state = model.state()
    assert solver.relax(state, control).converged
    x0 = state.x.numpy().copy()
    p0 = model.base_position_np[0]
    r = _rotation([0.2, -0.5, 1.0], 0.9)
    p1 = np.array([0.004, -0.01, 0.02])
    control.set_base_pose([p1], [r @ model.base_frame_np[0]])
    field.set(field.values[0] @ r.T)
    carried = solver.relax(state, control)
    fresh_state = model.state()
    fresh = wr.SolverImplicit(model).relax(fresh_state, control)
    assert carried.converged and fresh.converged
    expected = (x0 - p0) @ r.T + p1
    np.testing.assert_allclose(state.x.numpy(), expected, rtol=0, atol=1e-7 * L)
    np.testing.assert_allclose(fresh_state.x.numpy(), expected, rtol=0, atol=1e-7 * L)
    assert carried.iterations[0] < fresh.iterations[0], (carried.iterations, fresh.iterations)
    assert carried.iterations[0] <= 2  # the carried state is already an equilibrium: the probe step


def test_pins_and_prescribed_nodes_change_in_the_control_without_recording_a_graph():
    """Pinning the tip through the Control gives bit for bit the rod of a model built with that
    pin; a prescribed tip position is met exactly; releasing the pin gives the free cantilever
    (1e-7 L, as above); the solver records its graph once for all of it."""
    n = SPEC.segments
    builder = wr.RodBuilder()
    builder.set_gravity((0.0, -9.81, 0.0))
    kw = dict(length=L, segments=n, section=SPEC.section(), youngs_modulus=SPEC.youngs_modulus,
              density=SPEC.density)
    builder.add_rod(**kw)
    model = builder.finalize()
    pinned = wr.RodBuilder()
    pinned.set_gravity((0.0, -9.81, 0.0))
    pinned.add_rod(**kw, pinned_nodes=[n])
    pinned = pinned.finalize()

    control = model.control()
    solver = wr.SolverImplicit(model)
    state = model.state()
    assert solver.relax(state, control).converged  # free cantilever under gravity
    assert solver.graph_captures == 1
    free_tip = analysis.tip_position(model, state)
    assert free_tip[1] < -1e-3 * L

    # the pin as data: same arithmetic as the pin frozen in a model
    control.set_pinned(0, [n])
    assert control.pinned_nodes(0) == (0, n)
    state = model.state()
    ref = model.state()
    assert solver.relax(state, control).converged
    assert wr.SolverImplicit(pinned).relax(ref, pinned.control()).converged
    np.testing.assert_array_equal(state.x.numpy(), ref.x.numpy())

    # a prescribed tip position (the straight rod's tip turned by 0.1 rad about the base): met
    # exactly, and the rod turns with it (mid node ≈ 0.05 L higher than with the tip at rest)
    target = L * np.array([math.cos(0.1), math.sin(0.1), 0.0])
    control.set_pinned(0, [n], positions=[target])
    result = solver.relax(state, control)
    assert result.converged
    np.testing.assert_array_equal(analysis.tip_position(model, state), target)
    assert state.x.numpy()[n // 2, 1] > ref.x.numpy()[n // 2, 1] + 0.03 * L

    # released again: back to the free cantilever
    control.set_pinned(0, [])
    assert control.pinned_nodes(0) == (0,)
    assert solver.relax(state, control).converged
    np.testing.assert_allclose(analysis.tip_position(model, state), free_tip, rtol=0, atol=1e-7 * L)
    assert solver.graph_captures == 1  # every change above was data: the graph was replayed


def test_explicit_solver_reads_the_same_constraints():
    """FIRE holds a pin set through the Control exactly too (same mask in its kernels)."""
    model = cantilever_model(CantileverSpec(segments=8))
    control = model.control(planar_field(CantileverSpec(segments=8), math.radians(90.0), 2.0))
    control.set_pinned(0, [8])
    state = model.state()
    tip = analysis.tip_position(model, state)
    wr.SolverExplicit(model).relax(state, control, max_iterations=2000)
    np.testing.assert_array_equal(analysis.tip_position(model, state), tip)


@pytest.mark.parametrize("call, message", [
    (lambda c: c.set_pinned(0, [99]), "[0, 24]"),
    (lambda c: c.set_pinned(3, [1]), "rod must be an index"),
    (lambda c: c.set_pinned(0, [1, 2], positions=[[0.0, 0.0, 0.0]]), "positions must have shape (2, 3)"),
    (lambda c: c.set_pinned(0, [1], positions=[[0.0, math.nan, 0.0]]), "positions"),
])
def test_bad_constraints_are_refused(call, message):
    control = cantilever_model(SPEC).control()
    with pytest.raises(ValueError, match=None) as err:
        call(control)
    assert message in str(err.value)

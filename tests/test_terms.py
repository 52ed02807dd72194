"""Energy terms: analytic gradients and Hessians against finite differences, invariances.

Reference: central finite differences of the energy (for gradients) and of the analytic gradient
(for Hessians), in float64 on a small random 3D rod with natural curvature and twist, an
anisotropic rectangular section, a random magnetisation and a displaced state. The displaced
states carry their reference frames by parallel transport, exactly as the solver does.
Tolerances: the step (1e-6 relative) gives truncation ~1e-12 and round-off ~1e-10 of the
largest entry, so 1e-7 relative leaves a margin of 1000 while any wrong term (an error of
order 1) fails by many orders of magnitude.
"""

import math

import numpy as np
import pytest
import warp as wp

import warp_rods as wr
from warp_rods.analysis import checks
from warp_rods.terms.bend_twist import BendTwistTerm
from warp_rods.terms.gravity import GravityTerm
from warp_rods.terms.magnetic import MagneticTerm
from warp_rods.terms.stretch import StretchTerm


def random_rod(seed=0, segments=6, clamped=True):
    rng = np.random.default_rng(seed)
    b = wr.RodBuilder()
    b.set_gravity((0.3, -9.81, 1.2))
    b.add_rod(length=0.01, segments=segments, section=wr.RectangularSection(0.8e-3, 0.3e-3), youngs_modulus=1e6,
              poisson_ratio=0.3, magnetization=rng.normal(size=(segments, 3)) * 1e5, rest_curvature=(30.0, -20.0),
              rest_twist=15.0, clamped=clamped)
    model = b.finalize()
    control = model.control(wr.UniformField([0.01, -0.02, 0.015]))
    d = rng.normal(size=model.dof_count) * 1e-4
    d[3::4] = rng.normal(size=len(d[3::4])) * 0.3
    d[model.dof_fixed_np == 1] = 0.0
    state = checks.displaced(model, model.state(), control, d)
    return model, state, control


TERMS = [StretchTerm(), BendTwistTerm(), MagneticTerm(), GravityTerm()]


@pytest.mark.parametrize("clamped", [True, False])
@pytest.mark.parametrize("term", TERMS, ids=lambda t: t.name)
def test_gradient_matches_finite_differences(term, clamped):
    model, state, control = random_rod(1, clamped=clamped)
    _, g, _ = checks.evaluate(model, state, control, [term], hessian=False)
    g_fd = checks.finite_difference_gradient(model, state, control, [term])
    free = model.dof_fixed_np == 0
    scale = np.max(np.abs(g_fd[free]))
    assert scale > 0.0
    np.testing.assert_allclose(g[free], g_fd[free], rtol=0, atol=1e-7 * scale)


@pytest.mark.parametrize("term", TERMS[:3], ids=lambda t: t.name)
def test_hessian_matches_finite_differences_of_gradient(term):
    model, state, control = random_rod(2)
    _, _, h = checks.evaluate(model, state, control, [term])
    n = model.dof_count
    free = model.dof_fixed_np == 0
    h_fd = np.zeros((n, n))
    hl = float(np.mean(model.rest_length.numpy()))
    for k in np.flatnonzero(free):
        step = 1e-6 if k % 4 == 3 else 1e-6 * hl
        d = np.zeros(n)
        d[k] = step
        gp = checks.evaluate(model, checks.displaced(model, state, control, d), control, [term], hessian=False)[1]
        gm = checks.evaluate(model, checks.displaced(model, state, control, -d), control, [term], hessian=False)[1]
        h_fd[:, k] = (gp - gm) / (2 * step)
    f = np.ix_(free, free)
    # The FD of the gradient is the Hessian plus an antisymmetric part from the path dependence of
    # parallel transport (proportional to the twisting moment): compare symmetric parts.
    sym = 0.5 * (h_fd + h_fd.T)
    scale = np.max(np.abs(sym[f]))
    np.testing.assert_allclose(h[f], sym[f], rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(h, h.T, rtol=0, atol=0)


def _rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def test_energy_is_invariant_under_rigid_motions():
    """Rotating and translating the rod, its clamp frame and the (uniform) field together leaves
    every energy term unchanged (to round-off, 1e-12 relative)."""
    model, state, control = random_rod(3)
    e0 = checks.energy(model, state, control)
    r = _rotation([0.3, -1.0, 0.7], 1.1)
    shift = np.array([0.02, -0.01, 0.005])
    moved = model.state()
    moved.assign(state)
    moved.x.assign(state.x.numpy() @ r.T + shift)
    moved.tangent.assign(state.tangent.numpy() @ r.T)
    moved.ref_d1.assign(state.ref_d1.numpy() @ r.T)
    control2 = model.control(wr.UniformField(control.field.values[0] @ r.T))
    control2.base_position.assign(control.base_position.numpy() @ r.T + shift)
    control2.base_d1.assign(control.base_d1.numpy() @ r.T)
    control2.base_tangent.assign(control.base_tangent.numpy() @ r.T)
    e1 = checks.energy(model, moved, control2)
    # gravity is not invariant under rotation of the rod alone: compare the other terms
    terms = [StretchTerm(), BendTwistTerm(), MagneticTerm()]
    e0 = checks.energy(model, state, control, terms)
    e1 = checks.energy(model, moved, control2, terms)
    np.testing.assert_allclose(e1, e0, rtol=1e-12)


def test_rest_state_is_stress_free():
    """A pre-curved, pre-twisted rod at rest: zero elastic energy and zero elastic gradient."""
    b = wr.RodBuilder()
    b.add_rod(length=0.02, segments=20, section=wr.RectangularSection(1e-3, 0.5e-3), youngs_modulus=1e6,
              rest_curvature=(40.0, 25.0), rest_twist=30.0)
    model = b.finalize()
    state, control = model.state(), model.control()
    e, g, _ = checks.evaluate(model, state, control, [StretchTerm(), BendTwistTerm()], hessian=False)
    assert abs(e[0]) < 1e-20
    assert np.max(np.abs(g)) < 1e-12

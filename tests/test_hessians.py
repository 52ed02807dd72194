"""Analytic Hessians against finite differences.

Bend–twist: the closed-form Jacobian of the analytic gradient (terms/bend_twist_hessian.py) against
(a) the central-difference Hessian it replaced (same kernel, ``hessian="finite_difference"``) and
(b) central differences of the assembled gradient over the DOFs (frames transported to each
displaced state, as the solver does; symmetric part, since the antisymmetric part is the holonomy
of parallel transport). Rods are 3D with twist, natural curvature and twist, anisotropic
rectangular sections, clamped or free, with small and with large displacements (turning angles
up to ~1 rad, and one nearly straight rod where the angle series apply).

Tolerance 1e-7 of the largest entry: the reference's truncation (step 1e-5: ~1e-10 relative) and
round-off (~1e-11 / 1e-5 ≈ 1e-6 of an entry's own scale at worst, far below the largest entry)
leave a margin of ≥ 100, while a wrong or missing term (an error of order one in some entry)
fails by orders of magnitude.
"""

import numpy as np
import pytest

import warp_rods as wr
from warp_rods.analysis import checks
from warp_rods.terms.bend_twist import BendTwistTerm

ANALYTIC = BendTwistTerm()
FINITE_DIFFERENCE = BendTwistTerm(hessian="finite_difference")


def bent_rod(seed, amplitude, clamped=True, segments=7, rest=(30.0, -20.0), rest_twist=15.0):
    """A random 3D rod: anisotropic section, natural curvature and twist, displaced by ``amplitude``
    (relative to the edge length) with random twists."""
    rng = np.random.default_rng(seed)
    b = wr.RodBuilder()
    b.add_rod(length=0.01, segments=segments, section=wr.RectangularSection(0.8e-3, 0.3e-3), youngs_modulus=1e6,
              poisson_ratio=0.3, rest_curvature=rest, rest_twist=rest_twist, clamped=clamped)
    model = b.finalize()
    control = model.control(None)
    h = 0.01 / segments
    d = rng.normal(size=model.dof_count) * amplitude * h
    d[3::4] = rng.normal(size=len(d[3::4])) * 0.5
    d[model.dof_fixed_np == 1] = 0.0
    state = checks.displaced(model, model.state(), control, d)
    return model, state, control


CASES = [
    pytest.param(0, 0.05, True, id="clamped-small"),
    pytest.param(1, 0.4, True, id="clamped-large"),
    pytest.param(2, 0.4, False, id="free-large"),
    pytest.param(3, 0.2, False, id="free-medium"),
]


def band_dense(model, state, control, term):
    _, g, h = checks.evaluate(model, state, control, [term])
    return g, h


@pytest.mark.parametrize("seed,amplitude,clamped", CASES)
def test_bend_twist_hessian_matches_central_difference_hessian(seed, amplitude, clamped):
    model, state, control = bent_rod(seed, amplitude, clamped)
    g_a, h_a = band_dense(model, state, control, ANALYTIC)
    g_f, h_f = band_dense(model, state, control, FINITE_DIFFERENCE)
    np.testing.assert_array_equal(g_a, g_f)  # the gradient is the same code either way
    free = model.dof_fixed_np == 0
    f = np.ix_(free, free)
    scale = np.max(np.abs(h_f[f]))
    assert scale > 0.0
    np.testing.assert_allclose(h_a[f], h_f[f], rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(h_a, h_a.T, rtol=0, atol=0)


@pytest.mark.parametrize("seed,amplitude,clamped", CASES[1:3])
def test_bend_twist_hessian_matches_differences_of_the_gradient(seed, amplitude, clamped):
    model, state, control = bent_rod(seed, amplitude, clamped)
    _, h = band_dense(model, state, control, ANALYTIC)
    n = model.dof_count
    free = model.dof_fixed_np == 0
    hl = 0.01 / model.rod_segments_np[0]
    h_fd = np.zeros((n, n))
    for k in np.flatnonzero(free):
        step = 1e-5 if k % 4 == 3 else 1e-5 * hl
        d = np.zeros(n)
        d[k] = step
        gp = checks.evaluate(model, checks.displaced(model, state, control, d), control, [ANALYTIC], hessian=False)[1]
        gm = checks.evaluate(model, checks.displaced(model, state, control, -d), control, [ANALYTIC], hessian=False)[1]
        h_fd[:, k] = (gp - gm) / (2 * step)
    f = np.ix_(free, free)
    sym = 0.5 * (h_fd + h_fd.T)
    scale = np.max(np.abs(sym[f]))
    np.testing.assert_allclose(h[f], sym[f], rtol=0, atol=1e-7 * scale)


def test_bend_twist_hessian_nearly_straight():
    """Turning angles ~1e-3 rad (the series branch of d²(φ/sin φ)/dc²) and no rest curvature."""
    model, state, control = bent_rod(4, 1e-3, True, rest=(0.0, 0.0), rest_twist=0.0)
    _, h_a = band_dense(model, state, control, ANALYTIC)
    _, h_f = band_dense(model, state, control, FINITE_DIFFERENCE)
    free = model.dof_fixed_np == 0
    f = np.ix_(free, free)
    scale = np.max(np.abs(h_f[f]))
    np.testing.assert_allclose(h_a[f], h_f[f], rtol=0, atol=1e-7 * scale)


def test_bend_twist_hessian_option_is_checked():
    with pytest.raises(ValueError, match="hessian"):
        BendTwistTerm(hessian="exact")


# -- magnetic term ----------------------------------------------------------------------------

def magnetic_rod(seed, field_kind):
    """A random 3D rod with a random magnetisation (all three material components), displaced
    with twists, in a uniform field, a point-dipole field (body force on) or the lagged torque-only
    model of the dipole field."""
    from warp_rods.fields import DipoleField, UniformField

    rng = np.random.default_rng(seed)
    segments = 6
    b = wr.RodBuilder()
    b.add_rod(length=0.01, segments=segments, section=wr.RectangularSection(0.8e-3, 0.3e-3), youngs_modulus=1e6,
              poisson_ratio=0.3, magnetization=rng.normal(size=(segments, 3)) * 1e5, rest_curvature=(30.0, -20.0),
              rest_twist=15.0, clamped=True)
    model = b.finalize()
    if field_kind == "uniform":
        field = UniformField([0.01, -0.02, 0.015])
    elif field_kind == "dipole":
        field = DipoleField(moment=[0.3, -0.5, 0.8], position=[0.004, 0.012, -0.006])
    else:  # a gridded magnet (the tricubic B-spline) plus a uniform field
        field = gridded_magnet() + UniformField([0.01, -0.02, 0.015])
    control = model.control(field)
    d = rng.normal(size=model.dof_count) * 0.3 * (0.01 / segments)
    d[3::4] = rng.normal(size=len(d[3::4])) * 0.5
    d[model.dof_fixed_np == 1] = 0.0
    state = checks.displaced(model, model.state(), control, d)
    return model, state, control


def gridded_magnet():
    """A Ø10×10 mm magnet 3 cm from the rod, sampled at 2 mm on a box around the rod's reach."""
    from warp_rods import fields as mg

    pos = np.array([0.02, 0.02, 0.01])
    bounds = mg.workspace_bounds([0.0, 0.0, 0.0], 0.012, pos, axis=[0.0, 1.0, -1.0])
    return mg.MagnetField(mg.Cylinder(0.01, 0.01), pos, axis=[0.0, 1.0, -1.0], bounds=bounds, spacing=2e-3)


@pytest.mark.parametrize("field_kind", ["uniform", "dipole", "dipole-torque-only", "magnet+uniform"])
def test_magnetic_hessian_matches_central_difference_hessian(field_kind):
    from warp_rods.terms.magnetic import MagneticTerm

    model, state, control = magnetic_rod(5, field_kind.split("-")[0])
    if field_kind == "magnet+uniform":
        assert type(control.field).dgrad_B is not None  # the sum has exact second derivatives
    force = None if field_kind != "dipole-torque-only" else False
    analytic = MagneticTerm(gradient_force=force)
    reference = MagneticTerm(gradient_force=force, hessian="finite_difference")
    if force is False:
        # the lagged torque-only term freezes B at the state it first sees: both terms see this one
        analytic.begin_step(model, state, control, None)
        reference.begin_step(model, state, control, None)
    _, g_a, h_a = checks.evaluate(model, state, control, [analytic])
    _, g_f, h_f = checks.evaluate(model, state, control, [reference])
    np.testing.assert_array_equal(g_a, g_f)
    free = model.dof_fixed_np == 0
    f = np.ix_(free, free)
    scale = np.max(np.abs(h_f[f]))
    assert scale > 0.0
    np.testing.assert_allclose(h_a[f], h_f[f], rtol=0, atol=1e-7 * scale)


def test_dipole_second_derivative_matches_differences_of_its_gradient():
    """dgrad_B(x, v) of the dipole against central differences of its analytic ∇B along v."""
    import warp as wp

    from warp_rods._types import mat33, vec3
    from warp_rods.fields import DipoleField

    field = DipoleField(moment=[0.3, -0.5, 0.8], position=[0.004, 0.012, -0.006])
    rng = np.random.default_rng(7)
    x = rng.normal(size=(6, 3)) * 0.01
    v = rng.normal(size=(6, 3))

    @wp.kernel
    def probe(params: wp.array2d(dtype=wp.float64), xs: wp.array(dtype=vec3), vs: wp.array(dtype=vec3),
              step: wp.float64, out: wp.array(dtype=mat33), ref: wp.array(dtype=mat33)):
        i = wp.tid()
        out[i] = DipoleField.dgrad_B(params, 0, xs[i], vs[i])
        gp = DipoleField.grad_B(params, 0, xs[i] + vs[i] * step)
        gm = DipoleField.grad_B(params, 0, xs[i] - vs[i] * step)
        ref[i] = (gp - gm) * (wp.float64(0.5) / step)

    out = wp.zeros(6, dtype=mat33)
    ref = wp.zeros(6, dtype=mat33)
    wp.launch(probe, dim=6, inputs=[field.params, wp.array(x, dtype=vec3), wp.array(v, dtype=vec3),
                                    wp.float64(1e-7), out, ref])
    o, r = out.numpy(), ref.numpy()
    # step 1e-7 m at |x − p| ≳ 3 mm (relative ≲ 3e-5): truncation ≲ 1e-8, round-off ~1e-10 of the entries
    np.testing.assert_allclose(o, r, rtol=0, atol=1e-6 * np.max(np.abs(r)))


def test_gridded_magnet_second_derivative_matches_differences_of_its_gradient():
    """dgrad_B of the B-spline interpolant (and of the equivalent dipole outside the box) against
    central differences of the interpolant's own ∇B (exact derivative of the same piecewise
    polynomial: the difference is truncation only, well inside a cell)."""
    import warp as wp

    from warp_rods._types import mat33, vec3

    field = gridded_magnet()
    cls = type(field)
    rng = np.random.default_rng(8)
    x = np.vstack([rng.uniform(-0.01, 0.01, size=(5, 3)), [[0.3, -0.2, 0.1]]])  # last: outside the box
    v = rng.normal(size=(6, 3))

    @wp.kernel
    def probe(params: wp.array2d(dtype=wp.float64), xs: wp.array(dtype=vec3), vs: wp.array(dtype=vec3),
              step: wp.float64, out: wp.array(dtype=mat33), ref: wp.array(dtype=mat33)):
        i = wp.tid()
        out[i] = cls.dgrad_B(params, 0, xs[i], vs[i])
        gp = cls.grad_B(params, 0, xs[i] + vs[i] * step)
        gm = cls.grad_B(params, 0, xs[i] - vs[i] * step)
        ref[i] = (gp - gm) * (wp.float64(0.5) / step)

    out = wp.zeros(6, dtype=mat33)
    ref = wp.zeros(6, dtype=mat33)
    wp.launch(probe, dim=6, inputs=[field.params, wp.array(x, dtype=vec3), wp.array(v, dtype=vec3),
                                    wp.float64(1e-7), out, ref])
    o, r = out.numpy(), ref.numpy()
    for k in range(6):
        # step 1e-7 m ≪ the 2 mm cells (a point within 1e-7 of a cell face would see the jump of
        # the third derivative: probability ~1e-4 per point)
        np.testing.assert_allclose(o[k], r[k], rtol=0, atol=1e-6 * np.max(np.abs(r[k])))

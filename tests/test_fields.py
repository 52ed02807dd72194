"""Permanent-magnet fields (warp_rods.fields) against magpylib, finite differences and multipole theory.

References, each stated at its test: magpylib 6 (``magpy.misc.Dipole``, ``magpy.magnet.Cylinder``
/ ``Cuboid``: closed-form fields of uniformly magnetised bodies), central finite differences of
magpylib's B for ∇B, the on-axis expansion of a cylinder's field for the multipole error, and
Maxwell's equations (∇·B = 0, ∇×B = 0 outside sources) for the structure of ∇B.

magpylib takes μ0 from scipy.constants (CODATA 2022, 1.25663706127e-6 T·m/A); the kernels use
4π·1e-7: the two differ by 1.3e-10 relative, which sets the floor of the dipole comparisons.
"""

import math

import numpy as np
import pytest

magpy = pytest.importorskip("magpylib")

import warp_rods as wr  # noqa: E402
from warp_rods.analysis import checks  # noqa: E402
from warp_rods import fields as mg  # noqa: E402
from warp_rods.terms.magnetic import MagneticTorqueTerm  # noqa: E402

MU0_FLOOR = 1e-9  # 1.3e-10 from the μ0 values (module docstring), with margin for round-off


def rel_err(a, b, axis=1):
    """|a − b| / |b| per point (vectors: axis=1, matrices: axis=(1, 2))."""
    return np.linalg.norm(a - b, axis=axis) / np.linalg.norm(b, axis=axis)


def shell_points(rng, n, r_min, r_max, center=(0.0, 0.0, 0.0)):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.asarray(center) + d * rng.uniform(r_min, r_max, size=(n, 1))


# -- point dipole ---------------------------------------------------------------------------------
def test_dipole_B_matches_magpylib():
    """B of DipoleField vs magpy.misc.Dipole at random points 1–30 cm away (same formula;
    tolerance: the μ0 floor)."""
    rng = np.random.default_rng(0)
    m, p = np.array([0.3, -0.2, 1.1]), np.array([0.01, 0.02, -0.03])
    field = mg.DipoleField(m, p)
    pts = shell_points(rng, 300, 0.01, 0.3, p)
    b, _ = mg.field_at(field, pts, gradient=False)
    ref = magpy.misc.Dipole(moment=m, position=p).getB(pts)
    np.testing.assert_array_less(rel_err(b, ref), MU0_FLOOR)


def test_dipole_gradient_matches_finite_differences_of_magpylib():
    """Analytic ∇B vs central differences of magpylib's B, step δ = 1e-7 m at r ≥ 1 cm: truncation
    ~ (δ/r)² ≤ 1e-10, round-off ~ 1e-16 r/δ ≤ 1e-10, μ0 floor 1.3e-10 ⇒ 1e-8."""
    rng = np.random.default_rng(1)
    m, p = np.array([-0.5, 0.9, 0.2]), np.array([0.0, -0.01, 0.02])
    field = mg.DipoleField(m, p)
    pts = shell_points(rng, 200, 0.01, 0.2, p)
    _, g = mg.field_at(field, pts)
    src = magpy.misc.Dipole(moment=m, position=p)
    g_fd = checks.finite_difference_jacobian(lambda x: src.getB(x), pts, 1e-7)
    np.testing.assert_array_less(rel_err(g, g_fd, (1, 2)), 1e-8)


def test_dipole_gradient_is_symmetric_and_traceless():
    """Outside its source a field is curl-free (∇B symmetric) and divergence-free (tr ∇B = 0);
    the analytic dipole gradient is both to round-off (1e-14 of |∇B|)."""
    rng = np.random.default_rng(2)
    field = mg.DipoleField(rng.normal(size=3), rng.normal(size=3) * 0.01)
    _, g = mg.field_at(field, shell_points(rng, 100, 0.005, 0.5))
    scale = np.linalg.norm(g, axis=(1, 2))
    np.testing.assert_array_less(np.abs(np.trace(g, axis1=1, axis2=2)) / scale, 1e-14)
    np.testing.assert_array_less(np.linalg.norm(g - g.transpose(0, 2, 1), axis=(1, 2)) / scale, 1e-14)


def test_dipole_core_returns_zero_and_set_is_in_place():
    """Within DIPOLE_CORE_RADIUS (1 nm) the kernels return 0 (documented, nothing raised); set()
    rewrites the same params array (captured graphs stay valid)."""
    field = mg.DipoleField([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    b, g = mg.field_at(field, [[0.0, 0.0, 0.0], [0.0, 0.0, 1e-10]])
    assert np.all(b == 0.0) and np.all(g == 0.0)
    ptr = field.params.ptr
    field.set(position=[0.0, 0.0, -0.1])
    assert field.params.ptr == ptr
    b, _ = mg.field_at(field, [[0.0, 0.0, 0.0]], gradient=False)
    np.testing.assert_allclose(b[0], [0.0, 0.0, 2e-7 / 0.1**3], rtol=1e-14)  # on axis: μ0 2m/(4π r³)
    with pytest.raises(ValueError, match="moment"):
        field.set(moment=[0.0, 0.0, 0.0])


def test_cylinder_far_field_is_its_equivalent_dipole_to_octupole_order():
    """A uniformly magnetised cylinder (Ø D = 2R, height H) has no quadrupole; on its axis
    B(z) = Br/2 [(z+H/2)/√((z+H/2)²+R²) − (z−H/2)/√((z−H/2)²+R²)]
         = B_dip [1 + (H² − 3R²)/(2z²) + O(z⁻⁴)],   B_dip = μ0 m/(2π z³), m = Br V/μ0.
    At 10 and 20 diameters the measured error must equal this octupole term to 3 % (the O(z⁻⁴)
    remainder, measured: 1.3 % of it at 10 D, 0.3 % at 20 D), and off axis the worst error must
    fall by 4 (±25 %) when the distance doubles."""
    cyl = mg.Cylinder(diameter=0.01, height=0.01, remanence=1.2)
    src = cyl.magpylib()
    dip = mg.DipoleField([0.0, 0.0, mg.equivalent_moment(cyl)], [0.0, 0.0, 0.0])
    r_cyl = cyl.diameter / 2
    worst = []
    rng = np.random.default_rng(3)
    for n_diam in (10.0, 20.0):
        z = n_diam * cyl.diameter
        b, _ = mg.field_at(dip, [[0.0, 0.0, z]], gradient=False)
        measured = src.getB([0.0, 0.0, z])[2] / b[0, 2] - 1.0
        predicted = (cyl.height**2 - 3 * r_cyl**2) / (2 * z**2)
        np.testing.assert_allclose(measured, predicted, rtol=0.03)
        pts = shell_points(rng, 400, z, z)
        bd, _ = mg.field_at(dip, pts, gradient=False)
        e = np.linalg.norm(src.getB(pts) - bd, axis=1) / np.linalg.norm(bd, axis=1)
        worst.append(e.max())
    assert worst[0] < 4 * (r_cyl / (10 * cyl.diameter)) ** 2  # the octupole is O((R/r)²)
    assert 0.75 * 0.25 < worst[1] / worst[0] < 1.25 * 0.25


# -- gridded finite magnets -----------------------------------------------------------------------
# Interpolation error measured for this module (tricubic B-spline of magpylib samples, not-a-knot
# ends), 3000 random points in boxes 3–7 cm from a Ø10×10 mm magnet at h = 2, 1, 0.5 mm:
# max |ΔB|/|B| ≤ 1.8 (h/r)⁴ and max |Δ∇B|/|∇B| ≤ 1.3 (h/r)³ (r: distance to the magnet centre),
# i.e. 3e-5 and 3e-4 at h = 2 mm, 1.7e-6 and 3e-5 at 1 mm. The tests allow 3 (h/r)⁴ and 2.5 (h/r)³.
B_ERR_CONST = 3.0
G_ERR_CONST = 2.5


def posed_magnet(magnet, spacing, rod_count=1):
    """``magnet`` 5 cm from the origin along (1, 1, 1)/√3, magnetised along (0, 1, −1)/√2 (a generic
    pose), gridded on a box containing the ball of radius 2 cm around the origin."""
    pos = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0) * 0.05
    axis = np.array([0.0, 1.0, -1.0])
    bounds = mg.workspace_bounds([0.0, 0.0, 0.0], 0.02, pos, axis=axis)
    return mg.MagnetField(magnet, pos, axis=axis, bounds=bounds, spacing=spacing, rod_count=rod_count)


def ball_points(rng, n, radius=0.02):
    p = rng.uniform(-radius, radius, size=(4 * n, 3))
    return p[np.linalg.norm(p, axis=1) < radius][:n]


@pytest.mark.parametrize("magnet", [mg.Cylinder(0.01, 0.01), mg.Cuboid((0.008, 0.012, 0.01), remanence=1.3)],
                         ids=["cylinder", "cuboid"])
def test_grid_magnet_matches_magpylib(magnet):
    """B and ∇B of the gridded magnet vs magpylib's B and central differences of it (δ = 1e-6 m:
    FD error ~1e-9, negligible) at random points of the workspace, within the measured
    interpolation bounds above (h = 1 mm, r ≥ 3 cm ⇒ B ≤ 4e-6, ∇B ≤ 9e-5 relative)."""
    field = posed_magnet(magnet, 1e-3)
    rng = np.random.default_rng(4)
    pts = ball_points(rng, 400)
    b, g = mg.field_at(field, pts)
    src = field.magpylib()
    r = np.linalg.norm(pts - field.position[0], axis=1)
    h = 1e-3
    np.testing.assert_array_less(rel_err(b, src.getB(pts)), B_ERR_CONST * (h / r) ** 4)
    g_fd = checks.finite_difference_jacobian(lambda x: src.getB(x), pts, 1e-6)
    np.testing.assert_array_less(rel_err(g, g_fd, (1, 2)), G_ERR_CONST * (h / r) ** 3)


def test_grid_interpolation_converges_at_fourth_order():
    """Halving h (2 → 1 mm) must cut the worst B error by ≈ 2⁴ = 16 (accept > 10: a cubic spline
    is O(h⁴)) and the worst ∇B error by ≈ 8 (accept > 5)."""
    rng = np.random.default_rng(5)
    pts = ball_points(rng, 300)
    worst_b, worst_g = [], []
    for h in (2e-3, 1e-3):
        field = posed_magnet(mg.Cylinder(0.01, 0.01), h)
        src = field.magpylib()
        b, g = mg.field_at(field, pts)
        worst_b.append(rel_err(b, src.getB(pts)).max())
        worst_g.append(rel_err(g, checks.finite_difference_jacobian(lambda x: src.getB(x), pts, 1e-6), (1, 2)).max())
    assert worst_b[0] / worst_b[1] > 10.0
    assert worst_g[0] / worst_g[1] > 5.0


def test_grid_gradient_is_the_exact_derivative_of_the_interpolant():
    """∇B from the kernels vs central differences of the *interpolated* B (δ = 1e-6 m, i.e. 1e-3
    cells: truncation ~1e-6² relative, round-off 1e-16/1e-6 ⇒ 1e-8 of |∇B|·r): the force the
    magnetic term applies is the exact gradient of the energy it evaluates."""
    field = posed_magnet(mg.Cylinder(0.01, 0.01), 2e-3)
    pts = ball_points(np.random.default_rng(6), 200)
    _, g = mg.field_at(field, pts)
    g_fd = checks.finite_difference_jacobian(lambda x: mg.field_at(field, x, gradient=False)[0], pts, 1e-6)
    np.testing.assert_array_less(rel_err(g, g_fd, (1, 2)), 1e-7)


def test_grid_gradient_is_nearly_symmetric_and_traceless():
    """Each component is interpolated separately, so curl-free and divergence-free hold only to
    the interpolation error: |tr ∇B| and |∇B − ∇Bᵀ| ≤ 2·2.5 (h/r)³ |∇B| (each is a sum of
    ∇B errors)."""
    field = posed_magnet(mg.Cylinder(0.01, 0.01), 1e-3)
    pts = ball_points(np.random.default_rng(7), 300)
    _, g = mg.field_at(field, pts)
    r = np.linalg.norm(pts - field.position[0], axis=1)
    bound = 2 * G_ERR_CONST * (1e-3 / r) ** 3 * np.linalg.norm(g, axis=(1, 2))
    np.testing.assert_array_less(np.abs(np.trace(g, axis1=1, axis2=2)), bound)
    np.testing.assert_array_less(np.linalg.norm(g - g.transpose(0, 2, 1), axis=(1, 2)), bound)


def test_grid_magnet_outside_box_is_equivalent_dipole_and_moves_in_place():
    """Outside the grid box the field is the equivalent dipole m = Br V/μ0 along the axis (same
    functions: to round-off); moving the magnet (set) keeps the params array and matches magpylib
    at the new pose; one grid serves per-rod poses (rows hold their own pose)."""
    cyl = mg.Cylinder(0.01, 0.01)
    field = posed_magnet(cyl, 2e-3, rod_count=2)
    far = shell_points(np.random.default_rng(8), 20, 0.5, 1.0)
    b, g = mg.field_at(field, far)
    bd, gd = mg.field_at(field.equivalent_dipole(), far)
    np.testing.assert_allclose(b, bd, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(g, gd, rtol=1e-12, atol=1e-12 * np.abs(gd).max())
    ptr = field.params.ptr
    # rod 1: rotate the magnet about the line to the origin (the workspace stays in the box)
    p0 = field.position[0]
    u = p0 / np.linalg.norm(p0)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    rot = np.eye(3) + math.sin(1.0) * k + (1 - math.cos(1.0)) * k @ k
    rotations = np.stack([field.rotation[0], rot @ field.rotation[0]])
    field.set(rotation=rotations)
    assert field.params.ptr == ptr
    pts = ball_points(np.random.default_rng(9), 100)
    r = np.linalg.norm(pts - p0, axis=1)
    for rod in range(2):
        b, _ = mg.field_at(field, pts, rod, gradient=False)
        np.testing.assert_array_less(rel_err(b, field.magpylib(rod).getB(pts)), B_ERR_CONST * (2e-3 / r) ** 4)
    b0, _ = mg.field_at(field, pts, 0, gradient=False)
    b1, _ = mg.field_at(field, pts, 1, gradient=False)
    assert np.max(rel_err(b0, b1)) > 0.1  # the two rods do see different poses


def test_grid_magnet_rejects_bad_input():
    cyl = mg.Cylinder(0.01, 0.01)
    with pytest.raises(ValueError, match="overlaps the magnet"):
        mg.MagnetField(cyl, [0, 0, 0], bounds=[[-0.02, 0.02]] * 3, spacing=1e-3)
    with pytest.raises(ValueError, match="bounds"):
        mg.MagnetField(cyl, [0, 0, 0], bounds=[[0.03, 0.02]] * 3, spacing=1e-3)
    with pytest.raises(ValueError, match="more than"):
        mg.MagnetField(cyl, [0, 0, 0], bounds=[[0.02, 1.0]] * 3, spacing=1e-4)
    with pytest.raises(ValueError, match="diameter"):
        mg.Cylinder(0.0, 0.01)
    with pytest.raises(ValueError, match="remanence"):
        mg.Cuboid((0.01, 0.01, 0.01), remanence=-1.0)


# -- superposition, rotating field, clearance -------------------------------------------------------
def test_sum_field_superposes_and_follows_its_parts():
    """B and ∇B of SumField(grid magnet, uniform, dipole) equal the sum of the parts' (same
    functions, float64 sums: 1e-13), and part.set() changes the sum in place (parts' params are
    views of the sum's)."""
    rng = np.random.default_rng(10)
    mag = posed_magnet(mg.Cylinder(0.01, 0.01), 2e-3)
    uni = wr.UniformField([1e-3, -2e-3, 0.5e-3])
    dip = mg.DipoleField([0.0, 0.2, 0.1], [0.1, 0.0, 0.0])
    parts_b = lambda x: sum(mg.field_at(p, x)[0] for p in (mag, uni, dip))  # noqa: E731
    parts_g = lambda x: sum(mg.field_at(p, x)[1] for p in (mag, uni, dip))  # noqa: E731
    pts = ball_points(rng, 100)
    ref_b, ref_g = parts_b(pts), parts_g(pts)
    total = mag + uni + dip
    assert isinstance(total, mg.SumField) and total.has_gradient
    b, g = mg.field_at(total, pts)
    np.testing.assert_allclose(b, ref_b, rtol=1e-13, atol=1e-13 * np.abs(ref_b).max())
    np.testing.assert_allclose(g, ref_g, rtol=1e-13, atol=1e-13 * np.abs(ref_g).max())
    ptr = total.params.ptr
    dip.set(position=[0.0, 0.1, 0.0])
    uni.set([0.0, 0.0, 3e-3])
    assert total.params.ptr == ptr
    b, _ = mg.field_at(total, pts, gradient=False)
    np.testing.assert_allclose(b, parts_b(pts), rtol=1e-13, atol=1e-13 * np.abs(ref_b).max())
    assert np.abs(b - ref_b).max() > 1e-3  # it did change
    assert not mg.SumField(wr.UniformField([0, 0, 1e-3]), wr.UniformField([1e-3, 0, 0])).has_gradient


def test_rotating_uniform_field():
    """|B(φ)| is constant, B ⟂ axis, B(0) ∥ projected start, and the rotation is right-handed
    about the axis (B(0) × B(π/2) ∥ +axis); exact up to round-off (1e-15)."""
    axis = np.array([0.3, 0.0, 1.0])
    rot = mg.RotatingFieldSchedule(0.02, axis=axis, start=[1.0, 0.0, 0.0])
    phis = np.linspace(0.0, 2 * math.pi, 13)
    v = mg.rotating_field_vectors(0.02, phis, axis, [1.0, 0.0, 0.0])
    a = axis / np.linalg.norm(axis)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.02, rtol=1e-15)
    np.testing.assert_allclose(v @ a, 0.0, atol=1e-16)
    np.testing.assert_allclose(np.cross(v[0], v[3]) / 0.02**2, a, atol=1e-15)
    rot.set_angle(phis[4])
    np.testing.assert_allclose(rot.field.values[0], v[4], rtol=1e-15)
    with pytest.raises(ValueError, match="parallel"):
        mg.rotating_field_vectors(0.01, [0.0], axis=[0, 0, 1], start=[0, 0, 2])


def test_clearance_check_refuses_rods_reaching_the_magnet():
    """A dipole within the rod's reach (length L from its base) or a magnet whose box comes within
    L of the base is refused; a distant one passes."""
    L = 0.0246
    with pytest.raises(ValueError, match="reach"):
        mg.check_clearance(mg.DipoleField([0, 0, 1.0], [0.02, 0.0, 0.0]), [0, 0, 0], L)
    mg.check_clearance(mg.DipoleField([0, 0, 1.0], [0.03, 0.0, 0.0]), [0, 0, 0], L)
    cyl = mg.Cylinder(0.05, 0.05)
    pos = np.array([L, -0.045, 0.0])
    field = mg.MagnetField(cyl, pos, axis=[0, -1, 0], bounds=[[0.1, 0.2]] * 3, spacing=0.02)  # grid irrelevant here
    with pytest.raises(ValueError, match="reach"):
        mg.check_clearance(field, [0, 0, 0], L)
    field.set(position=[L, -0.08, 0.0])
    mg.check_clearance(field, [0, 0, 0], L)


# -- command line --------------------------------------------------------------------------------
def _magnet_args(argv):
    from scenes.common import add_rod_arguments, create_parser
    from scenes.magnet_cli import add_magnet_arguments

    parser = create_parser("test")
    add_rod_arguments(parser)
    add_magnet_arguments(parser)
    return parser.parse_args(argv)


def test_magnet_cli_builds_the_described_field():
    """--magnet-* flags give None (no flags), a DipoleField or a gridded cylinder/cuboid posed as
    asked (B matches magpylib at the rest tip to the interpolation bound); --torque-only selects
    the lagged torque-only term."""
    from scenes.magnet_cli import magnet_field_from_args, magnet_terms

    assert magnet_field_from_args(_magnet_args([])) is None
    dip = magnet_field_from_args(_magnet_args(["--magnet-position", "0.0246", "-0.08", "0",
                                               "--magnet-moment", "0", "-113", "0"]))
    assert isinstance(dip, mg.DipoleField)
    np.testing.assert_allclose(dip.moment[0], [0.0, -113.0, 0.0])
    for extra in (["--magnet-size", "0.05", "0.05"], ["--magnet-shape", "cuboid", "--magnet-size", "0.04", "0.04", "0.03"]):
        args = _magnet_args(["--magnet-position", "0.0246", "-0.08", "0", "--magnet-remanence", "1.45",
                             "--magnet-axis", "0", "-1", "0", "--torque-only"] + extra)
        field = magnet_field_from_args(args)
        assert isinstance(field, mg.MagnetField)
        np.testing.assert_allclose(field.rotation[0][:, 2], [0.0, -1.0, 0.0], atol=1e-15)
        tip = np.array([[0.0246, 0.0, 0.0]])
        b, _ = mg.field_at(field, tip, gradient=False)
        r = 0.08
        ref = field.magpylib().getB(tip).reshape(1, 3)
        assert rel_err(b, ref)[0] < B_ERR_CONST * (field.spacing[0] / r) ** 4
    model = wr.RodBuilder()
    model.add_rod(length=0.0246, segments=4, section=wr.CircularSection(4e-4), youngs_modulus=9e5,
                  magnetization=(0, 0, 1e5))
    model = model.finalize()
    terms = magnet_terms(model, model.control(field), args)
    assert any(isinstance(t, MagneticTorqueTerm) for t in terms)


@pytest.mark.parametrize("argv, message", [
    (["--magnet-position", "0.1", "0", "0", "--magnet-moment", "0", "0", "0"], "nonzero"),
    (["--magnet-moment", "0", "1", "0"], "required"),
    (["--magnet-position", "0.1", "0", "0"], "needs --magnet-moment"),
    (["--magnet-position", "0.1", "0", "0", "--magnet-remanence", "-1", "--magnet-size", "0.05", "0.05"], "> 0 T"),
    (["--magnet-position", "0.1", "0", "0", "--magnet-remanence", "1.4", "--magnet-size", "0.05"], "diameter height"),
    (["--magnet-position", "0.1", "0", "0", "--magnet-remanence", "1.4", "--magnet-size", "0.05", "0"], "> 0 m"),
    (["--magnet-position", "0.1", "0", "0", "--magnet-remanence", "1.4", "--magnet-shape", "cuboid",
      "--magnet-size", "0.05", "0.05"], "a b c"),
    (["--magnet-position", "0.02", "0", "0", "--magnet-moment", "0", "1", "0"], "reach"),
    (["--magnet-position", "0.0246", "-0.04", "0", "--magnet-remanence", "1.4", "--magnet-size", "0.05", "0.05"],
     "reach"),
    (["--magnet-position", "0.1", "0", "0", "--magnet-moment", "0", "1", "0", "--magnet-axis", "1", "0", "0"],
     "finite magnets"),
])
def test_magnet_cli_rejects_bad_input(argv, message):
    """Each bad input raises ValueError naming the parameter and the valid range (the scenes turn it into exit code 2)."""
    from scenes.magnet_cli import magnet_field_from_args

    with pytest.raises(ValueError, match=message):
        magnet_field_from_args(_magnet_args(argv))

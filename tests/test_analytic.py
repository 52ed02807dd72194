"""Tests of :mod:`analytic`, the closed-form hard-magnetic elastica (Wang et al., Secs. 2.3-4).

Every test names its reference and why its tolerance is what it is.  References are
independent of the closed form: ``scipy.integrate.solve_bvp`` collocation of eq. 33,
a shooting solution with ``solve_ivp`` (DOP853, rtol 1e-12) written out below,
adaptive quadrature of the paper's integrals (eqs. 39, 45), classical Euler-elastica
results for ``phi = pi`` and asymptotic expansions derived in the docstrings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

import analytic as an

PHI_GRID_DEG = [30.0, 60.0, 90.0, 120.0, 150.0, 179.0, 180.0]
LOAD_GRID = [0.5, 2.0, 5.0, 10.0, 30.0, 100.0]


# ----------------------------------------------------------------------------- references


def shooting_reference(phi: float, load: float, rtol: float = 1e-12):
    """Tip misalignment ``alpha_L = phi - theta_L`` and tip position by shooting from the tip.

    With ``alpha = phi - theta`` and ``tau = sqrt(LAMBDA) (1 - s)``, eq. 33 becomes
    ``alpha_tt = sin(alpha)`` with ``alpha(0) = alpha_L``, ``alpha_t(0) = 0`` (free end).
    ``alpha_L`` is found (brentq in log alpha_L) so that ``alpha`` first reaches ``phi`` at
    ``tau = sqrt(LAMBDA)`` (the clamp).  Integrating from the tip keeps the relative
    precision of ``alpha_L`` even when it is ~1e-43 (LAMBDA = 1e4), where shooting from the
    clamp would be hopeless (growth ~exp(sqrt(LAMBDA))).  Positions are
    ``x = int_0^1 cos(theta) ds`` etc., integrated as extra states.
    """
    root = math.sqrt(load)

    def rhs(t, u):
        a = u[0]
        return [u[1], math.sin(a), math.cos(phi - a), math.sin(phi - a)]

    def reach(t, u):
        return u[0] - phi

    reach.terminal = True
    reach.direction = 1

    def atol(al):
        return [al * 1e-14, al * 1e-14, 1e-15, 1e-15]

    def tau_star(log_al):
        al = math.exp(log_al)
        sol = solve_ivp(rhs, (0.0, 1000.0), [al, 0.0, 0.0, 0.0], method="DOP853", rtol=rtol, atol=atol(al), events=reach)
        return sol.t_events[0][0] - root

    hi = math.log(phi * (1.0 - 1e-12)) if phi < math.pi else math.log(math.pi * (1.0 - 1e-9))
    al = math.exp(brentq(tau_star, math.log(1e-100), hi, xtol=1e-14, rtol=1e-15))
    sol = solve_ivp(rhs, (0.0, root), [al, 0.0, 0.0, 0.0], method="DOP853", rtol=rtol, atol=atol(al))
    return al, sol.y[2, -1] / root, sol.y[3, -1] / root


def quadrature_reference(phi: float, theta_l: float):
    """``Phi``, ``X/Phi``, ``Y/Phi`` from eqs. 39 and 45 by QUADPACK with the ``(theta_L - theta)^-1/2`` weight.

    ``cos(phi - theta_L) - cos(phi - theta) = 2 sin((phi - theta_L + phi - theta)/2) sin((theta_L - theta)/2)``,
    so the integrand is ``w(theta) (theta_L - theta)^-1/2`` with a smooth ``w``.
    """

    def smooth(th, f):
        d = theta_l - th
        ratio = 1.0 if d == 0.0 else (0.5 * d) / math.sin(0.5 * d)
        # sin((alpha_L + phi - theta)/2) = sin((pi - phi) + (theta_L + theta)/2): exact near phi = pi
        return f(th) * math.sqrt(ratio / math.sin((math.pi - phi) + 0.5 * (theta_l + th)))

    opts = dict(weight="alg", wvar=(0.0, -0.5), epsabs=1e-15, epsrel=1e-13, limit=200)
    big = quad(lambda th: smooth(th, lambda t: 1.0), 0.0, theta_l, **opts)[0]
    x = quad(lambda th: smooth(th, math.cos), 0.0, theta_l, **opts)[0]
    y = quad(lambda th: smooth(th, math.sin), 0.0, theta_l, **opts)[0]
    return big, x / big, y / big


# ------------------------------------------------------------------------- ODE agreement


@pytest.mark.parametrize("phi_deg", PHI_GRID_DEG)
def test_against_solve_bvp_grid(phi_deg):
    """theta_L and tip position vs ``solve_bvp`` collocation of eq. 33 (tol 1e-9) on the 7 x 6 grid.

    Tolerance 1e-8 absolute (the brief).  The collocation at tol 1e-9 (relative residual)
    is itself accurate to ~1e-12 here, so the bound has margin; the closed form is ~1e-15.
    """
    phi = math.radians(phi_deg)
    for load in LOAD_GRID:
        ref = an.solve_bvp_reference(phi, load, tol=1e-9)
        assert ref.status == 0, (phi_deg, load, ref.message)
        x, y = an.tip_position(phi, load)
        np.testing.assert_allclose(an.tip_angle(phi, load), ref.tip_angle, rtol=0, atol=1e-8, err_msg=f"{phi_deg} {load}")
        np.testing.assert_allclose([x, y], ref.tip_position, rtol=0, atol=1e-8, err_msg=f"{phi_deg} {load}")


@pytest.mark.parametrize("phi_deg,load", [(30.0, 5.0), (90.0, 0.5), (150.0, 100.0), (179.0, 30.0), (180.0, 5.0)])
def test_against_shooting(phi_deg, load):
    """theta_L and tip position vs shooting with ``solve_ivp`` (DOP853, rtol 1e-12).

    Tolerance 1e-8 absolute (the brief); the shooting result is good to ~1e-13.
    """
    phi = math.radians(phi_deg)
    al, xs, ys = shooting_reference(phi, load)
    np.testing.assert_allclose(an.tip_angle(phi, load), phi - al, rtol=0, atol=1e-8)
    np.testing.assert_allclose(an.tip_position(phi, load), (xs, ys), rtol=0, atol=1e-8)


@pytest.mark.parametrize("phi_deg", [30.0, 90.0, 179.0, 180.0])
def test_large_load_against_shooting(phi_deg):
    """LAMBDA = 1e4: ``phi - theta_L ~ 1e-43`` and the tip vs shooting from the tip.

    ``tip_misalignment`` must keep relative precision far below ``eps * phi``: relative
    tolerance 1e-9 (shooting's rtol 1e-12 over a tau-length of ~100 gives ~1e-11).
    Tip position to 1e-10 absolute (both are ~1e-14 here).
    """
    phi, load = math.radians(phi_deg), 1e4
    al, xs, ys = shooting_reference(phi, load)
    np.testing.assert_allclose(an.tip_misalignment(phi, load), al, rtol=1e-9, atol=0)
    np.testing.assert_allclose(an.tip_position(phi, load), (xs, ys), rtol=0, atol=1e-10)


@pytest.mark.parametrize("phi_deg", [5.0, 30.0, 90.0, 150.0, 179.0, 179.999, 180.0])
@pytest.mark.parametrize("frac", [1e-6, 0.01, 0.3, 0.7, 0.95, 0.999])
def test_integrals_against_quadrature(phi_deg, frac):
    """Carlson-form ``Phi`` (eq. 39) and ``X/Phi, Y/Phi`` (eqs. 45-46) vs direct QUADPACK quadrature.

    Checks the modulus < 1 rewriting of the paper's integrals, including phi near pi and
    theta_L near phi.  Relative 1e-11 on Phi, absolute 1e-12 on the tip (quadrature
    tolerance 1e-14; the closed form agrees to ~1e-15).
    """
    phi = math.radians(phi_deg)
    theta_l = frac * phi
    big, xq, yq = quadrature_reference(phi, theta_l)
    np.testing.assert_allclose(an.phi_integral(phi, theta_l), big, rtol=1e-11)
    np.testing.assert_allclose(an.tip_position_from_angle(phi, theta_l), (xq, yq), rtol=0, atol=1e-12)
    np.testing.assert_allclose(an.load_for_tip_angle(phi, theta_l), 0.5 * big**2, rtol=1e-11)


@pytest.mark.parametrize("theta_deg", [1.0, 30.0, 90.0, 150.0, 179.0])
def test_antiparallel_euler_elastica(theta_deg):
    """phi = pi against the classical Euler elastica with complete integrals (eqs. 56-57).

    With ``k = sin(theta_L/2)``: ``LAMBDA = K(k)^2``, ``delta_x/L = 2E(k)/K(k) - 1``,
    ``delta_y/L = 2k/K(k)`` (eq. 57 rewritten with a modulus < 1; ``scipy.special.ellipk``/
    ``ellipe`` take m = k^2).  Relative 1e-12 on the load, absolute 1e-12 on the tip.
    """
    th = math.radians(theta_deg)
    m = math.sin(0.5 * th) ** 2
    kk, ee = ellipk(m), ellipe(m)
    np.testing.assert_allclose(an.load_for_tip_angle(math.pi, th), kk**2, rtol=1e-12)
    np.testing.assert_allclose(an.tip_angle(math.pi, kk**2), th, rtol=1e-11)
    np.testing.assert_allclose(an.tip_position_from_angle(math.pi, th), (2 * ee / kk - 1, 2 * math.sqrt(m) / kk), atol=1e-12)


# ---------------------------------------------------------------------------- asymptotics


@pytest.mark.parametrize("phi_deg", [30.0, 90.0, 150.0, 179.0])
def test_small_load_limit(phi_deg):
    """Small loads: ``theta_L = (L/2) sin(phi) - (5/24) L^2 sin(phi) cos(phi) + O(L^3)``.

    From the regular expansion of eq. 33, theta = L theta_1 + L^2 theta_2 with
    ``theta_1 = sin(phi)(s - s^2/2)``, ``theta_2'' = theta_1 cos(phi)``.  The O(L^3)
    remainder has coefficient |c| <= 0.046 on these angles; tolerance ``0.1 L^3``.  The tip
    deflection is the linear cantilever ``delta_y/L = L sin(phi)/3`` with an ``O(L^2)``
    remainder (|c| <= 0.06 here), tolerance ``0.1 L^2``.
    """
    phi = math.radians(phi_deg)
    for load in (1e-3, 1e-2, 1e-1):
        expected = 0.5 * load * math.sin(phi) - (5.0 / 24.0) * load**2 * math.sin(phi) * math.cos(phi)
        assert abs(an.tip_angle(phi, load) - expected) <= 0.1 * load**3
        _, dy = an.tip_position(phi, load)
        assert abs(dy - load * math.sin(phi) / 3.0) <= 0.1 * load**2
    assert an.tip_angle(phi, 0.0) == 0.0
    assert an.tip_position(phi, 0.0) == (1.0, 0.0)


@pytest.mark.parametrize("phi_deg", [30.0, 90.0, 150.0, 179.0, 180.0])
def test_large_load_limit(phi_deg):
    """Large loads: ``phi - theta_L -> 8 tan(phi/4) exp(-sqrt(LAMBDA))``, monotone approach.

    Derivation: near alignment ``alpha = phi - theta`` obeys ``alpha'' = LAMBDA sin(alpha)``;
    away from the tip ``tan(alpha/4) = tan(phi/4) exp(-sqrt(LAMBDA) s)`` and near the tip
    ``alpha = alpha_L cosh(sqrt(LAMBDA)(1 - s))``; matching gives the asymptote, with a
    relative error ``O(alpha_L^2)`` (tolerance ``alpha_L^2 + 1e-12``; 1e-12 covers the
    root-finding in log(alpha_L)).  The same boundary layer gives the tip
    ``along = 1 - 4 sin^2(phi/4)/sqrt(LAMBDA)``, ``perp = -2 sin(phi/2)/sqrt(LAMBDA)`` in the
    field frame, up to ``O(alpha_L)``: checked to 1e-12 for LAMBDA >= 1e3.
    """
    phi = math.radians(phi_deg)
    loads = np.geomspace(3.0, 1e4, 60)
    theta = an.tip_angle(phi, loads)
    gap = an.tip_misalignment(phi, loads)
    assert np.all(np.diff(theta) >= 0.0) and np.all(np.diff(gap) < 0.0)
    assert np.all(theta < phi + 1e-15) and gap[-1] < 1e-40
    for load in (100.0, 1e3, 1e4):
        al = an.tip_misalignment(phi, load)
        asym = 8.0 * math.tan(0.25 * phi) * math.exp(-math.sqrt(load))
        assert abs(al / asym - 1.0) <= al**2 + 1e-12
    for load in (1e3, 1e4, 1e6):
        root = math.sqrt(load)
        along, perp = 1.0 - 4.0 * math.sin(0.25 * phi) ** 2 / root, -2.0 * math.sin(0.5 * phi) / root
        expected = (along * math.cos(phi) - perp * math.sin(phi), along * math.sin(phi) + perp * math.cos(phi))
        np.testing.assert_allclose(an.tip_position(phi, load), expected, rtol=0, atol=1e-12)


def test_antiparallel_buckling():
    """phi = pi: straight (theta_L = 0) up to LAMBDA_cr = pi^2/4 (eq. 58), buckled just above.

    Post-buckling of the Euler elastica: ``LAMBDA/LAMBDA_cr = (2K(k)/pi)^2``, ``k = sin(theta_L/2)``;
    expanding K gives ``theta_L = 2 sqrt(2 eps) (1 - 17 eps/48 + O(eps^2))`` for
    ``LAMBDA = LAMBDA_cr (1 + eps)``.  At eps = 1e-3 the leading term must hold to relative
    ``eps`` and the two-term form to relative ``0.5 eps^2`` (observed coefficient 0.204).
    """
    cr = an.critical_load()
    assert cr == pytest.approx(math.pi**2 / 4.0, rel=1e-15)
    for load in (0.0, 0.5, 2.0, 0.999 * cr, cr):
        assert an.tip_angle(math.pi, load) == 0.0
        assert an.tip_position(math.pi, load) == (1.0, 0.0)
    for eps in (1e-4, 1e-3, 1e-2):
        th = an.tip_angle(math.pi, cr * (1.0 + eps))
        lead = 2.0 * math.sqrt(2.0 * eps)
        assert th > 0.0
        assert abs(th / lead - 1.0) <= eps
        assert abs(th / (lead * (1.0 - 17.0 * eps / 48.0)) - 1.0) <= 0.5 * eps**2
    # slightly off antiparallel the bifurcation is imperfect: theta_L > 0 but small below LAMBDA_cr
    assert 0.0 < an.tip_angle(math.pi - 1e-6, 0.5 * cr) < 1e-5


# -------------------------------------------------------------------------- paper numbers


def test_paper_critical_field_rectangular():
    """Eq. 59: ``MB_cr/G = pi^2 C^2/(16 L^2) ~= 0.00147`` for L/C = 20.5 (Sec. 3.3, Fig. 8), and
    the paper's 3.9 mT with M = 114 kA/m.

    Arithmetic (done by hand, checked here): eq. 58 with E = 3G and I/A = C^2/12 gives
    MB_cr/G = (pi^2/4)(3)(C^2/12)/L^2 = pi^2/(16 (L/C)^2) = 9.8696/6724 = 0.0014678; with
    G = 303 kPa, B_cr = 0.0014678 * 303e3 / M. The paper prints M = 144 kA/m (Sec. 3.1), which
    gives 3.09 mT, yet prints 3.9 mT: the 144 is a typo. Zhao et al. (JMPS 2019), whose samples
    the paper uses, print |Br| = 0.143 T, i.e. M = Br/mu0 = 113.8 kA/m ~ 114 kA/m, and
    0.0014678 * 303e3 / 114e3 = 3.901 mT. Asserted to 0.01 mT (the paper's 2 digits are 3.9;
    the closed form is exact to round-off): a wrong factor in eq. 59 (E = 2(1+nu)G with another
    nu, C^2/12 vs C^2/3) or the 144e3 typo back in the presets moves B_cr by >= 0.8 mT.
    """
    from warp_rods.rod.presets import DEFAULT_MAGNETIZATION

    mbg = an.critical_mb_over_g_rectangular(20.5)
    assert round(mbg, 5) == 0.00147
    np.testing.assert_allclose(mbg, math.pi**2 / (16 * 20.5**2), rtol=1e-15)
    g, m = 303e3, 0.143 / (4e-7 * math.pi)  # Zhao et al. 2019: M = Br / mu0
    assert abs(m - 114e3) < 0.5e3 and DEFAULT_MAGNETIZATION == 114e3
    c, w = 1e-3, 5e-3  # any W x C section with L = 20.5 C
    for m_used in (m, DEFAULT_MAGNETIZATION):
        b_cr = an.critical_field(m_used, 3 * g, w * c**3 / 12, w * c, 20.5 * c)
        np.testing.assert_allclose(b_cr, mbg * g / m_used, rtol=1e-13)
        assert abs(b_cr * 1e3 - 3.90) < 0.01  # mT, the paper's Sec. 3.3 figure
    # the misprinted 144 kA/m cannot give the printed figure
    assert abs(an.critical_field(144e3, 3 * g, w * c**3 / 12, w * c, 20.5 * c) * 1e3 - 3.09) < 0.01
    # the SI critical field is the eq. 58 load
    np.testing.assert_allclose(an.load_parameter(m_used, b_cr, w * c, 3 * g, w * c**3 / 12, 20.5 * c),
                               an.critical_load(), rtol=1e-13)


def test_paper_uniaxial_stretch():
    """Eq. 55 at MB/G = 0.02 gives lambda = 1.0067 (Sec. 3.2), to the 4 decimals printed.

    Also the residual of ``lambda - 1/lambda^2 = MB/G`` to 1e-14 for a few values.
    """
    assert round(an.uniaxial_stretch(0.02), 4) == 1.0067
    for c in (-0.5, 0.0, 0.02, 3.0):
        lam = an.uniaxial_stretch(c)
        assert abs(lam - 1.0 / lam**2 - c) <= 1e-14 * max(1.0, abs(c))
    np.testing.assert_allclose(an.uniaxial_stretch([0.0, 0.02]), [1.0, an.uniaxial_stretch(0.02)], rtol=0, atol=0)


def test_paper_fig9_fields():
    """Fig. 9a: theta_L = 60, 120 deg at (MB/G)(L/D)^2 = 0.53, 0.87 (circular, E = 3G, phi = 180 deg).

    ``LAMBDA = (16/3)(MB/G)(L/D)^2``.  The paper quotes 2 significant digits: the fields
    computed for exactly 60 and 120 deg (0.5328, 0.8720) must round to them.  The third
    value, 6.00 "for theta_L = 180 deg", can only be approximate (180 deg needs an
    infinite field); it gives 178.4 deg, asserted within 2 deg.  (The caption writes
    (MB/G)/(L/D)^2; the text's product is the dimensionally consistent form used here.)
    """
    def field(theta_deg):
        return an.mb_over_g_from_load(an.load_for_tip_angle(math.pi, math.radians(theta_deg)), 1.0, "circular")

    assert round(field(60.0), 2) == 0.53
    assert round(field(120.0), 2) == 0.87
    th6 = math.degrees(an.tip_angle(math.pi, an.load_from_mb_over_g(6.0, 1.0, "circular")))
    assert 178.0 < th6 < 180.0


def test_paper_fig10_targets():
    """Fig. 10 / Sec. 4.2 targets on the slope -1 line, circular section, E = 3G.

    Reproduced: Q3 = (-0.6, 0.6) on the upper envelope of the workspace capped at
    (MB/G)(L/D)^2 = 12.71: the envelope meets the line at (-0.602, 0.602) (phi = 151.0 deg).
    Q1 at phi = 180 deg, field 2.96: the tip is at (-0.492, 0.502), i.e. (-0.5, 0.5) to the
    1 digit printed (on the line itself the phi = pi trajectory needs 3.02, at (-0.497, 0.497)).

    NOT reproduced: Q2 = (-0.55, 0.55) "at phi = 165 deg with 4.71".  phi = 165 deg with
    4.71 puts the tip at (-0.528, 0.551): only delta_y matches (the paper apparently read
    Fig. 10b at delta_y = 0.55).  The exact inverse of (-0.55, 0.55) is phi = 162.76 deg,
    field 5.586; asserted here as computed, not tuned to the paper.
    """
    circ = lambda lam: an.mb_over_g_from_load(lam, 1.0, "circular")  # noqa: E731
    load = lambda f: an.load_from_mb_over_g(f, 1.0, "circular")  # noqa: E731
    x1, y1 = an.tip_position(math.pi, load(2.96))
    assert round(x1, 1) == -0.5 and round(y1, 1) == 0.5
    x2, y2 = an.tip_position(math.radians(165.0), load(4.71))
    assert round(y2, 2) == 0.55 and round(x2, 2) == -0.53
    (phi2, lam2), = an.inverse((-0.55, 0.55))
    assert math.degrees(phi2) == pytest.approx(162.76, abs=0.01)
    assert circ(lam2) == pytest.approx(5.586, abs=1e-3)
    cap = load(12.71)
    phi3 = brentq(lambda p: math.atan2(*an.tip_position(p, cap)[::-1]) - 0.75 * math.pi, 2.0, math.pi, xtol=1e-14)
    x3, y3 = an.tip_position(phi3, cap)
    assert round(x3, 2) == -0.60 and round(y3, 2) == 0.60
    assert math.degrees(phi3) == pytest.approx(151.0, abs=0.1)


# ------------------------------------------------------------------------- API behaviour


@pytest.mark.parametrize("bad", [0.0, -0.1, math.pi + 1e-9, 4.0, math.nan, math.inf])
def test_bad_phi_raises(bad):
    """phi outside (0, pi] (or non-finite) is rejected with the name, value and range."""
    with pytest.raises(ValueError, match=r"phi.*0 < phi <= pi"):
        an.tip_angle(bad, 1.0)
    with pytest.raises(ValueError, match="phi"):
        an.tip_position(bad, 1.0)
    with pytest.raises(ValueError, match="phi"):
        an.centerline(bad, 1.0)
    with pytest.raises(ValueError, match="phi"):
        an.solve_bvp_reference(bad, 1.0)
    with pytest.raises(ValueError, match="phi"):
        an.tip_angle([1.0, bad], 1.0)


@pytest.mark.parametrize("bad", [-1.0, -1e-300, math.nan, math.inf])
def test_bad_load_raises(bad):
    """Negative or non-finite LAMBDA is rejected with the parameter name and value."""
    with pytest.raises(ValueError, match=r"load must be finite and >= 0; got load="):
        an.tip_angle(1.0, bad)
    with pytest.raises(ValueError, match="load"):
        an.tip_position(1.0, [1.0, bad])
    with pytest.raises(ValueError, match="load"):
        an.tip_misalignment(1.0, bad)


def test_bad_other_inputs_raise():
    """Other validated parameters name themselves in the message."""
    with pytest.raises(ValueError, match="youngs_modulus"):
        an.load_parameter(1e5, 0.01, 1e-6, 0.0, 1e-12, 0.02)
    with pytest.raises(ValueError, match="field"):
        an.load_parameter(1e5, -0.01, 1e-6, 1e6, 1e-12, 0.02)
    with pytest.raises(ValueError, match="length_over_thickness"):
        an.critical_mb_over_g_rectangular(-3.0)
    with pytest.raises(ValueError, match="section"):
        an.load_from_mb_over_g(0.1, 20.0, "square")
    with pytest.raises(ValueError, match="theta_l"):
        an.load_for_tip_angle(1.0, 1.5)
    with pytest.raises(ValueError, match="num_points"):
        an.centerline(1.0, 1.0, num_points=1)
    with pytest.raises(ValueError, match="mb_over_g"):
        an.uniaxial_stretch(math.nan)
    with pytest.raises(ValueError, match="max_load"):
        an.workspace_boundary(max_load=-1.0)
    with pytest.raises(ValueError, match="target_xy"):
        an.inverse((0.1, 0.2, 0.3))


def test_vectorised_matches_scalar():
    """Array inputs broadcast and give exactly the scalar results (element-wise loop)."""
    phi = np.radians([[30.0], [90.0], [180.0]])
    loads = np.array([0.0, 1.0, 3.0, 50.0])
    th = an.tip_angle(phi, loads)
    x, y = an.tip_position(phi, loads)
    assert th.shape == x.shape == y.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            assert th[i, j] == an.tip_angle(float(phi[i, 0]), float(loads[j]))
            assert (x[i, j], y[i, j]) == an.tip_position(float(phi[i, 0]), float(loads[j]))
    assert isinstance(an.tip_angle(1.0, 1.0), float)


def test_unit_conversions():
    """Eq. 41/51 load conversions for rectangular (A/I = 12/C^2) and circular (A/I = 16/D^2) sections, E = 3G.

    Checked against :func:`load_parameter` with the explicit geometry; exact to rounding (1e-14).
    """
    g, m, b = 303e3, 144e3, 0.01
    c, w, ell = 1e-3, 5e-3, 20.5e-3
    rect = an.load_parameter(m, b, w * c, 3 * g, w * c**3 / 12, ell)
    np.testing.assert_allclose(an.load_from_mb_over_g(m * b / g, ell / c), rect, rtol=1e-14)
    np.testing.assert_allclose(rect, 4 * (m * b / g) * (ell / c) ** 2, rtol=1e-14)
    d = 0.8e-3
    circ = an.load_parameter(m, b, math.pi * d**2 / 4, 3 * g, math.pi * d**4 / 64, ell)
    np.testing.assert_allclose(an.load_from_mb_over_g(m * b / g, ell / d, "circular"), circ, rtol=1e-14)
    np.testing.assert_allclose(an.mb_over_g_from_load(circ, ell / d, "circular"), m * b / g, rtol=1e-14)
    # eq. 51 and eq. 59 are the same statement at the critical load
    np.testing.assert_allclose(an.load_from_mb_over_g(an.critical_mb_over_g_rectangular(20.5), 20.5), an.critical_load(), rtol=1e-14)


@pytest.mark.parametrize("phi_deg,load", [(60.0, 2.0), (120.0, 10.0), (180.0, 5.0), (179.0, 30.0)])
def test_centerline_against_solve_bvp(phi_deg, load):
    """``centerline`` theta(s), x(s), y(s) vs the ``solve_bvp`` solution (tol 1e-9) interpolated at the same s.

    Tolerance 1e-8 absolute (collocation accuracy ~1e-11 plus its cubic interpolant);
    end points exact: theta(0) = 0, xy(0) = 0, theta(1) = theta_L, xy(1) = tip_position.
    """
    phi = math.radians(phi_deg)
    xy, theta = an.centerline(phi, load, num_points=101)
    s = np.linspace(0.0, 1.0, 101)
    ref = an.solve_bvp_reference(phi, load, tol=1e-9)
    th_ref, _, x_ref, y_ref = ref.solution.sol(s)
    np.testing.assert_allclose(theta, th_ref, rtol=0, atol=1e-8)
    np.testing.assert_allclose(xy, np.column_stack([x_ref, y_ref]), rtol=0, atol=1e-8)
    assert theta[0] == 0.0 and np.all(xy[0] == 0.0)
    assert theta[-1] == an.tip_angle(phi, load)
    np.testing.assert_allclose(xy[-1], an.tip_position(phi, load), rtol=0, atol=1e-15)
    assert np.all(np.diff(theta) >= 0.0)


def test_centerline_large_load_and_straight():
    """Straight rod at zero load / below buckling; at LAMBDA = 1e6 the boundary-layer form ends at the tip."""
    xy, theta = an.centerline(math.pi, 1.0, num_points=5)
    np.testing.assert_allclose(xy, np.column_stack([np.linspace(0, 1, 5), np.zeros(5)]), atol=0)
    assert np.all(theta == 0.0)
    xy, theta = an.centerline(1.0, 1e6, num_points=51)
    np.testing.assert_allclose(xy[-1], an.tip_position(1.0, 1e6), rtol=0, atol=1e-14)
    assert theta[0] == 0.0 and abs(theta[-1] - 1.0) < 1e-15


def test_solve_bvp_reference_branch():
    """The reference lands on the theta_L > 0 branch: buckled above LAMBDA_cr at phi = pi, straight below.

    Compared with the closed form to 1e-8 (the brief's bound; observed ~1e-12).
    """
    ref = an.solve_bvp_reference(math.pi, 1.05 * an.critical_load())
    assert ref.success and ref.tip_angle > 0.1
    np.testing.assert_allclose(ref.tip_angle, an.tip_angle(math.pi, 1.05 * an.critical_load()), atol=1e-8)
    ref = an.solve_bvp_reference(math.pi, 2.0)
    assert ref.success and abs(ref.tip_angle) < 1e-12
    ref = an.solve_bvp_reference(math.radians(150.0), 50.0)
    assert ref.success and 0.0 < ref.tip_angle < math.radians(150.0)
    np.testing.assert_allclose(ref.tip_position, an.tip_position(math.radians(150.0), 50.0), atol=1e-8)


# ------------------------------------------------------------------ workspace and inverse

ROUND_TRIP_TARGETS = [
    (-0.5, 0.5),
    (-0.55, 0.55),
    (-0.6, 0.6),
    (0.99, 0.13),
    (0.95, 0.29),
    (0.2, 0.9),
    (-0.3, 0.7),
    (-0.85, 0.45),
    (0.05, 0.995),
    (0.5, 0.85),
]


@pytest.mark.parametrize("target", ROUND_TRIP_TARGETS)
def test_inverse_round_trip(target):
    """Every (phi, LAMBDA) returned by ``inverse`` puts the tip on the target to 1e-8 (the brief; observed ~1e-15).

    Targets span the workspace, incl. near (1, 0) (small loads) and near the unit
    circle (LAMBDA ~ 1e5 and beyond, the boundary-layer regime).
    """
    sols = an.inverse(target)
    assert sols
    for phi, load in sols:
        assert 0.0 < phi <= math.pi and load >= 0.0
        np.testing.assert_allclose(an.tip_position(phi, load), target, rtol=0, atol=1e-8)


@pytest.mark.parametrize("phi_deg,load", [(20.0, 0.3), (60.0, 0.5), (100.0, 2.0), (150.0, 8.0), (180.0, 3.0), (120.0, 400.0)])
def test_inverse_recovers_generator(phi_deg, load):
    """Targets made by ``tip_position(phi, LAMBDA)`` give back exactly that pair, and only it.

    The map (phi, LAMBDA) -> tip has a Jacobian of one sign over the workspace (checked by
    central differences while developing), so the solution is unique.  Tolerances: phi to
    1e-9 rad, LAMBDA to relative 1e-7 (the tip is insensitive to LAMBDA at large loads:
    d|tip|/dLAMBDA ~ LAMBDA^-3/2), tip to 1e-8.  A cap just below LAMBDA makes it unreachable.
    """
    phi = math.radians(phi_deg)
    target = an.tip_position(phi, load)
    (p, lam), = an.inverse(target)
    np.testing.assert_allclose(p, phi, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lam, load, rtol=1e-7)
    assert an.inverse(target, max_load=1.001 * load) == [(p, lam)]
    with pytest.raises(ValueError, match=r"target \(.*\) is outside the workspace for max_load"):
        an.inverse(target, max_load=0.999 * load)


@pytest.mark.parametrize("target", [(0.0, 0.1), (0.5, -0.1), (1.2, 0.1), (-0.9, 0.05), (0.0, 0.0), (-0.7, 0.72), (0.9, 0.3)])
def test_inverse_unreachable(target):
    """Targets below the phi = pi trajectory, below the x axis or outside the unit circle raise, naming the target."""
    with pytest.raises(ValueError, match=r"target \(.*\) is outside the workspace"):
        an.inverse(target)


def test_inverse_capped_q3():
    """With the cap (MB/G)(L/D)^2 <= 12.71 the point (-0.62, 0.62) lies beyond the upper envelope (at 0.602)."""
    cap = an.load_from_mb_over_g(12.71, 1.0, "circular")
    with pytest.raises(ValueError, match="max_load"):
        an.inverse((-0.62, 0.62), max_load=cap)
    assert an.inverse((-0.6, 0.6), max_load=cap)


def _distance_to_polygon(poly: np.ndarray, p: np.ndarray) -> float:
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))


@pytest.mark.parametrize("cap", [None, 67.8, 2.0])
def test_workspace_polygon_matches_inverse(cap):
    """The boundary polygon (Fig. 9b) agrees with ``inverse`` on random points away from the boundary.

    Points within 0.01 of a boundary edge are skipped (polygon resolution).  Also:
    trajectories start at (1, 0), end on the unit circle (uncapped) or at the cap, and lie
    inside the closed unit disc.
    """
    ws = an.workspace_boundary(num_phi=121, max_load=cap, num_points=101, phi_values=np.radians([60, 90, 120, 150, 180]))
    assert ws.trajectories.shape == (5, 101, 2) and ws.loads.shape == (5, 101)
    np.testing.assert_allclose(ws.trajectories[:, 0], np.tile([1.0, 0.0], (5, 1)), atol=1e-15)
    assert np.all(np.hypot(ws.trajectories[..., 0], ws.trajectories[..., 1]) <= 1.0 + 1e-15)
    if cap is None:
        np.testing.assert_allclose(ws.trajectories[:, -1], np.column_stack([np.cos(ws.phi), np.sin(ws.phi)]), atol=1e-15)
    else:
        assert np.all(ws.loads[:, -1] == cap)
    rng = np.random.default_rng(1)
    pts = rng.uniform([-1.0, 0.0], [1.0, 1.0], (150, 2))
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) < 1.0]
    inside = ws.contains(pts)
    checked = 0
    for p, ins in zip(pts, inside):
        if _distance_to_polygon(ws.boundary, p) < 0.01:
            continue
        try:
            an.inverse(p, max_load=cap)
            reachable = True
        except ValueError:
            reachable = False
        assert reachable == ins, p
        checked += 1
    assert checked > 50

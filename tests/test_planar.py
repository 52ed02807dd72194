"""Planar cantilever in a uniform field against the closed-form hard-magnetic elastica
(eqs. 41, 46, via ``analytic``), and the order of accuracy under refinement.

Tolerances: at N = 100 the discretisation error is O(h²) with a measured constant of about
0.2°·(25/N)² in the tip angle for the hardest case here (φ = 150°, Λ = 30), so 0.01° and 1e-4 L
are met with a margin of ~3 while a first-order scheme (half-edge clamp) misses them by 10×.
"""

import math

import numpy as np
import pytest

import analytic
from _helpers import relax_planar, tip_data
from warp_rods.rod.presets import CantileverSpec

CASES = [(30, 2), (30, 30), (90, 2), (90, 10), (90, 30), (150, 2), (150, 10), (150, 30), (180, 3), (180, 10), (180, 30)]


def test_tip_matches_closed_form_at_n100():
    spec = CantileverSpec(segments=100)
    phis = np.radians([c[0] for c in CASES])
    loads = np.array([c[1] for c in CASES], float)
    model, state, control, result = relax_planar(spec, phis, loads)
    assert result.converged, result.summary()
    angle, tip = tip_data(model, state, spec)
    for k, (phi, lam) in enumerate(zip(phis, loads)):
        th = analytic.tip_angle(phi, lam)
        dx, dy = analytic.tip_position(phi, lam)
        # φ = 180°: the buckled branch is found in either sense (±y), compare the mirror
        sgn = 1.0 if phi < math.pi or angle[k] >= 0 else -1.0
        err_angle = abs(math.degrees(sgn * angle[k] - th))
        err_pos = math.hypot(tip[k, 0] - dx, sgn * tip[k, 1] - dy)
        assert err_angle < 0.01, (CASES[k], err_angle)
        assert err_pos < 1e-4, (CASES[k], err_pos)
        assert abs(tip[k, 2]) < 1e-12


@pytest.mark.parametrize("phi_deg,load", [(90, 5), (150, 10)])
def test_second_order_convergence(phi_deg, load):
    """Errors at N = 25, 50, 100, 200 fall with observed order 2 ± 0.3 (the clamp acts at s = 0)."""
    phi = math.radians(phi_deg)
    th = analytic.tip_angle(phi, load)
    dx, dy = analytic.tip_position(phi, load)
    errs_angle, errs_pos = [], []
    for n in (25, 50, 100, 200):
        spec = CantileverSpec(segments=n)
        model, state, control, result = relax_planar(spec, phi, load)
        assert result.converged
        angle, tip = tip_data(model, state, spec)
        errs_angle.append(abs(angle[0] - th))
        errs_pos.append(math.hypot(tip[0, 0] - dx, tip[0, 1] - dy))
    for errs in (errs_angle, errs_pos):
        orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all(np.abs(orders - 2.0) < 0.3), orders


def test_zero_field_leaves_rod_straight():
    spec = CantileverSpec(segments=40)
    model, state, control, result = relax_planar(spec, math.radians(60), 0.0)
    assert result.converged and result.iterations[0] <= 1
    x = state.x.numpy()
    np.testing.assert_allclose(x[:, 1:], 0.0, atol=1e-15)
    np.testing.assert_allclose(x[:, 0], np.linspace(0, spec.length, 41), atol=1e-15)


def test_small_load_limit():
    """Λ → 0: θ_L ≈ (Λ/2) sin φ (linear beam theory), relative error O(Λ) plus O(h²)."""
    spec = CantileverSpec(segments=50)
    lam = 1e-3
    model, state, control, result = relax_planar(spec, math.radians(90), lam)
    assert result.converged
    angle, _ = tip_data(model, state, spec)
    assert abs(angle[0] / (0.5 * lam) - 1.0) < 2e-3

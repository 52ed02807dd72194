"""Contact validations 2–4 (issue 10): the contact term against independent references.

2. Wall contact (``scenes.wall_contact``): a magnetic cantilever (φ = 90°, Λ = 5) pressing on the
   frictionless wall y = 0.5 L, against ``analytic.contact.wall_contact_reference`` (solve_bvp of
   θ'' + Λ sin(φ − θ) − (1 + ε) R cos θ = 0 with the unknown tip reaction R, tolerance 1e-10, the
   rod's own stiffness ratio). Bounds at N = 100: 0.05° tip angle, 1e-3 L tip position (the issue's),
   1e-3 relative reaction (measured 2.5e-3°, 8.1e-6 L, 4.8e-5). The barrier holds the tip ~0.6 ĝ off
   the wall, ĝ = 1e-6 L, so the gap (5.9e-7 L) is 1/1700 of the position bound; with the gap
   taken out (the reference evaluated at the wall h − gap) the error is the discretisation's alone
   and halves with h² exactly: observed order 2.00 between N = 50 and 100 (asserted 2 ± 0.1).
3. Capstan (``scenes.capstan``): a flexible rod (E·I/(T ρ²) = 1e-4 ≪ μ) pulled through a 90° and a
   180° bend against a dead load, μ = 0.05 and 0.3: steady pull force / load = e^{μθ} within the
   issue's 2 % (measured |error| ≤ 0.15 % at N = 100, the ripple from the 1° facets ≤ 0.3 %).
   N = 100 (not 150) keeps the four cases at ~2 s each; N = 150 gives the same to 0.1 %.
4. Stick and slip: a free rod on a floor tilted by α, μ = 0.3. With friction lagged per
   increment (reference = the increment's start) a sticking rod creeps by the smoothed law's
   static displacement u = ε (1 − √(1 − tan α / μ)) per increment (f1(u/ε) = tan α/μ, IPC's f1),
   which is below the slip length ε: asserted to 1e-3 relative (measured 3e-7). Above tan α = μ
   there is no static equilibrium: the first increment moves more than 1000 ε downhill (measured
   1.5e5 ε: the rod slides 6 cm to the end of the box, where it comes to rest or the iteration cap ends it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from warp_rods.rod.presets import CantileverSpec

PHI = math.radians(90.0)
LOAD = 5.0
WALL = 0.5


@pytest.fixture(scope="module")
def wall_runs():
    from scenes.wall_contact import run

    return {n: run(CantileverSpec(segments=n), PHI, LOAD, WALL) for n in (50, 100)}


def test_wall_contact_matches_the_elastica_with_a_tip_reaction(wall_runs):
    out = wall_runs[100]
    assert out["converged"], out["status"]
    assert out["reference"]["tip_contact_only"]
    err = out["error"]
    assert err["tip_angle_deg"] <= 0.05, err
    assert err["tip_position_over_L"] <= 1e-3, err
    assert err["reaction_relative"] <= 1e-3, err
    # frictionless wall: the reaction is normal to it, and only the tip touches
    assert err["reaction_tangential"] <= 1e-10, err
    assert out["contact_nodes"] == 1
    # the barrier's equilibrium gap is positive and far below the position tolerance
    assert 0.0 < out["tip_gap_over_L"] <= out["activation_distance_over_L"] <= 1e-5
    assert out["min_sample_clearance_m"] > 0.0 and out["max_penetration_m"] == 0.0
    # the clamp carries the wall force (a uniform field exerts no net force)
    np.testing.assert_allclose(out["base_reaction_N"], -np.asarray(out["reaction_N"]), rtol=1e-9, atol=1e-15)


def test_wall_contact_is_second_order(wall_runs):
    e50 = wall_runs[50]["error_gap_corrected"]
    e100 = wall_runs[100]["error_gap_corrected"]
    for key in ("tip_angle_deg", "tip_position_over_L", "reaction_relative"):
        order = math.log2(e50[key] / e100[key])
        assert abs(order - 2.0) < 0.1, (key, e50[key], e100[key], order)


@pytest.mark.parametrize("turn_deg", [90.0, 180.0])
@pytest.mark.parametrize("mu", [0.05, 0.3])
def test_capstan_force_ratio_is_euler_eytelwein(turn_deg, mu):
    from scenes.capstan import run

    out = run(math.radians(turn_deg), mu, segments=100)
    assert out["converged"], out["iterations"]
    assert out["steady"], [h["ratio"] for h in out["history"]]
    assert out["bending_over_tension"] < 0.01 * mu  # E·I/(T ρ²) = 1e-4 ≪ μ
    assert abs(out["relative_error"]) <= 0.02, (out["force_ratio"], out["expected_ratio"])
    assert out["max_penetration_m"] == 0.0 and out["min_sample_clearance_m"] > 0.0
    # the first edge's tension is the pull force (an independent read-out of the clamp reaction)
    last = out["history"][-1]
    np.testing.assert_allclose(last["first_edge_tension_N"], last["pull_force_N"], rtol=2e-3)


@pytest.mark.parametrize("ratio", [0.5, 0.95])
def test_rod_on_an_incline_sticks_below_mu(ratio):
    from scenes.contact_setups import incline

    mu = 0.3
    out = incline(math.atan(ratio * mu), mu, increments=2)
    eps = out["slip_length_m"]
    creep = eps * (1.0 - math.sqrt(1.0 - ratio))  # static slip of the smoothed law
    for step in out["steps"]:
        assert step["status"] == "converged", step
        assert step["min_sample_clearance_m"] > 0.0
        assert 0.0 < step["downhill_m"] < eps
        np.testing.assert_allclose(step["downhill_m"], creep, rtol=1e-3)


@pytest.mark.parametrize("ratio", [1.05, 2.0])
def test_rod_on_an_incline_slides_above_mu(ratio):
    from scenes.contact_setups import incline

    mu = 0.3
    out = incline(math.atan(ratio * mu), mu, increments=0)
    step = out["steps"][0]
    assert step["downhill_m"] > 1000.0 * out["slip_length_m"], step
    assert step["min_sample_clearance_m"] > 0.0

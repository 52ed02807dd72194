"""Steering limits on what a run actually commanded, the lookahead's scale, and the magnet's gradient force.

* **Recorded control sequences** (:attr:`Navigator.history`, the rows the JSON writes) of a run
  through a Y bifurcation with a forced wrong branch (so retraction and retry are in the
  sequence): magnet source — translation ≤ ``max_magnet_step`` and axis turn ≤ ``max_turn_deg``
  between successive increments, the centre within [max(min_distance, the distance where the
  dipole's largest field is max_field), max_distance] of the tip at command time; uniform source —
  |ΔB| ≤ ``max_field_step``, direction turn ≤ ``max_turn_deg``, |B| ≤ ``max_field``. Exact bounds
  (1e-9 relative): the limiter's output is what was applied. Would catch a jump of the magnet on a
  retry or at the start, or a command that bypasses the limiter (a hook, the closed loop).
* **Lookahead**: the aim point lies ``lookahead_radii`` × the route's clearance at the tip ahead of
  it (clipped to [2, 15] mm), on a route whose clearance varies 5×. Would catch a fixed lookahead.
* **Gradient force** with the magnet: the navigation's magnetic term evaluates (∇B)ᵀm in the
  dipole field, and the tip's sensitivity to the magnet's position that the closed loop uses (from
  the converged factor, gradient force included) matches central differences of the relaxed
  simulation to 5 % (the linearisation and the difference step are below 1 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from _route_meshes import make_lumen, swept_tube, y_bifurcation
from test_navigation_recovery import RADIUS, _case, _navigator
from warp_rods.navigation.limits import field_distance
from warp_rods.navigation.steering import MAGNET_MOMENT, RoutePath, SteeringController
from warp_rods.navigation.robot import GuidewireSpec

FLIP = np.array([1.0, -1.0, 1.0])


def _wrong_first(nav, cmd):
    if nav.retractions == 0:
        cmd.field, cmd.direction = cmd.field * FLIP, cmd.direction * FLIP
        if cmd.magnet_position is not None:
            cmd.magnet_position, cmd.magnet_moment = cmd.magnet_position * FLIP, cmd.magnet_moment * FLIP
    return cmd


@pytest.fixture(scope="module")
def y_case():
    v, f, tips = y_bifurcation(radius=RADIUS, stem=0.025, branch=0.025, angle_deg=35.0, sections=32)
    return _case(v, f, tips[0])


def _angles(a):
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a[1:] * a[:-1], axis=1), -1.0, 1.0)))


def test_magnet_never_jumps_on_the_recorded_control_sequence(y_case):
    case, route = y_case
    nav = _navigator(case, route, _wrong_first, source="magnet")
    res = nav.run(300)
    assert res.reached and res.retractions >= 1, res.message
    lim = nav.limits
    pos = np.array([r["magnet_position"] for r in nav.history])
    axis = np.array([r["magnet_axis"] for r in nav.history])
    tips = np.array([nav.trail[0]] + [r["tip"] for r in nav.history[:-1]])  # the tip when each was commanded
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert steps.max() <= lim.max_magnet_step * (1 + 1e-9), steps.max()
    assert _angles(axis).max() <= lim.max_turn_deg * (1 + 1e-9)
    d = np.linalg.norm(pos - tips, axis=1)
    lo = max(lim.min_distance, field_distance(MAGNET_MOMENT, lim.max_field))
    assert d.min() >= lo * (1 - 1e-9) and d.max() <= lim.max_distance * (1 + 1e-9), (d.min(), d.max(), lo)
    # the moment stays on the axis the record gives (a unit vector)
    np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, atol=1e-12)


def test_field_slew_limits_hold_on_the_recorded_control_sequence(y_case):
    case, route = y_case
    nav = _navigator(case, route, _wrong_first)
    res = nav.run(300)
    assert res.reached and res.retractions >= 1, res.message
    lim = nav.limits
    b = np.array([np.zeros(3)] + [r["field"] for r in nav.history])
    assert np.linalg.norm(np.diff(b, axis=0), axis=1).max() <= lim.max_field_step * (1 + 1e-9)
    assert np.linalg.norm(b, axis=1).max() <= lim.max_field * (1 + 1e-9)
    nz = b[np.linalg.norm(b, axis=1) > 0.0]
    assert _angles(nz).max() <= lim.max_turn_deg * (1 + 1e-9)


def test_lookahead_scales_with_the_local_clearance():
    spec = GuidewireSpec(length=0.1)
    sec = spec.section
    pts = np.stack([np.linspace(0.0, 0.1, 101), np.zeros(101), np.zeros(101)], axis=1)
    clearance = np.interp(pts[:, 0], [0.0, 0.1], [1e-3, 5e-3])  # 1 → 5 mm
    ctl = SteeringController(RoutePath(pts, clearance), tip_length=spec.tip_length,
                             tip_stiffness=spec.tip_modulus * sec.second_moments[0],
                             tip_moment_per_field=spec.magnetization * sec.area, rod_radius=spec.radius)
    seen = []
    for tip_x in (0.01, 0.03, 0.05, 0.08):
        x = np.stack([np.linspace(tip_x - 0.04, tip_x, 41), np.zeros(41), np.zeros(41)], axis=1)
        cmd = ctl.command(x, junction_node=35)
        c = float(np.interp(tip_x, [0.0, 0.1], [1e-3, 5e-3]))
        want = float(np.clip(3.0 * c, 2e-3, 15e-3))
        np.testing.assert_allclose(cmd.aim_point[0] - max(cmd.s_tip, cmd.s_junction), want, rtol=1e-9, atol=1e-12)
        seen.append(want)
    assert max(seen) / min(seen) > 3.0  # the scale really changed along the route


def test_magnet_sensitivity_includes_the_gradient_force():
    from warp_rods.navigation.closedloop import tip_sensitivity
    from warp_rods.navigation.navigator import Navigator
    from warp_rods.terms.magnetic import MagneticTerm
    from types import SimpleNamespace

    c = np.linspace([0.0, 0.0, 0.0], [0.06, 0.0, 0.0], 25)
    v, f, cap = swept_tube(c, 6e-3, 32)
    lumen = make_lumen(v, f, cap)
    inlet = min(lumen.openings, key=lambda o: np.linalg.norm(o.center))
    route = SimpleNamespace(points=c, clearance=np.full(len(c), 6e-3), min_clearance=6e-3, length=0.06)
    nav = Navigator(GuidewireSpec(length=0.06, max_edge=3e-3), lumen, inlet, route, c[-1], source="magnet", force_tolerance=1e-6,
                    friction=0.0)  # frictionless: with friction the relaxed response is path dependent
    # (stick or slip at the sheath), which central differences of two relaxations do not linearise
    ins = nav.insertion
    mag = [t for t in ins.terms if isinstance(t, MagneticTerm)]
    assert mag and mag[0].gradient_force is not False and nav.field.has_gradient
    for _ in range(20):
        assert nav.step(auto=False, delta=1e-3).converged
    tip = nav.tip
    axis = np.array([0.6, 0.8, 0.0])
    p0 = np.concatenate([tip + 0.1 * axis, axis])  # 100 mm off the tip, 53° from the wire: torque and pull
    moment = MAGNET_MOMENT

    def relax_at(p):
        nav.field.set(moment=moment * p[3:] / np.linalg.norm(p[3:]), position=p[:3])
        assert ins.hold().converged
        x = ins.state.x.numpy()
        return x[-1].copy()

    relax_at(p0)
    relax_at(p0)
    base = ins.model.state()
    base.assign(ins.state)
    jt, jx = tip_sensitivity(ins, "magnet", nav.field, p0, scale=1.0)
    h = 1e-3
    for k in range(3):  # magnet position columns [m/m]
        dp = np.zeros(6)
        dp[k] = h
        ins.state.assign(base)
        xp = relax_at(p0 + dp)
        ins.state.assign(base)
        xm = relax_at(p0 - dp)
        fd = (xp - xm) / (2 * h)
        np.testing.assert_allclose(jx[:, k], fd, rtol=0.05, atol=0.05 * np.abs(jx[:, :3]).max())


def test_tip_rows_solve_is_the_full_solve_on_the_tip():
    """The closed loop's H⁻¹ on the tip's rows (:class:`~warp_rods.navigation.tip_solve.TipSolve`)
    against the full banded solve (:func:`~warp_rods.design.sensitivity.equilibrium_sensitivity`) at a
    converged equilibrium in a tube: for ∂g/∂B (nonzero on the magnetised tip only), a right-hand
    side nonzero everywhere and one nonzero only beyond the last 7 rows' start. Tolerance: bitwise
    equal on the last 7 DOFs (the skipped terms are products with exact zeros), zero elsewhere."""
    from types import SimpleNamespace

    from warp_rods.design.sensitivity import equilibrium_sensitivity, uniform_field_columns
    from warp_rods.navigation.navigator import Navigator
    from warp_rods.navigation.tip_solve import TipSolve

    c = np.linspace([0.0, 0.0, 0.0], [0.06, 0.0, 0.0], 25)
    v, f, cap = swept_tube(c, 6e-3, 32)
    lumen = make_lumen(v, f, cap)
    inlet = min(lumen.openings, key=lambda o: np.linalg.norm(o.center))
    route = SimpleNamespace(points=c, clearance=np.full(len(c), 6e-3), min_clearance=6e-3, length=0.06)
    nav = Navigator(GuidewireSpec(length=0.06, max_edge=3e-3), lumen, inlet, route, c[-1])
    ins = nav.insertion
    nav.field.set([0.0, 5e-3, 0.0])
    for _ in range(15):
        assert nav.step(auto=False, delta=1e-3).converged
    m = ins.model
    rng = np.random.default_rng(1)
    dense = rng.normal(size=(m.dof_count, 2))
    late = np.zeros((m.dof_count, 1))
    late[-3:] = 1.0
    solve = TipSolve(ins.solver, rows=7)
    for rhs in (uniform_field_columns(m, ins.state), dense, late):
        full = equilibrium_sensitivity(ins.solver, ins.control, rhs)
        tip = solve(ins.control, rhs)
        np.testing.assert_array_equal(tip[-7:], full[-7:])
        assert not np.any(tip[:-7])

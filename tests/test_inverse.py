"""Inverse design: implicit-function sensitivities against finite differences of full solves, the
planar inverse against analytic.inverse (Fig. 10), unreachable targets, a transverse-magnetised 3D
target and a magnet target checked by independent solves, bad input."""

import math

import numpy as np
import pytest

import analytic
import warp_rods as wr
from warp_rods.design import inverse as iv
from warp_rods.design import sensitivity as sn
from warp_rods.design import workspace as ws
from warp_rods.rod.presets import CantileverSpec, cantilever_model


def _relax(model, field, control, b, state):
    field.set(b)
    r = wr.SolverImplicit(model, tolerance=1e-11).relax(state, control)
    assert r.converged
    return state.x.numpy()[-1].copy()


def test_uniform_field_sensitivity_matches_finite_differences_of_full_solves():
    spec = CantileverSpec(segments=30, magnetization_dir=(0.3, 0.2, 1.0))  # twists: a 3D case
    model = cantilever_model(spec)
    b0 = spec.field_for_load(5.0) * np.array([-0.6, 0.64, 0.48])
    field = wr.UniformField(b0, 1)
    control = model.control(field)
    solver = wr.SolverImplicit(model, tolerance=1e-11)
    state = model.state()
    solver.relax(state, control)
    jac, _ = sn.tip_jacobian(model, state, sn.equilibrium_sensitivity(solver, control, sn.uniform_field_columns(model, state)))
    h = 1e-4 * np.linalg.norm(b0)
    fd = np.zeros((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        sp, sm = model.state(), model.state()
        sp.assign(state)
        sm.assign(state)
        fd[:, k] = (_relax(model, field, control, b0 + e, sp) - _relax(model, field, control, b0 - e, sm)) / (2 * h)
    # central differences of full solves: O(h²) ≈ 1e-8 relative, solver tolerance 1e-11
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-6 * np.abs(fd).max())


@pytest.fixture(scope="module")
def planar_problem():
    spec = CantileverSpec(segments=100)
    wmap = ws.run_sweep(ws.planar_sweep(spec, np.arange(20.0, 181.0, 20.0), np.geomspace(0.5, 120.0, 8)), shards=2)
    return iv.UniformInverse(spec), wmap


@pytest.mark.parametrize("target", [(-0.5, 0.5), (-0.55, 0.55), (0.3, 0.9)])
def test_planar_inverse_agrees_with_closed_form(planar_problem, target):
    prob, wmap = planar_problem
    t = np.array([*target, 0.0])
    res = iv.solve(prob, t, prob.start_from_map(wmap, t), fixed=(1,), tolerance=1e-8)
    assert res.reachable, res.reason
    assert res.position_error_over_L <= 1e-8
    phi, load = analytic.inverse(target)[0]
    # N = 100: the tip is within ~5e-5 L of the closed form, i.e. ~1e-4 rad in φ, ~0.3 % in Λ
    assert abs(res.control["phi_deg"] - math.degrees(phi)) <= 0.05
    assert abs(res.control["load"] / load - 1.0) <= 5e-3
    assert res.control["field_direction"][2] == 0.0


@pytest.mark.parametrize("target", [(0.6, 0.6), (0.5, 0.5)])
def test_targets_below_the_antiparallel_trajectory_are_unreachable(planar_problem, target):
    prob, wmap = planar_problem
    t = np.array([*target, 0.0])
    res = iv.solve(prob, t, prob.start_from_map(wmap, t), fixed=(1,), tolerance=1e-6)
    assert not res.reachable
    with pytest.raises(ValueError, match="outside the workspace"):
        analytic.inverse(target)
    # the closest reachable point lies on the φ = 180° trajectory (the inner boundary)
    assert res.control["phi_deg"] > 179.9
    inner = analytic.tip_trajectory(math.pi, None, 2001)[2]
    gap = np.min(np.linalg.norm(inner - np.asarray(target), axis=1))
    assert res.position_error_over_L >= gap - 1e-3
    assert res.position_error_over_L <= gap + 5e-3


def test_transverse_magnetised_3d_target_checked_by_an_independent_solve():
    spec = CantileverSpec(segments=40, magnetization_dir=(0.0, 1.0, 0.0))  # along d1: the rod twists
    b_true = spec.field_for_load(6.0) * np.array([-0.3, 0.5, 0.81]) / np.linalg.norm([-0.3, 0.5, 0.81])
    model = cantilever_model(spec)
    field = wr.UniformField(b_true, 1)
    control = model.control(field)
    state = model.state()
    solver = wr.SolverImplicit(model, tolerance=1e-10)
    mag0 = model.magnetization.numpy().copy()
    for lam in ws.continuation_loads([6.0]):  # the load ramp from straight, as the sweeps do
        model.magnetization.assign(mag0 * lam / 6.0)
        solver.relax(state, control)
    target = state.x.numpy()[-1] / spec.length
    wmap = ws.run_sweep(ws.sphere_sweep(spec, 40, [2.0, 5.0, 10.0]), shards=2)
    prob = iv.UniformInverse(spec)
    res = iv.solve(prob, target, prob.start_from_map(wmap, target), tolerance=1e-7)
    assert res.reachable, res.reason
    assert res.position_error_over_L <= 1e-7
    assert res.branch_error_over_L <= 1e-7  # LM's warm-started equilibrium is the one from straight


def test_magnet_target_and_pose_sensitivity():
    from warp_rods.fields import Cylinder

    spec = CantileverSpec(segments=30)
    magnet = Cylinder(0.02, 0.02)
    u = iv.field_direction(math.radians(70.0), 0.2)
    prob = iv.MagnetInverse(spec, magnet, 0.05 * u, -u)
    p_true = np.concatenate([0.05 * u + [0.002, -0.001, 0.003], np.array(prob._axis_angles(-u)) + [0.05, -0.05]])
    state, res = prob.ramp(p_true)
    assert res.converged
    target, _ = prob.tip(state)
    # pose sensitivity (central differences of the gradient in p) against full solves
    jac, _ = prob.jacobian(state, p_true)
    for k, h in ((0, 1e-6), (3, 1e-5)):
        dp = np.zeros(5)
        dp[k] = h
        tips = []
        for sgn in (1.0, -1.0):
            st = prob.model.state()
            st.assign(state)
            assert prob.relax(st, p_true + sgn * dp).converged
            tips.append(prob.tip(st)[0])
        fd = (tips[0] - tips[1]) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=0, atol=1e-4 * np.abs(fd).max())
    p0 = np.concatenate([0.05 * u, prob._axis_angles(-u)])
    sol = iv.solve(prob, target, p0, tolerance=1e-6)
    assert sol.reachable, sol.reason
    assert sol.position_error_over_L <= 1e-6
    assert "magnet_position_m" in sol.control


def test_bad_targets():
    prob = iv.UniformInverse(CantileverSpec(segments=10))
    with pytest.raises(ValueError, match="target"):
        iv.solve(prob, [np.nan, 0.5, 0.0], [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="target"):
        iv.solve(prob, [0.5, np.inf, 0.0], [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="target"):
        iv.solve(prob, [0.5, 0.5], [1.0, 0.0, 1.0])


def test_reach_target_cli_json(tmp_path):
    import json
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = tmp_path / "reach.json"
    cmd = [sys.executable, "-m", "scenes.reach_target", "--target-over-L", "-0.55", "0.55", "0", "--segments", "30",
           "--map-cache", str(tmp_path / "maps"), "--json", str(out), "--quiet"]
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    d = json.loads(out.read_text())
    for key in ("reachable", "field_direction", "load", "field_mt", "phi_deg", "tip_position_over_L",
                "position_error_over_L", "iterations", "wall_time_s"):
        assert key in d
    assert d["reachable"] and d["position_error_over_L"] <= 1e-6
    assert abs(d["phi_deg"] - 162.756) < 0.5  # closed form 162.756°; N = 30 moves it by ~0.1°
    assert os.listdir(tmp_path / "maps")  # the start map was cached
    bad = subprocess.run(cmd[:4] + ["nan", "0.5", "0", "--quiet"], cwd=root, capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith("error: target_over_L")

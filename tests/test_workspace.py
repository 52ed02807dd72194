"""Workspace sweeps: continuation against the closed form, the surface of revolution in 3D, the Dask
paths (threads, LocalCluster, a killed worker) giving bit-for-bit the same samples, bad input.

Discretisation: N = 24 segments; the tip error of the DER scheme against the closed form is
O(h²), measured 8.2e-4 L at N = 25 for φ = 135°, Λ = 10 (README), so closed-form checks use 3e-3 L.
"""

import functools
import math
import os
import sys
import time

import numpy as np
import pytest

import analytic
from warp_rods.rod.presets import CantileverSpec
from warp_rods.design import workspace as ws
from warp_rods.design.workspace_shape import boundary_distance, planar_boundary

SPEC = CantileverSpec(segments=24)
TIP_TOL = 3e-3  # L, O(h²) discretisation error at N = 24 (see the module docstring)


def _closed_form(phi_deg, loads):
    return np.array([analytic.tip_position(math.radians(p), l) for p, l in zip(phi_deg, loads)])


@pytest.fixture(scope="module")
def planar():
    sweep = ws.planar_sweep(SPEC, [60.0, 120.0, 170.0, 180.0], [0.5, 2.0, 3.5, 10.0, 20.0])
    return sweep, ws.run_sweep(sweep, shards=2)


def test_planar_sweep_matches_closed_form_on_the_branch_from_straight(planar):
    sweep, wmap = planar
    assert wmap.converged
    assert wmap.sample_count == 20
    phi = np.degrees(np.arctan2(sweep.directions[wmap.rod, 1], sweep.directions[wmap.rod, 0]))
    ref = _closed_form(phi, wmap.load)
    err = np.linalg.norm(wmap.tip_over_L[:, :2] - ref, axis=1)
    assert err.max() < TIP_TOL, err.max()
    # φ = 180°: straight below Λ_cr = π²/4 ≈ 2.47, the δy ≥ 0 buckled branch above it
    anti = phi == 180.0
    below = anti & (wmap.load < analytic.CRITICAL_LOAD)
    assert np.all(np.abs(wmap.tip_over_L[below, 1]) < 1e-6)
    assert np.all(wmap.tip_over_L[anti & (wmap.load > 3.0), 1] > 0.1)
    # φ = 170° at Λ = 20 is bistable: the rod bent the other way is stable too; the continuation
    # reports the counter-clockwise branch the closed form describes (δy > 0)
    k = np.flatnonzero((phi == 170.0) & (wmap.load == 20.0))[0]
    assert wmap.tip_over_L[k, 1] > 0.3


def test_planar_boundary_against_analytic():
    phis = np.linspace(15.0, 180.0, 12)
    loads = np.unique(np.concatenate([np.geomspace(0.05, 20.0, 8),
                                      analytic.CRITICAL_LOAD * (1.0 + np.geomspace(1e-3, 1.0, 5))]))
    wmap = ws.run_sweep(ws.planar_sweep(SPEC, phis, loads), shards=2)
    ref = analytic.workspace_boundary(num_phi=361, max_load=20.0, num_points=361, phi_values=[math.pi])
    d = boundary_distance(planar_boundary(wmap), ref.boundary)
    # simulated vertices lie on the closed-form boundary up to the discretisation error
    assert d["simulated_to_reference"] < TIP_TOL, d
    # the other way the chords between 12 angles and 13 loads dominate (measured 0.06 L here)
    assert d["hausdorff"] < 0.1, d


def test_axial_rod_3d_workspace_is_a_surface_of_revolution():
    dirs = ws.fibonacci_sphere(12)
    sweep = ws.sphere_sweep(SPEC, dirs, [1.0, 5.0, 15.0])
    wmap = ws.run_sweep(sweep, shards=2)
    assert wmap.converged
    d = sweep.directions[wmap.rod]
    phi = np.arccos(d[:, 0])
    ref = np.array([analytic.tip_position(p, l) for p, l in zip(phi, wmap.load)])
    tip = wmap.tip_over_L
    meridian = np.column_stack([tip[:, 0], np.linalg.norm(tip[:, 1:], axis=1)])
    assert np.max(np.linalg.norm(meridian - ref, axis=1)) < TIP_TOL
    # and the tip lies in the plane of the rod axis and the field (azimuth of the field)
    az_field = np.arctan2(d[:, 2], d[:, 1])
    az_tip = np.arctan2(tip[:, 2], tip[:, 1])
    moved = np.linalg.norm(tip[:, 1:], axis=1) > 1e-3
    diff = np.angle(np.exp(1j * (az_tip - az_field)))[moved]
    np.testing.assert_allclose(diff, 0.0, atol=1e-8)


def test_results_do_not_depend_on_sharding(planar):
    sweep, wmap = planar
    one = ws.run_sweep(sweep, shards=1)
    three = ws.run_sweep(sweep, shards=3)
    for other in (one, three):
        assert np.array_equal(other.tip_over_L, wmap.tip_over_L)  # bit for bit
        assert np.array_equal(other.iterations, wmap.iterations)


def _kill_once(sweep, start, stop, *, marker, **kwargs):
    """A shard task that kills its own worker process the first time it runs shard 0."""
    if start == 0 and not os.path.exists(marker):
        with open(marker, "w") as f:
            f.write(str(os.getpid()))
        os._exit(1)
    return ws.run_shard(sweep, start, stop, **kwargs)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests/
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        with distributed.Client(c) as client:
            yield client


def test_local_cluster_gives_the_in_process_result_bit_for_bit(planar, cluster):
    sweep, wmap = planar
    remote = ws.run_sweep(sweep, shards=2, client=cluster)
    assert remote.execution == "client"
    assert np.array_equal(remote.tip_over_L, wmap.tip_over_L)
    assert np.array_equal(remote.tangent, wmap.tangent)
    assert np.array_equal(remote.status, wmap.status)
    # the workers built into / loaded from this process's kernel cache
    import warp as wp

    caches = set(cluster.run(_kernel_cache_dir).values())
    assert caches == {str(wp.config.kernel_cache_dir)}


def _kernel_cache_dir():
    import warp as wp

    return str(wp.config.kernel_cache_dir)


def test_sweep_survives_a_killed_worker(planar, cluster, tmp_path):
    sweep, wmap = planar
    marker = str(tmp_path / "killed")
    remote = ws.run_sweep(sweep, shards=2, client=cluster, task=functools.partial(_kill_once, marker=marker))
    assert os.path.exists(marker)  # a worker did die running shard 0 ...
    assert np.array_equal(remote.tip_over_L, wmap.tip_over_L)  # ... and Dask recomputed it


def test_bad_input():
    with pytest.raises(ValueError, match="loads"):
        ws.planar_sweep(SPEC, [90.0], [])
    with pytest.raises(ValueError, match="phi_deg"):
        ws.planar_sweep(SPEC, [200.0], [1.0])
    with pytest.raises(ValueError, match="loads"):
        ws.planar_sweep(SPEC, [90.0], [2.0, 1.0])
    with pytest.raises(ValueError, match="directions"):
        ws.sphere_sweep(SPEC, [[0.0, 0.0, 0.0]], [1.0])
    sweep = ws.planar_sweep(SPEC, [90.0], [1.0])
    with pytest.raises(ValueError, match="workers"):
        ws.run_sweep(sweep, workers=0)
    with pytest.raises(ValueError, match="shards"):
        ws.run_sweep(sweep, shards=2)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="did not answer"):
        ws.run_sweep(sweep, scheduler="tcp://127.0.0.1:9", timeout=1.0)
    assert time.perf_counter() - t0 < 15.0
    from warp_rods.fields import Cylinder

    with pytest.raises(ValueError, match="reach"):  # the magnet body within L of the base
        ws.magnet_sweep(SPEC, Cylinder(0.01, 0.01), [[0.0, 0.02, 0.0]], [0.0, -1.0, 0.0])


def test_workspace_scene_threads_and_workers_agree(tmp_path):
    import json
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    base = [sys.executable, "-m", "scenes.workspace", "--parts", "planar", "3d", "--segments", "16", "--num-phi", "6",
            "--num-loads", "5", "--directions", "8", "--loads-3d", "2", "--quiet"]
    runs = {}
    for name, extra in (("threads", []), ("workers", ["--workers", "2"])):
        out = tmp_path / f"{name}.json"
        proc = subprocess.run(base + extra + ["--json", str(out)], cwd=root, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[name] = json.loads(out.read_text())
    a, b = runs["threads"], runs["workers"]
    assert a["planar"]["execution"] == "threads" and b["planar"]["execution"] == "client"
    assert a["planar"]["tip_position_over_L"] == b["planar"]["tip_position_over_L"]  # bit for bit (JSON repr)
    assert a["uniform_3d"]["tip_position_over_L"] == b["uniform_3d"]["tip_position_over_L"]
    assert a["planar"]["boundary_distance_over_L"]["simulated_to_reference"] < 0.02  # N = 16: O(h²) ≈ 1e-2 L
    bad = subprocess.run(base + ["--workers", "0"], cwd=root, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith("error: workers")

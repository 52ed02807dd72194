"""Workspace maps and inverse design: throughput of a 10,000-sample planar map, in-process and on a
2-worker Dask LocalCluster, and the time of one inverse solve (planar uniform field, magnet).

    python -m bench.workspace            # N = 50 map of 100 φ × 100 Λ; inverse at N = 100
    python -m bench.workspace --quick    # 30 × 30 map

Targets: map ≤ 30 s on the 2-core CI machine; the LocalCluster run within 1.3× of in-process;
an inverse solve to 1e-4 L in ≤ 0.2 s (planar) and ≤ 1 s (magnet). The machine is shared: the
load average is recorded with every number (results/workspace.json).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from bench.common import machine_info, write_json

RESULTS = os.path.join(os.path.dirname(__file__), "results")


def load_average() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def bench_map(n_phi: int, n_load: int, segments: int) -> dict:
    from distributed import Client, LocalCluster

    from warp_rods.rod.presets import CantileverSpec
    from warp_rods.design.workspace import planar_sweep, run_sweep

    spec = CantileverSpec(segments=segments)
    sweep = planar_sweep(spec, np.linspace(180.0 / n_phi, 180.0, n_phi), np.geomspace(0.05, 30.0, n_load))
    run_sweep(planar_sweep(spec, [90.0, 180.0], [1.0, 3.0]), shards=2)  # kernels loaded
    out = {"samples": sweep.sample_count, "rods": sweep.rod_count, "segments": segments,
           "continuation_steps": int(len(sweep.levels()[0]))}
    la0 = load_average()
    local = run_sweep(sweep, shards=2)
    out["in_process"] = {"wall_time_s": local.wall_time_s, "shard_times_s": local.shard_times_s,
                         "samples_per_s": sweep.sample_count / local.wall_time_s, "converged": local.converged,
                         "load_average_before": la0, "load_average_after": load_average()}
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        startup = time.perf_counter() - t0
        warm = run_sweep(planar_sweep(spec, [90.0, 180.0], [1.0, 3.0]), shards=2, client=client)
        la0 = load_average()
        remote = run_sweep(sweep, shards=2, client=client)
        out["local_cluster"] = {"wall_time_s": remote.wall_time_s, "shard_times_s": remote.shard_times_s,
                                "cluster_startup_s": startup, "first_task_s": warm.wall_time_s,
                                "ratio_to_in_process": remote.wall_time_s / local.wall_time_s,
                                "dask_overhead_s": remote.wall_time_s - max(remote.shard_times_s),
                                "bit_for_bit_equal": bool(np.array_equal(remote.tip_over_L, local.tip_over_L)),
                                "load_average_before": la0, "load_average_after": load_average()}
    return out


def bench_inverse_planar(segments: int) -> dict:
    import analytic
    from warp_rods.design import inverse as iv
    from warp_rods.rod.presets import CantileverSpec
    from warp_rods.design.workspace import planar_sweep, run_sweep

    spec = CantileverSpec(segments=segments)
    t0 = time.perf_counter()
    wmap = run_sweep(planar_sweep(spec, np.arange(10.0, 181.0, 10.0), np.geomspace(0.25, 1000.0, 14)), shards=2)
    map_time = time.perf_counter() - t0
    prob = iv.UniformInverse(spec)
    iv.solve(prob, [-0.5, 0.5, 0.0], prob.start_from_map(wmap, [-0.5, 0.5, 0.0]), fixed=(1,), tolerance=1e-4)
    rows = []
    for tgt in [(-0.5, 0.5), (-0.55, 0.55), (0.3, 0.9)]:
        t = np.array([*tgt, 0.0])
        la = load_average()
        res = iv.solve(prob, t, prob.start_from_map(wmap, t), fixed=(1,), tolerance=1e-4)
        phi, lam = analytic.inverse(tgt)[0]
        rows.append({"target_over_L": list(tgt), "reachable": res.reachable, "wall_time_s": res.wall_time_s,
                     "iterations": res.iterations, "relaxations": res.relaxations,
                     "position_error_over_L": res.position_error_over_L, "phi_deg": res.control["phi_deg"],
                     "load": res.control["load"], "closed_form_phi_deg": math.degrees(phi), "closed_form_load": lam,
                     "load_average": la})
    return {"segments": segments, "map_time_s": map_time, "map_samples": wmap.sample_count, "solves": rows}


def bench_inverse_magnet(segments: int) -> dict:
    from warp_rods.design import inverse as iv
    from warp_rods.fields import Cylinder
    from warp_rods.rod.presets import CantileverSpec

    spec = CantileverSpec(segments=segments)
    magnet = Cylinder(0.02, 0.02)
    u = iv.field_direction(math.radians(60.0), 0.3)
    t0 = time.perf_counter()
    prob = iv.MagnetInverse(spec, magnet, 0.05 * u, -u)
    setup = time.perf_counter() - t0
    p0 = np.concatenate([0.05 * u, prob._axis_angles(-u)])
    rows = []
    for k, off in enumerate([(0.003, -0.002, 0.002, 0.05, -0.04), (-0.002, 0.003, -0.003, -0.06, 0.05),
                             (0.002, 0.002, -0.001, 0.0, 0.04)]):
        st, _ = prob.ramp(p0 + np.array(off))
        target, _ = prob.tip(st)
        if k == 0:
            iv.solve(prob, target, p0, tolerance=1e-4)  # warm-up (kernels, graph)
        la = load_average()
        res = iv.solve(prob, target, p0, tolerance=1e-4)
        rows.append({"target_over_L": target.tolist(), "reachable": res.reachable, "wall_time_s": res.wall_time_s,
                     "iterations": res.iterations, "relaxations": res.relaxations,
                     "position_error_over_L": res.position_error_over_L, "load_average": la})
    return {"segments": segments, "magnet": "N52 cylinder 20 x 20 mm, 50 mm from the base", "setup_s": setup,
            "grid_nodes": prob.field.grid_nodes, "solves": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default=os.path.join(RESULTS, "workspace.json"))
    args = p.parse_args(argv)
    n = 30 if args.quick else 100
    out = {"machine": machine_info(), "load_average_start": load_average()}
    out["inverse_planar"] = bench_inverse_planar(100)
    out["inverse_magnet"] = bench_inverse_magnet(100)
    out["map"] = bench_map(n, n, 50)
    out["load_average_end"] = load_average()
    m = out["map"]
    print(f"map: {m['samples']} samples at N = 50 in {m['in_process']['wall_time_s']:.2f} s in-process "
          f"(target <= 30 s), {m['local_cluster']['wall_time_s']:.2f} s on a 2-worker LocalCluster "
          f"(ratio {m['local_cluster']['ratio_to_in_process']:.2f}, target <= 1.3; bit-for-bit "
          f"{m['local_cluster']['bit_for_bit_equal']}; cluster start {m['local_cluster']['cluster_startup_s']:.1f} s)")
    for name in ("inverse_planar", "inverse_magnet"):
        for r in out[name]["solves"]:
            print(f"{name}: target {np.round(r['target_over_L'], 4).tolist()} reachable {r['reachable']} "
                  f"error {r['position_error_over_L']:.1e} L, {r['iterations']} iterations, "
                  f"{r['wall_time_s'] * 1e3:.0f} ms (load {r['load_average'][0]})")
    print(f"load average start {out['load_average_start']} end {out['load_average_end']}")
    write_json(args.out, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

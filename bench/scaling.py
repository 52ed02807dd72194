"""Scaling: time per equilibrium against N, batch throughput against batch size, and Warp's kernel
build time cold and warm.

    python -m bench.scaling                  # N = 25 … 2000, batches 1 … 10,000 rods × N = 50
    python -m bench.scaling --quick          # N ≤ 400, batches ≤ 1024

The N sweep is the φ = 135°, Λ = 10 cantilever; a batch holds rods with field angles and loads
spread over φ ∈ [10°, 180°], Λ ∈ [0.5, 20] (one field per rod), relaxed together: the batch
finishes when its slowest rod does. Times are after a warm-up (kernels loaded, graph captured).
The largest batches are also run split into one shard per core (``relax_parallel``).
Kernel build: a fresh process with an empty kernel cache (cold) and again with the cache filled
(warm), timing model set-up plus the first relaxation step.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench.common import best_time, machine_info, warp_bytes, write_json

RESULTS = os.path.join(os.path.dirname(__file__), "results")

_BUILD_SNIPPET = """
import time, math, json
t0 = time.perf_counter()
import warp as wp
import warp_rods as wr
from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field
wp.init()
# the time Warp spends hashing modules (to find them in the kernel cache): kernels whose wp.static
# expressions depend on loop variables (the unrolled LDL^T, pull-back and Hessians) are
# code-generated to be hashed, on every process start, cache hit or not
hashing = [0.0]
_hash = wp.Module.get_module_hash
def _timed_hash(self, *a, **k):
    h0 = time.perf_counter()
    try:
        return _hash(self, *a, **k)
    finally:
        hashing[0] += time.perf_counter() - h0
wp.Module.get_module_hash = _timed_hash
t1 = time.perf_counter()
spec = CantileverSpec(segments=20)
model = cantilever_model(spec)
control = model.control(planar_field(spec, math.radians(135), 10.0))
solver = wr.SolverImplicit(model)
solver.relax(model.state(), control, max_iterations=1)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "build_and_first_step_s": t2 - t1, "module_hashing_s": hashing[0]}))
"""


def kernel_build_times() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, WARP_CACHE_PATH=cache)
        out = {}
        for label in ("cold", "warm"):
            proc = subprocess.run([sys.executable, "-c", _BUILD_SNIPPET], env=env, capture_output=True, text=True,
                                  check=True)
            out[label] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def time_single(n: int, device: str = "cpu") -> dict:
    """One cantilever solve at N; at N <= 200 on 3 instances (all kept alive), the median reported
    (an instance's time depends on where its arrays land in memory: N = 100, 0.95-1.35 ms)."""
    import warp_rods as wr
    from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field

    spec = CantileverSpec(segments=n)

    def instance():
        model = cantilever_model(spec, device=device)
        control = model.control(planar_field(spec, math.radians(135), 10.0, device))
        solver = wr.SolverImplicit(model)
        init, state = model.state(), model.state()
        solver.relax(state, control)

        def once():
            state.assign(init)
            return solver.relax(state, control)

        # the repeats of bench.error_vs_runtime, spread over >= 0.5 s (best of 3 left 0.96-1.49 ms at
        # N = 100 between runs of the same code: the machine slows down in bursts)
        wall, r = best_time(once, repeats=15 if n <= 200 else (3 if n <= 400 else 1), min_seconds=0.5)
        return wall, r, (model, solver, state, init)

    runs = [instance() for _ in range(3 if n <= 200 else 1)]
    wall, r, held = sorted(runs, key=lambda x: x[0])[len(runs) // 2]
    return {"segments": n, "wall_time_s": wall, "wall_time_s_instances": [x[0] for x in runs],
            "iterations": int(r.iterations[0]), "converged": r.converged,
            "residual": float(r.residual[0]), "tolerance": float(r.tolerance[0]),
            "time_per_iteration_s": wall / max(1, int(r.iterations[0])),
            "memory_bytes": warp_bytes(*held)}


def time_batch(count: int, n: int = 50, device: str = "cpu") -> dict:
    import warp_rods as wr
    from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field

    rng = np.random.default_rng(1)
    spec = CantileverSpec(segments=n)
    t0 = time.perf_counter()
    model = cantilever_model(spec, rod_count=count, device=device)
    phi_deg, loads = rng.uniform(10, 180, count), rng.uniform(0.5, 20, count)
    control = model.control(planar_field(spec, np.radians(phi_deg), loads, device))
    solver = wr.SolverImplicit(model)
    setup = time.perf_counter() - t0
    init, state = model.state(), model.state()
    solver.relax(state, control, max_iterations=1)  # warm-up: graph captured
    state.assign(init)
    t0 = time.perf_counter()
    r = solver.relax(state, control)
    wall = time.perf_counter() - t0
    # where the slowest rods are: iterations by field angle (a near-antiparallel field starts the
    # straight rod near a saddle, and its tip turns through almost 180°)
    bands = []
    for lo, hi in ((10, 90), (90, 150), (150, 170), (170, 178), (178, 180)):
        m = (phi_deg >= lo) & (phi_deg < hi)
        if m.any():
            bands.append({"phi_deg": [lo, hi], "rods": int(m.sum()), "iterations_median": float(np.median(r.iterations[m])),
                          "iterations_max": int(r.iterations[m].max())})
    return {"rods": count, "segments": n, "wall_time_s": wall, "rods_per_second": count / wall,
            "iterations_by_field_angle": bands,
            "setup_time_s": setup, "iterations_max": int(r.iterations.max()),
            "iterations_median": float(np.median(r.iterations)), "converged": int(np.count_nonzero(r.status_codes == 1)),
            "memory_bytes": warp_bytes(model, solver, state, init)}


def time_sharded(count: int, shards: int, n: int = 50) -> dict:
    """The same batch as :func:`time_batch`, split into ``shards`` models relaxed in threads."""
    import warp_rods as wr
    from warp_rods.rod.presets import CantileverSpec, planar_field

    rng = np.random.default_rng(1)
    spec = CantileverSpec(segments=n)
    phis, loads = np.radians(rng.uniform(10, 180, count)), rng.uniform(0.5, 20, count)
    t0 = time.perf_counter()
    b = wr.RodBuilder()
    sec = spec.section()
    for _ in range(count):
        b.add_rod(length=spec.length, segments=n, section=sec, youngs_modulus=spec.youngs_modulus,
                  magnetization=(0.0, 0.0, spec.magnetization))
    models = b.finalize_shards(shards)
    jobs, start = [], 0
    for m in models:
        sl = slice(start, start + m.rod_count)
        start += m.rod_count
        jobs.append((wr.SolverImplicit(m), m.state(), m.control(planar_field(spec, phis[sl], loads[sl]))))
    setup = time.perf_counter() - t0
    wr.relax_parallel([(s_, m.state(), c) for (s_, _, c), m in zip(jobs, models)], max_iterations=1)  # warm-up
    t0 = time.perf_counter()
    results = wr.relax_parallel(jobs)
    wall = time.perf_counter() - t0
    its = np.concatenate([r.iterations for r in results])
    return {"rods": count, "segments": n, "shards": shards, "wall_time_s": wall, "rods_per_second": count / wall,
            "setup_time_s": setup, "iterations_max": int(its.max()), "iterations_median": float(np.median(its)),
            "converged": int(sum(np.count_nonzero(r.status_codes == 1) for r in results))}


def plot(path, singles, batches):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    n = np.array([s["segments"] for s in singles])
    t = np.array([s["wall_time_s"] for s in singles])
    ti = np.array([s["time_per_iteration_s"] for s in singles])
    axes[0].loglog(n, t * 1e3, "o-", label="time to equilibrium")
    axes[0].loglog(n, ti * 1e3, "s--", label="time per iteration")
    axes[0].loglog(n, ti[0] * 1e3 * n / n[0], "k:", lw=0.8, label="∝ N")
    for s in singles:
        axes[0].annotate(str(s["iterations"]), (s["segments"], s["wall_time_s"] * 1e3), fontsize=7,
                         xytext=(3, 3), textcoords="offset points")
    axes[0].set_xlabel("segments N")
    axes[0].set_ylabel("wall time [ms]")
    axes[0].set_title("one rod (labels: iterations)", fontsize=10)
    axes[0].legend(fontsize=8)
    b = np.array([x["rods"] for x in batches])
    rps = np.array([x["rods_per_second"] for x in batches])
    axes[1].loglog(b, rps, "o-")
    axes[1].set_xlabel("rods in the batch (N = 50)")
    axes[1].set_ylabel("rods relaxed per second")
    axes[1].set_title("batch throughput", fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--device", default="cpu", help='Warp device for the N and batch sweeps, e.g. "cuda:0"')
    p.add_argument("--json", default=os.path.join(RESULTS, "scaling.json"))
    p.add_argument("--plot", default=os.path.join(RESULTS, "scaling.png"))
    args = p.parse_args(argv)
    segs = [25, 50, 100, 200, 400] if args.quick else [25, 50, 100, 200, 400, 800, 1000, 2000]
    sizes = [1, 16, 128, 1024] if args.quick else [1, 16, 128, 1024, 4096, 10000]
    from tqdm import tqdm

    from scenes.common import print_table

    build = kernel_build_times()
    info = machine_info()
    info["device"] = args.device
    print(f"machine: {info.get('cpu', '?')}, {info['cpu_count']} cores; warp {info['warp']}")
    print(f"kernel build (N = 20 cantilever set-up + first step): cold {build['cold']['build_and_first_step_s']:.2f} s, "
          f"warm {build['warm']['build_and_first_step_s']:.3f} s; import {build['warm']['import_s']:.2f} s")
    singles = [time_single(n, args.device) for n in tqdm(segs, desc="N sweep", unit="N")]
    print_table(["N", "time [ms]", "iterations", "per iteration [ms]", "residual", "memory [kB]"],
                [[s["segments"], f"{s['wall_time_s'] * 1e3:.2f}", s["iterations"],
                  f"{s['time_per_iteration_s'] * 1e3:.3f}", f"{s['residual']:.1e}", f"{s['memory_bytes'] / 1024:.0f}"]
                 for s in singles])
    batches = [time_batch(c, device=args.device) for c in tqdm(sizes, desc="batch sweep", unit="batch")]
    print_table(["rods", "time [s]", "rods/s", "set-up [s]", "iterations (median/max)", "converged", "memory [MB]"],
                [[b["rods"], f"{b['wall_time_s']:.3f}", f"{b['rods_per_second']:.0f}", f"{b['setup_time_s']:.2f}",
                  f"{b['iterations_median']:.0f}/{b['iterations_max']}", f"{b['converged']}/{b['rods']}",
                  f"{b['memory_bytes'] / 2**20:.1f}"] for b in batches])
    cores = (os.cpu_count() or 1) if args.device == "cpu" else 1  # threads help CPU kernels only
    sharded = [time_sharded(c, cores) for c in ([1024] if args.quick else [1024, 10000])] if cores > 1 else []
    if sharded:
        print(f"the same batches split into {cores} shards, one thread (core) each (warp_rods.relax_parallel):")
        print_table(["rods", "shards", "time [s]", "rods/s", "converged"],
                    [[b["rods"], b["shards"], f"{b['wall_time_s']:.3f}", f"{b['rods_per_second']:.0f}",
                      f"{b['converged']}/{b['rods']}"] for b in sharded])
    targets = []
    one = next((s for s in singles if s["segments"] == 100), None)
    if one:
        targets.append(("N=100 cantilever ≤ 10 ms", one["wall_time_s"] <= 0.01, f"{one['wall_time_s'] * 1e3:.2f} ms"))
    for rods, limit in ((1024, 5.0), (10000, 60.0)):
        b = next((x for x in batches if x["rods"] == rods), None)
        if b:
            targets.append((f"{rods} rods × N=50 ≤ {limit:g} s", b["wall_time_s"] <= limit,
                            f"{b['wall_time_s']:.2f} s (+ set-up {b['setup_time_s']:.2f} s)"))
    sh = next((x for x in sharded if x["rods"] == 10000), None)
    if sh:
        targets.append((f"10000 rods × N=50 sharded ({sh['shards']} threads) ≤ 5 s (issue #13)", sh["wall_time_s"] <= 5.0,
                        f"{sh['wall_time_s']:.2f} s"))
    its = [s["iterations"] for s in singles]
    if len(its) > 1:
        targets.append((f"iterations N={singles[0]['segments']}…{singles[-1]['segments']} max/min ≤ 1.5",
                        max(its) / min(its) <= 1.5, f"{min(its)}…{max(its)}"))
    print_table(["target", "holds", "measured"], [[t, "yes" if ok else "NO", m] for t, ok, m in targets])
    info["load_average"] = list(os.getloadavg())
    write_json(args.json, {"machine": info, "kernel_build": build, "single": singles, "batch": batches,
                           "batch_sharded": sharded,
                           "targets": [{"target": t, "holds": ok, "measured": m} for t, ok, m in targets]})
    plot(args.plot, singles, batches)
    print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Per-kernel profile of one implicit-solver iteration (and the parts of a whole relax).

    python -m bench.profile_step                 # N = 100 cantilever, φ = 135°, Λ = 10
    python -m bench.profile_step --segments 50 --rods 1024

Each launch of one recorded ``step()`` is captured alone 50 times as a Warp graph and replayed
(best of 5, process CPU time, so a loaded machine inflates it less than wall time); a kernel
launched several times per iteration is summed. The parts of a relax (the iterations' graph replays;
prepare and the final residual evaluation, "result", replayed graphs of their own; the host's
report) are timed by wrapping the solver's methods, for the fastest of 20 relaxes. Kernels measured alone run with warm caches:
their sum is a lower bound of the replay time measured inside a relax.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import time


def profile(segments: int = 100, rods: int = 1, repeats: int = 50) -> dict:
    import warp as wp

    import warp_rods as wr
    from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field

    spec = CantileverSpec(segments=segments)
    model = cantilever_model(spec, rod_count=rods)
    control = model.control(planar_field(spec, [math.radians(135.0)] * rods, [10.0] * rods))
    solver = wr.SolverImplicit(model)
    init, state = model.state(), model.state()
    solver.relax(state, control, max_iterations=3)  # mid-solve: every rod active, no probe
    recorded = []
    launch = wp.launch

    def spy(kernel, dim=None, inputs=(), outputs=(), device=None, **kw):
        recorded.append((kernel, dim, list(inputs), list(outputs), device))
        return launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device, **kw)

    from warp_rods.rod import launch as replay

    capturing = replay._capturing
    wp.launch = spy
    replay._capturing = lambda: True  # every launch through wp.launch (no replayed command bypasses the spy)
    try:
        solver.step(solver._work, control)
    finally:
        wp.launch = launch
        replay._capturing = capturing
    wp.synchronize()
    kernels: dict = collections.OrderedDict()
    for kernel, dim, ins, outs, dev in recorded:
        with wp.ScopedCapture(device=dev, force_module_load=False) as cap:
            for _ in range(repeats):
                launch(kernel, dim=dim, inputs=ins, outputs=outs, device=dev)
        best = float("inf")
        for _ in range(5):
            c0 = time.process_time()
            wp.capture_launch(cap.graph)
            best = min(best, time.process_time() - c0)
        kernels[kernel.key] = kernels.get(kernel.key, 0.0) + best / repeats

    # the parts of a whole relax from the straight rod
    # prepare and the final residual evaluation run through ``_run_captured`` (replays of graphs
    # recorded with the step's): each is timed as its own part, and its replay is not counted
    # among the iterations' graph replays
    parts = collections.defaultdict(float)
    inside = []
    run_captured = solver._run_captured

    def timed_captured(label, *a, **k):
        inside.append(label)
        t0 = time.perf_counter()
        try:
            return run_captured(label, *a, **k)
        finally:
            parts[label] += time.perf_counter() - t0
            inside.pop()

    solver._run_captured = timed_captured
    result = solver._result

    def timed_result(*a, **k):
        t0 = time.perf_counter()
        out = result(*a, **k)
        parts["report"] += time.perf_counter() - t0
        return out

    solver._result = timed_result
    replay = wp.capture_launch

    def timed_replay(graph):
        t0 = time.perf_counter()
        replay(graph)
        if not inside:
            parts["graph replays"] += time.perf_counter() - t0

    wp.capture_launch = timed_replay
    relax_time, best_parts, its = float("inf"), {}, 0
    try:
        for _ in range(20):
            parts.clear()
            state.assign(init)
            t0 = time.perf_counter()
            r = solver.relax(state, control)
            elapsed = time.perf_counter() - t0
            if elapsed < relax_time:  # the parts of the fastest relax (the machine is shared)
                relax_time, best_parts = elapsed, dict(parts)
            its = int(r.iterations.max())
    finally:
        wp.capture_launch = replay
        del solver._run_captured, solver._result  # the class's methods again
    return {
        "segments": segments, "rods": rods, "launches_per_iteration": len(recorded),
        "kernels_us": {k: v * 1e6 for k, v in kernels.items()},
        "kernel_sum_us": sum(kernels.values()) * 1e6,
        "relax_ms": relax_time * 1e3, "iterations": its,
        "parts_ms": {k: v * 1e3 for k, v in best_parts.items()},
        "load_average": list(os.getloadavg()),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=100)
    p.add_argument("--rods", type=int, default=1)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    out = profile(args.segments, args.rods)
    print(f"N = {out['segments']}, {out['rods']} rod(s): {out['launches_per_iteration']} launches per iteration, "
          f"kernels alone {out['kernel_sum_us']:.0f} µs per iteration (CPU time)")
    for k, v in sorted(out["kernels_us"].items(), key=lambda kv: -kv[1]):
        print(f"  {k:40s} {v:9.1f} µs  {100 * v / out['kernel_sum_us']:5.1f} %")
    print(f"relax {out['relax_ms']:.3f} ms ({out['iterations']} iterations): "
          + ", ".join(f"{k} {v:.3f} ms" for k, v in out["parts_ms"].items()))
    print(f"load average {out['load_average']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

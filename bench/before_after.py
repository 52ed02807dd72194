"""Before/after timing of the implicit solver, side by side in one run on the same machine.

    python -m bench.before_after --baseline /path/to/old/checkout [--rounds 2] [--json PATH]

Runs the same probe (the φ = 135°, Λ = 10 cantilever at several N: iterations, best-of wall and
process CPU time, tip-angle error; at N = 100 also the warm re-solve after a 1° field change) in a
fresh interpreter for the baseline source tree (``PYTHONPATH`` = that tree, its own kernel cache)
and for this one, alternating ``rounds`` times so that both see the same machine load; the best
of the rounds is reported. A baseline checkout: ``git archive <commit> | tar -x -C DIR``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

PROBE = r'''
import json, math, sys, time
import numpy as np
import warp as wp
wp.config.log_level = 0
import warp_rods as wr
from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field
import analytic
ref = float(analytic.tip_angle(math.radians(135.0), 10.0))
for n in [int(a) for a in sys.argv[1:]]:
    spec = CantileverSpec(segments=n)
    model = cantilever_model(spec)
    field = planar_field(spec, math.radians(135.0), 10.0)
    control = model.control(field)
    solver = wr.SolverImplicit(model)
    init, st = model.state(), model.state()
    solver.relax(st, control)
    walls, cpus = [], []
    # bench.error_vs_runtime's rule: >= 15 calls (3 above N = 200) spread over >= 0.5 s
    start = time.perf_counter()
    while len(walls) < (15 if n <= 200 else 3) or time.perf_counter() - start < 0.5:
        st.assign(init)
        t0, c0 = time.perf_counter(), time.process_time()
        res = solver.relax(st, control)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    t = st.tangent.numpy()[-1]
    row = {"segments": n, "iterations": int(res.iterations[0]), "wall_time_s": min(walls), "cpu_time_s": min(cpus),
           "tip_angle_error_deg": abs(math.degrees(math.atan2(t[1], t[0]) - ref)), "converged": bool(res.converged)}
    if n == 100:
        conv = model.state()
        conv.assign(st)
        b0 = field.params.numpy().copy()
        b1 = planar_field(spec, math.radians(136.0), 10.0).params.numpy()
        best, its = float("inf"), 0
        start, done = time.perf_counter(), 0
        while done < 50 or time.perf_counter() - start < 0.5:
            done += 1
            st.assign(conv)
            field.params.assign(b1)
            t0 = time.perf_counter()
            r = solver.relax(st, control)
            best = min(best, time.perf_counter() - t0)
            its = int(r.iterations[0])
            field.params.assign(b0)
        row.update(warm_resolve_time_s=best, warm_resolve_iterations=its)
    print("ROW " + json.dumps(row), flush=True)
'''


def run_side(tree: str, segments: list[int], cache: str) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=tree, WARP_CACHE_PATH=cache)
    proc = subprocess.run([sys.executable, "-c", PROBE, *map(str, segments)], env=env, cwd=tree, capture_output=True,
                          text=True, check=True)
    return [json.loads(line[4:]) for line in proc.stdout.splitlines() if line.startswith("ROW ")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--baseline", required=True, help="source tree of the baseline (a checkout of an older commit)")
    p.add_argument("--segments", type=int, nargs="+", default=[25, 50, 100, 200, 400, 800, 1000, 2000])
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    caches = {side: tempfile.mkdtemp(prefix=f"warp-cache-{side}-") for side in ("before", "after")}
    best: dict = {"before": {}, "after": {}}
    for _ in range(args.rounds):
        for side, tree in (("before", os.path.abspath(args.baseline)), ("after", here)):
            for row in run_side(tree, args.segments, caches[side]):
                old = best[side].get(row["segments"])
                if old is None or row["wall_time_s"] < old["wall_time_s"]:
                    best[side][row["segments"]] = row
    from scenes.common import print_table

    rows = []
    for n in args.segments:
        b, a = best["before"][n], best["after"][n]
        rows.append([n, b["iterations"], a["iterations"], f"{b['wall_time_s'] * 1e3:.2f}", f"{a['wall_time_s'] * 1e3:.2f}",
                     f"{b['wall_time_s'] / a['wall_time_s']:.2f}×", f"{b['tip_angle_error_deg']:.3e}",
                     f"{a['tip_angle_error_deg']:.3e}"])
    print_table(["N", "iterations before", "after", "time before [ms]", "after [ms]", "speed-up", "error before [deg]",
                 "after [deg]"], rows)
    b, a = best["before"].get(100), best["after"].get(100)
    if b and a and "warm_resolve_time_s" in a:
        print(f"warm re-solve after 1° (N = 100): {b['warm_resolve_time_s'] * 1e3:.2f} ms ({b['warm_resolve_iterations']} "
              f"iterations) -> {a['warm_resolve_time_s'] * 1e3:.2f} ms ({a['warm_resolve_iterations']} iterations)")
    for side in ("before", "after"):
        its = [r["iterations"] for r in best[side].values()]
        print(f"{side}: iterations {min(its)}…{max(its)} (max/min {max(its) / min(its):.2f})")
    out = {"baseline": os.path.abspath(args.baseline), "load_average": list(os.getloadavg()),
           "before": list(best["before"].values()), "after": list(best["after"].values())}
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Per-increment profile of the default navigation (phantom seed 0, aneurysm, uniform field).

    python -m bench.profile_navigation                       # this checkout: table + JSON
    python -m bench.profile_navigation --compare /tmp/base   # before (a checkout at BASE) / after, interleaved, best of 3
                                                             # (e.g. git archive f9d19fe | tar -x -C /tmp/base)

Three parts, on the default navigation (``scenes.navigate`` defaults):

* **full run**: the whole navigation to the target, increments per second as the scene's JSON
  ``frames_per_second`` (the first increment's graph capture included);

* **host** (wall time per increment, increments 4..(4 + ``--increments``)): ``Navigator.step`` split by
  wrapping its parts with ``perf_counter``: the controller's command (feedforward, closed-loop tip
  sensitivity: refactor, ∂g/∂B columns), the warm start, the solver's prepare, the graph replays
  (solver iterations), the relax's result, the insertion's clearance check, the per-increment
  record (wall and insertion forces), the rest;
* **kernels** (after ``--warm`` increments, ``--repeats`` increments relaxed without the graph, so
  the same launches run one by one): the run time of every kernel (the C call of Warp's CPU
  ``invoke``, without Python's argument packing), grouped by what launched it: per solver
  iteration the terms' evaluate / energy / limit_step (the collision check) / begin_step (the
  friction lag), the LDLᵀ solve and the solver's own kernels; per increment the host parts
  (refactor, ∂g/∂B columns, prepare, result, clearance check, record).

A benchmark, not a test: timings are noisy on a loaded machine (compare in one run).
Writes ``bench/results/profile_navigation.json``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def build():
    from warp_rods.navigation.cases import phantom_case, plan
    from warp_rods.navigation.navigator import Navigator
    from warp_rods.navigation.robot import GuidewireSpec, max_edge_for

    case = phantom_case(0, "aneurysm")
    route = plan(case, 0.3e-3)
    spec = GuidewireSpec(length=1.2 * route.length + 0.02, max_edge=max(max_edge_for(route.clearance), 1e-3))
    return Navigator(spec, case.lumen, case.inlet, route, case.target)


class Timers:
    def __init__(self):
        self.t = collections.defaultdict(float)
        self.n = collections.defaultdict(int)
        self._undo = []

    def wrap(self, obj, name, label):
        if not hasattr(obj, name):
            return
        orig = getattr(obj, name)
        t, n = self.t, self.n

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return orig(*a, **k)
            finally:
                t[label] += time.perf_counter() - t0
                n[label] += 1

        setattr(obj, name, timed)
        self._undo.append((obj, name, orig, name in vars(obj)))

    def undo(self):
        for obj, name, orig, own in reversed(self._undo):
            if own:
                setattr(obj, name, orig)
            else:
                delattr(obj, name)  # an instance's bound method: back to the class's
        self._undo.clear()


HOST_PARTS = [  # (label, parent)
    ("increment (Navigator.step)", None),
    ("command", "increment (Navigator.step)"),
    ("feedforward (controller.command)", "command"),
    ("tip sensitivity", "command"),
    ("refactor", "tip sensitivity"),
    ("dg/dB columns", "tip sensitivity"),
    ("advance", "increment (Navigator.step)"),
    ("warm start", "advance"),
    ("relax", "advance"),
    ("prepare", "relax"),
    ("graph replays (iterations)", "relax"),
    ("begin_relax", "relax"),
    ("result", "relax"),
    ("clearance check", "advance"),
    ("record", "increment (Navigator.step)"),
    ("wall forces", "record"),
    ("insertion force", "record"),
]


def host_profile(nav, increments: int) -> dict:
    import warp as wp

    import warp_rods.design.sensitivity as sens
    import warp_rods.navigation.closedloop as cl
    import warp_rods.navigation.record as rec

    ins = nav.insertion
    solver = ins.solver
    for _ in range(3):
        nav.step()
    it0 = ins.total_iterations
    tm = Timers()
    tm.wrap(nav, "step", "increment (Navigator.step)")
    tm.wrap(nav, "_command", "command")
    tm.wrap(nav.controller, "command", "feedforward (controller.command)")
    tm.wrap(cl, "tip_sensitivity", "tip sensitivity")
    tm.wrap(sens, "refactor", "refactor")
    tm.wrap(sens, "uniform_field_columns", "dg/dB columns")
    tm.wrap(ins, "advance", "advance")
    tm.wrap(ins, "_warm_start", "warm start")
    tm.wrap(solver, "relax", "relax")
    tm.wrap(solver, "prepare", "prepare")
    tm.wrap(wp, "capture_launch", "graph replays (iterations)")
    tm.wrap(ins.contact, "begin_relax", "begin_relax")
    tm.wrap(solver, "_result", "result")
    tm.wrap(ins, "clearance", "clearance check")
    tm.wrap(nav, "_record", "record")
    tm.wrap(rec, "wall_forces", "wall forces")
    tm.wrap(rec, "insertion_force", "insertion force")
    n = 0
    try:
        while not nav.done and n < increments:
            nav.step()
            n += 1
    finally:
        tm.undo()
    its = ins.total_iterations - it0
    # the warm start's own clearance check is inside "warm start" too: count it there only
    rows = {}
    for label, parent in HOST_PARTS:
        rows[label] = {"ms_per_increment": 1e3 * tm.t[label] / max(n, 1), "calls": tm.n[label], "parent": parent}
    total = tm.t["increment (Navigator.step)"]
    return {"increments": n, "iterations": its, "iterations_per_increment": its / max(n, 1),
            "ms_per_increment": 1e3 * total / max(n, 1), "increments_per_s": n / max(total, 1e-12),
            "ms_per_iteration_replay": 1e3 * tm.t["graph replays (iterations)"] / max(tm.n["graph replays (iterations)"], 1),
            "parts": rows}


def kernel_profile(nav, increments: int) -> dict:
    """Kernel run times (the C call of every CPU launch, ``warp``'s ``invoke``) over ``increments``
    increments relaxed without the graph (the same launches, one by one), tagged by the term
    method or host part that launched them: per solver iteration for the solver's step, per
    increment for the rest."""
    import warp as wp
    import warp._src.context as ctx

    import warp_rods.design.sensitivity as sens
    import warp_rods.navigation.record as rec

    ins = nav.insertion
    solver = ins.solver
    terms = solver._terms(ins.control)
    tag = ["host: other"]
    acc = collections.defaultdict(float)
    invoke = ctx.invoke

    def timed_invoke(kernel, hooks, params, adjoint):
        c0 = time.perf_counter()
        try:
            return invoke(kernel, hooks, params, adjoint)
        finally:
            key = "LDLT solve" if kernel.key.startswith("ldlt_solve") and tag[0].startswith("step") else tag[0]
            acc[(key, kernel.key)] += time.perf_counter() - c0

    undo = []

    def tagging(obj, name, label):
        orig = getattr(obj, name)
        own = name in vars(obj)

        def tagged(*a, **k):
            old = tag[0]
            tag[0] = label(old) if callable(label) else label
            try:
                return orig(*a, **k)
            finally:
                tag[0] = old

        setattr(obj, name, tagged)
        undo.append((obj, name, orig, own))

    for term in terms:
        for meth in ("begin_step", "evaluate", "energy", "limit_step"):
            tagging(term, meth, lambda old, _l=f"{term.name}.{meth}": (f"step: {_l}" if old.startswith("step")
                                                                         else f"{old} / {_l}"))
    tagging(solver, "step", "step: solver")
    tagging(solver, "prepare", "host: prepare")
    tagging(solver, "_result", "host: result")
    tagging(solver, "apply_base", "host: prepare (carry check)")
    tagging(sens, "refactor", "host: refactor")
    tagging(sens, "uniform_field_columns", "host: dg/dB columns")
    tagging(ins, "clearance", "host: clearance check")
    tagging(rec, "wall_forces", "host: wall forces")
    tagging(rec, "insertion_force", "host: insertion force")
    solver.use_graph = False
    it0 = ins.total_iterations
    ctx.invoke = timed_invoke
    n = 0
    try:
        while not nav.done and n < increments:
            nav.step()
            n += 1
    finally:
        ctx.invoke = invoke
        for obj, name, orig, own in reversed(undo):
            if own:
                setattr(obj, name, orig)
            else:
                delattr(obj, name)
        solver.use_graph = True
    its = ins.total_iterations - it0
    groups = collections.OrderedDict()
    for (label, kernel), t in sorted(acc.items(), key=lambda kv: -kv[1]):
        per_it = label.startswith("step") or label == "LDLT solve"
        row = groups.setdefault(label, {"ms": 0.0, "per": "iteration" if per_it else "increment", "kernels": {}})
        v = 1e3 * t / (its if per_it else n)
        row["ms"] += v
        row["kernels"][kernel] = row["kernels"].get(kernel, 0.0) + v
    c = ins.contact
    per_iteration = sum(r["ms"] for r in groups.values() if r["per"] == "iteration")
    host = sum(r["ms"] for r in groups.values() if r["per"] == "increment")
    return {"increments": n, "iterations": its, "contact_samples": int(c.sample_count),
            "per_iteration_ms": per_iteration, "host_kernels_per_increment_ms": host, "groups": groups}


def full_run() -> dict:
    """The whole default navigation as ``scenes.navigate`` times it (its JSON's frames_per_second:
    increments over the navigator's wall time, the first increment's graph capture included)."""
    nav = build()
    res = nav.run()
    return {"steps": res.steps, "wall_time_s": res.wall_time_s, "frames_per_second": res.steps / res.wall_time_s,
            "iterations": res.iterations, "iterations_per_step": res.iterations / max(res.steps, 1),
            "outcome": res.outcome, "max_penetration_m": res.max_penetration}


def run(warm: int, increments: int, repeats: int) -> dict:
    import warp as wp

    wp.config.quiet = True
    full = full_run()
    t0 = time.perf_counter()
    nav = build()
    setup = time.perf_counter() - t0
    host = host_profile(nav, increments)
    nav2 = build()
    for _ in range(warm):
        nav2.step()
    kern = kernel_profile(nav2, repeats)
    import warp_rods

    return {"package": os.path.dirname(warp_rods.__file__), "setup_s": setup, "full_run": full, "host": host,
            "kernels": kern}


def print_profile(p: dict, label: str = "") -> None:
    h, k, f = p["host"], p["kernels"], p["full_run"]
    print(f"== {label or p['package']}")
    print(f"full run: {f['steps']} increments in {f['wall_time_s']:.2f} s = {f['frames_per_second']:.1f}/s "
          f"(frames_per_second), {f['iterations_per_step']:.2f} iterations/increment, {f['outcome']}")
    print(f"increments {h['increments']}: {h['ms_per_increment']:.2f} ms/increment = {h['increments_per_s']:.1f}/s, "
          f"{h['iterations_per_increment']:.2f} iterations/increment, replay {h['ms_per_iteration_replay']:.3f} ms/iteration")
    for name, r in h["parts"].items():
        depth = 0
        par = r["parent"]
        while par is not None:
            depth += 1
            par = h["parts"][par]["parent"]
        print(f"  {'  ' * depth}{name:<{40 - 2 * depth}} {r['ms_per_increment']:8.3f} ms  ({r['calls']} calls)")
    print(f"kernel run times ({k['increments']} increments, {k['iterations']} iterations, {k['contact_samples']} "
          f"contact samples): {k['per_iteration_ms']:.3f} ms per iteration, "
          f"{k['host_kernels_per_increment_ms']:.3f} ms per increment outside the iterations")
    for name, r in sorted(k["groups"].items(), key=lambda kv: (kv[1]["per"], -kv[1]["ms"])):
        print(f"  {name:<44} {r['ms']:8.4f} ms/{r['per']:<9}  " + ", ".join(f"{kk} {v:.4f}" for kk, v in r["kernels"].items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--warm", type=int, default=30, help="increments before the kernel profile")
    ap.add_argument("--increments", type=int, default=60, help="increments of the host profile")
    ap.add_argument("--repeats", type=int, default=15, help="increments of the kernel profile")
    ap.add_argument("--compare", metavar="BASE", default=None,
                    help="a checkout of the base: run it and this one alternately (best of --rounds)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--output", default=os.path.join(HERE, "results", "profile_navigation.json"))
    a = ap.parse_args(argv)
    if a.raw:
        print(json.dumps(run(a.warm, a.increments, a.repeats)))
        return 0
    if a.compare is None:
        p = run(a.warm, a.increments, a.repeats)
        print_profile(p)
        out = {"after": p}
    else:
        root = os.path.dirname(HERE)
        runs = {"before": [], "after": []}
        for _ in range(a.rounds):
            for label, path in (("before", os.path.abspath(a.compare)), ("after", root)):
                env = dict(os.environ, PYTHONPATH=path)
                cmd = [sys.executable, os.path.abspath(__file__), "--raw", "--warm", str(a.warm),
                       "--increments", str(a.increments), "--repeats", str(a.repeats)]
                r = subprocess.run(cmd, env=env, cwd=path, capture_output=True, text=True, check=True)
                runs[label].append(json.loads(r.stdout.strip().splitlines()[-1]))
        out = {}
        for label, ps in runs.items():
            # best of the rounds, each part on its own
            best = dict(min(ps, key=lambda p: p["host"]["ms_per_increment"]))
            best["kernels"] = min(ps, key=lambda p: p["kernels"]["per_iteration_ms"])["kernels"]
            best["full_run"] = max(ps, key=lambda p: p["full_run"]["frames_per_second"])["full_run"]
            best["rounds_ms_per_increment"] = [p["host"]["ms_per_increment"] for p in ps]
            best["rounds_full_run_fps"] = [p["full_run"]["frames_per_second"] for p in ps]
            out[label] = best
            print_profile(best, label)
        hb, ha = out["before"]["host"], out["after"]["host"]
        fb, fa = out["before"]["full_run"], out["after"]["full_run"]
        print(f"\nincrements 4..{3 + ha['increments']}: before {hb['ms_per_increment']:.2f} ms/increment "
              f"({hb['increments_per_s']:.1f}/s) -> after {ha['ms_per_increment']:.2f} ms/increment "
              f"({ha['increments_per_s']:.1f}/s)")
        print(f"full run (frames_per_second, best of {a.rounds}): before {fb['frames_per_second']:.1f}/s -> after "
              f"{fa['frames_per_second']:.1f}/s")
    os.makedirs(os.path.dirname(a.output), exist_ok=True)
    with open(a.output, "w") as f:
        json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

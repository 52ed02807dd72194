"""Error against run time: the planar magnetic cantilever solved by our solvers and the peers, in
the same process on the same machine, against the closed form (``analytic``).

    python -m bench.error_vs_runtime                 # full table, JSON and PNG in bench/results/
    python -m bench.error_vs_runtime --quick         # N ≤ 100, two cases

Solvers:
* ``warp_rods implicit``: SolverImplicit (damped Newton, banded LDLᵀ in Warp, graph replay), tol 1e-8.
* ``warp_rods FIRE``: SolverExplicit (explicit FIRE at half the stability limit), tol 1e-8.
* ``PyElastica (shifted clamp)`` / ``PyElastica (default clamp)``: explicit Cosserat rods with the
  magnetic torque as a forcing class, largest stable dt, fastest-settling damping, stopped by a
  residual test (bench/peers/pyelastica_cantilever.py). The default clamp fixes the first element
  (first order); the shifted one puts the clamp at s = 0 (second order).
* ``scipy solve_bvp``: the planar ODE θ'' + Λ sin(φ − θ) = 0 at several tolerances (points are
  labelled by tolerance instead of N).
Times are wall-clock after a warm-up (Warp kernels built/loaded, numba JIT compiled); Warp's
kernel build time is reported separately. Memory: bytes of the Warp arrays a solve holds for our
solvers; Python-heap peak (tracemalloc) during the solve for the peers, from a separate run (a run
under tracemalloc is not timed: it slows Python code down). Sub-second solves are timed as the best
of repeated calls spread over at least 0.5 s (this shared VM slows down in bursts).
"""

from __future__ import annotations

import argparse
import math
import os
import time
import tracemalloc

import numpy as np

from bench.common import best_time, machine_info, warp_bytes, write_json

CASES = [(90.0, 5.0), (135.0, 10.0), (179.9, 4.0), (45.0, 30.0)]
SEGMENTS = [25, 50, 100, 200, 400, 800]
#: the implicit solver also runs these (iteration count flat in N)
IMPLICIT_EXTRA_SEGMENTS = [1000, 2000]
RESULTS = os.path.join(os.path.dirname(__file__), "results")


def reference(phi, load):
    import analytic

    th = float(analytic.tip_angle(phi, load))
    dx, dy = (float(v) for v in analytic.tip_position(phi, load))
    return th, np.array([dx, dy])


def run_ours(kind, phi, load, n, ref, max_steps):
    """Our solver on one case. The implicit solver at N <= 200 is timed on 3 instances (model and
    solver built anew, all kept alive) and the median instance reported: the time of one instance
    depends on where its arrays land in memory (N = 100: 0.95-1.35 ms between instances of the same
    code, each steady within itself)."""
    import warp_rods as wr
    from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field

    spec = CantileverSpec(segments=n)

    def instance():
        t0 = time.perf_counter()
        model = cantilever_model(spec)
        control = model.control(planar_field(spec, phi, load))
        if kind == "implicit":
            solver = wr.SolverImplicit(model)
            relax = lambda st: solver.relax(st, control)  # noqa: E731
        else:
            solver = wr.SolverExplicit(model)
            relax = lambda st: solver.relax(st, control, max_iterations=max_steps)  # noqa: E731
        init = model.state()
        state = model.state()
        relax(state)  # warm-up: kernels built or loaded, graph captured
        setup = time.perf_counter() - t0

        def once():
            state.assign(init)
            return relax(state)

        # implicit: best of >= 15 (3 above N = 200) calls spread over >= 0.5 s (the machine slows down in bursts)
        wall, result = best_time(once, repeats=(15 if n <= 200 else 3) if kind == "implicit" else 1,
                                 min_seconds=0.5 if kind == "implicit" else 0.0)
        warm = warm_resolve(solver, model, control, state, spec, phi, load) if kind == "implicit" else {}
        return dict(model=model, control=control, solver=solver, state=state, init=init, setup=setup, wall=wall,
                    result=result, warm=warm)

    runs = [instance() for _ in range(3 if kind == "implicit" and n <= 200 else 1)]
    by_time = sorted(runs, key=lambda r: r["wall"])
    pick = by_time[len(by_time) // 2]
    model, solver, state, init, result = pick["model"], pick["solver"], pick["state"], pick["init"], pick["result"]
    wall, setup = pick["wall"], runs[0]["setup"]
    warm = {}
    if kind == "implicit":
        warm_times = sorted(r["warm"]["warm_resolve_time_s"] for r in runs)
        warm = dict(pick["warm"], warm_resolve_time_s=warm_times[len(warm_times) // 2],
                    warm_resolve_time_s_instances=[r["warm"]["warm_resolve_time_s"] for r in runs])
    t = state.tangent.numpy()[-1]
    angle = math.atan2(t[1], t[0])
    tip = state.x.numpy()[-1, :2] / spec.length
    return {**warm,
        "wall_time_s": wall,
        "wall_time_s_instances": [r["wall"] for r in runs],
        "iterations": int(result.iterations[0]),
        "converged": bool(result.converged),
        "residual": float(result.residual[0]),
        "tip_angle_error_deg": abs(math.degrees(angle - ref[0])),
        "tip_position_error_L": float(np.linalg.norm(tip - ref[1])),
        "memory_bytes": warp_bytes(model, solver, state, init),
        "setup_time_s": setup,
    }


def warm_resolve(solver, model, control, state, spec, phi, load):
    """Re-solve from the converged ``state`` after the field turned by 1° (steering): best of at
    least 50 calls spread over >= 0.5 s (a sub-millisecond solve: 15 repeats left a 0.44-0.60 ms
    spread between runs on an idle machine, which slows down in bursts)."""
    from warp_rods.rod.presets import planar_field

    field = control.field
    b0 = field.params.numpy().copy()
    b1 = planar_field(spec, phi + math.radians(1.0), load).params.numpy()
    converged = model.state()
    converged.assign(state)
    best, its = float("inf"), 0
    start, done = time.perf_counter(), 0
    while done < 50 or time.perf_counter() - start < 0.5:
        done += 1
        state.assign(converged)
        field.params.assign(b1)
        t0 = time.perf_counter()
        r = solver.relax(state, control)
        best = min(best, time.perf_counter() - t0)
        its = int(r.iterations[0])
        field.params.assign(b0)
    state.assign(converged)
    return {"warm_resolve_time_s": best, "warm_resolve_iterations": its}


def run_pyelastica(clamp, phi, load, n, ref, max_time):
    from bench.peers.pyelastica_cantilever import solve_pyelastica
    from warp_rods.rod.builder import DEFAULT_DENSITY
    from warp_rods.rod.presets import DEFAULT_LENGTH, DEFAULT_MAGNETIZATION, DEFAULT_RADIUS, DEFAULT_YOUNGS_MODULUS

    def solve():
        return solve_pyelastica(phi, load, n, clamp=clamp, max_time=max_time, length=DEFAULT_LENGTH,
                                radius=DEFAULT_RADIUS, youngs_modulus=DEFAULT_YOUNGS_MODULUS,
                                magnetization=DEFAULT_MAGNETIZATION, density=DEFAULT_DENSITY)

    out = solve()  # timed without tracemalloc (it slows Python code down); the memory from a second run
    tracemalloc.start()
    solve()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    tip = np.asarray(out["tip_position_over_L"])[:2]
    return {
        "wall_time_s": float(out["wall_time_s"]),
        "iterations": int(out["steps"]),
        "converged": bool(out["converged"]),
        "residual": float(out["residual"]),
        "tip_angle_error_deg": abs(math.degrees(out["tip_angle"] - ref[0])),
        "tip_position_error_L": float(np.linalg.norm(tip - ref[1])),
        "memory_bytes": int(peak),
        "dt": float(out.get("dt", float("nan"))),
    }


def planar_ode(phi, load):
    """(f, jac, bc) of the planar elastica θ'' = −Λ sin(φ − θ), x' = cos θ, y' = sin θ (y = [θ, θ', x,
    y]; clamped at s = 0, free at s = 1) for scipy's solve_bvp, with the analytic Jacobian."""

    def f(_s, y):
        return np.vstack([y[1], -load * np.sin(phi - y[0]), np.cos(y[0]), np.sin(y[0])])

    def jac(_s, y):
        j = np.zeros((4, 4, y.shape[1]))
        j[0, 1] = 1.0
        j[1, 0] = load * np.cos(phi - y[0])
        j[2, 0] = -np.sin(y[0])
        j[3, 0] = np.cos(y[0])
        return j

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    return f, jac, bc


def solve_bvp_planar(phi, load, tol):
    """scipy solve_bvp seeded with the small-load shape (amplitude capped at φ; half of φ near the
    antiparallel case, so it lands on the buckled branch): what a user would write for the planar
    problem."""
    from scipy.integrate import solve_bvp

    s = np.linspace(0.0, 1.0, 11)
    amp = min(0.5 * load * math.sin(phi), phi) if phi < math.radians(170) else 0.5 * phi
    th = amp * (2 * s - s * s)
    y0 = np.vstack([th, amp * (2 - 2 * s), s, np.zeros_like(s)])
    f, jac, bc = planar_ode(phi, load)
    return solve_bvp(f, bc, s, y0, fun_jac=jac, tol=tol, max_nodes=100_000)


def solve_bvp_seeded(phi, load, tol, nodes: int = 101):
    """scipy solve_bvp started from the closed-form shape itself (θ(s), θ'(s), x, y on ``nodes``
    points, ``analytic.elastica.centerline``, computed outside the timed call): the best start a
    user could give it, so the comparison does not favour a cold start. Returns the timed call."""
    from scipy.integrate import solve_bvp

    from analytic.elastica import centerline

    xy, th = centerline(phi, load, num_points=nodes)
    s = np.linspace(0.0, 1.0, nodes)
    y0 = np.vstack([th, np.gradient(th, s), xy[:, 0], xy[:, 1]])
    f, jac, bc = planar_ode(phi, load)
    return lambda: solve_bvp(f, bc, s, y0, fun_jac=jac, tol=tol, max_nodes=100_000)


def run_bvp(phi, load, tol, ref, seeded: bool = False):
    call = solve_bvp_seeded(phi, load, tol) if seeded else (lambda: solve_bvp_planar(phi, load, tol))
    call()  # warm-up
    # timed without tracemalloc (it slows Python code down: it had inflated these rows), the same
    # best-of rule as ours; the memory from one more call under tracemalloc
    wall, out = best_time(call, repeats=3, min_seconds=0.5)
    tracemalloc.start()
    call()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    yb = out.y[:, -1]
    return {
        "wall_time_s": wall,
        "iterations": int(out.x.size),
        "converged": bool(out.status == 0),
        "residual": float(np.max(out.rms_residuals)) if out.rms_residuals.size else float("nan"),
        "tip_angle_error_deg": abs(math.degrees(yb[0] - ref[0])),
        "tip_position_error_L": float(np.linalg.norm(yb[2:4] - ref[1])),
        "memory_bytes": int(peak),
    }


def plot(path, rows, cases):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    solvers = sorted({r["solver"] for r in rows})
    fig, axes = plt.subplots(1, len(cases), figsize=(4.6 * len(cases), 4.2), squeeze=False)
    markers = dict(zip(solvers, "osD^vx*"))
    for ax, (phi, load) in zip(axes[0], cases):
        for s in solvers:
            pts = [r for r in rows if r["solver"] == s and r["phi_deg"] == phi and r["load"] == load
                   and r["tip_angle_error_deg"] > 0]
            if not pts:
                continue
            pts.sort(key=lambda r: r["wall_time_s"])
            ax.loglog([p["wall_time_s"] for p in pts], [p["tip_angle_error_deg"] for p in pts],
                      marker=markers[s], ms=5, lw=1, label=s)
            for p in pts:
                ax.annotate(p["label"], (p["wall_time_s"], p["tip_angle_error_deg"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
        ax.set_title(f"φ = {phi:g}°, Λ = {load:g}", fontsize=10)
        ax.set_xlabel("wall time to equilibrium [s]")
        ax.set_ylabel("tip-angle error [deg]")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="N <= 100 and two cases")
    p.add_argument("--segments", type=int, nargs="+", default=None)
    p.add_argument("--peer-max-segments", type=int, default=100, help="largest N run with PyElastica")
    p.add_argument("--fire-max-segments", type=int, default=100, help="largest N run with FIRE")
    p.add_argument("--no-pyelastica", action="store_true")
    p.add_argument("--json", default=os.path.join(RESULTS, "error_vs_runtime.json"))
    p.add_argument("--plot", default=os.path.join(RESULTS, "error_vs_runtime.png"))
    args = p.parse_args(argv)
    cases = CASES[:2] if args.quick else CASES
    segs = args.segments or ([25, 50, 100] if args.quick else SEGMENTS)

    have_pe = not args.no_pyelastica
    if have_pe:
        try:
            import bench.peers.pyelastica_cantilever  # noqa: F401
            import elastica  # noqa: F401
        except ImportError as exc:
            print(f"PyElastica not available ({exc}); install the peers with: pip install -e '.[bench]'")
            have_pe = False

    import warp as wp

    t0 = time.perf_counter()
    import warp_rods  # noqa: F401

    wp.init()
    info = machine_info()
    print(f"machine: {info.get('cpu', '?')}, {info['cpu_count']} cores; warp {info['warp']}")

    rows = []
    from tqdm import tqdm

    jobs = []
    for phi, load in cases:
        for n in segs + ([] if args.quick or args.segments else IMPLICIT_EXTRA_SEGMENTS):
            jobs.append(("warp_rods implicit", phi, load, n))
            if n <= args.fire_max_segments:
                jobs.append(("warp_rods FIRE", phi, load, n))
            if have_pe and n <= args.peer_max_segments:
                jobs.append(("PyElastica (shifted clamp)", phi, load, n))
                if n <= min(args.peer_max_segments, 50):
                    jobs.append(("PyElastica (default clamp)", phi, load, n))
        for tol in (1e-3, 1e-5, 1e-7, 1e-9):
            jobs.append(("scipy solve_bvp", phi, load, tol))
        jobs.append(("scipy solve_bvp (closed-form start)", phi, load, 1e-6))
    for name, phi, load, n in tqdm(jobs, desc="benchmark", unit="run"):
        ref = reference(math.radians(phi), load)
        ph = math.radians(phi)
        if name == "warp_rods implicit":
            r = run_ours("implicit", ph, load, n, ref, None)
        elif name == "warp_rods FIRE":
            r = run_ours("explicit", ph, load, n, ref, 3_000_000)
        elif name.startswith("PyElastica"):
            r = run_pyelastica("shifted" if "shifted" in name else "default", ph, load, n, ref, max_time=None)
        else:
            r = run_bvp(ph, load, n, ref, seeded="closed-form" in name)
        bvp = name.startswith("scipy solve_bvp")
        label = f"tol {n:g}" if bvp else f"N={n}"
        rows.append({"solver": name, "phi_deg": phi, "load": load, "segments": None if bvp else n,
                     "label": label, **r})
    total = time.perf_counter() - t0

    from scenes.common import print_table

    print_table(["solver", "phi", "load", "N/tol", "time [ms]", "iters/steps", "angle err [deg]", "pos err [L]",
                 "residual", "memory [kB]", "ok"],
                [[r["solver"], r["phi_deg"], r["load"], r["label"], f"{r['wall_time_s'] * 1e3:.2f}", r["iterations"],
                  f"{r['tip_angle_error_deg']:.2e}", f"{r['tip_position_error_L']:.2e}", f"{r['residual']:.1e}",
                  f"{r['memory_bytes'] / 1024:.0f}", "yes" if r["converged"] else "NO"] for r in rows])

    # targets (issue: error against run time)
    def pick(solver, phi, load, n):
        for r in rows:
            if r["solver"] == solver and r["phi_deg"] == phi and r["load"] == load and r["segments"] == n:
                return r
        return None

    targets = []
    ours = pick("warp_rods implicit", 135.0, 10.0, 100)
    if ours:
        targets.append(("N=100, φ=135°, Λ=10 in ≤ 1.5 ms (issue #13; #6: ≤ 10 ms)", ours["wall_time_s"] <= 0.0015,
                        f"{ours['wall_time_s'] * 1e3:.2f} ms, {ours['iterations']} iterations"))
        bvp3 = [r for r in rows if r["solver"] == "scipy solve_bvp" and r["phi_deg"] == 135.0 and r["load"] == 10.0
                and r["label"] == "tol 0.001"]
        if bvp3:
            ratio = bvp3[0]["wall_time_s"] / ours["wall_time_s"]
            targets.append(("faster than solve_bvp at tol 1e-3 (ratio solve_bvp / ours)", ratio > 1.0,
                            f"{ratio:.2f}× ({bvp3[0]['wall_time_s'] * 1e3:.2f} ms vs {ours['wall_time_s'] * 1e3:.2f} ms)"))
        seeded = [r for r in rows if r["solver"] == "scipy solve_bvp (closed-form start)" and r["phi_deg"] == 135.0
                  and r["load"] == 10.0]
        if seeded:
            ratio = seeded[0]["wall_time_s"] / ours["wall_time_s"]
            targets.append(("faster than solve_bvp from the closed-form shape (101 nodes, tol 1e-6; ratio solve_bvp / ours)",
                            ratio > 1.0, f"{ratio:.2f}× ({seeded[0]['wall_time_s'] * 1e3:.2f} ms vs "
                                         f"{ours['wall_time_s'] * 1e3:.2f} ms)"))
        if "warm_resolve_time_s" in ours:
            targets.append(("warm re-solve after a 1° field change ≤ 0.5 ms", ours["warm_resolve_time_s"] <= 0.0005,
                            f"{ours['warm_resolve_time_s'] * 1e3:.2f} ms, {ours['warm_resolve_iterations']} iterations"))
    for phi, load in cases:
        its = [r["iterations"] for r in rows if r["solver"] == "warp_rods implicit" and r["phi_deg"] == phi
               and r["load"] == load]
        if len(its) > 1:
            ns = sorted(r["segments"] for r in rows if r["solver"] == "warp_rods implicit" and r["phi_deg"] == phi)
            targets.append((f"iterations N={ns[0]}…{ns[-1]} max/min ≤ 1.5 (φ={phi:g}°, Λ={load:g})",
                            max(its) / min(its) <= 1.5, f"{min(its)}…{max(its)} ({max(its) / min(its):.2f})"))
    if ours:
        targets.append(("N=100 tip-angle error ≤ 0.01°", ours["tip_angle_error_deg"] <= 0.01,
                        f"{ours['tip_angle_error_deg']:.2e}°"))
        pe = pick("PyElastica (shifted clamp)", 135.0, 10.0, 100)
        if pe:
            ratio = pe["wall_time_s"] / ours["wall_time_s"]
            targets.append(("≥ 300× faster than PyElastica at N=100, lower error",
                            ratio >= 300 and ours["tip_angle_error_deg"] < pe["tip_angle_error_deg"],
                            f"{ratio:.0f}×, error {ours['tip_angle_error_deg']:.1e}° vs {pe['tip_angle_error_deg']:.1e}°"))
        bvp = [r for r in rows if r["solver"] == "scipy solve_bvp" and r["phi_deg"] == 135.0 and r["load"] == 10.0]
        if bvp:
            best = min((r for r in bvp if r["tip_angle_error_deg"] <= 0.01), key=lambda r: r["wall_time_s"], default=None)
            if best:
                ratio = ours["wall_time_s"] / best["wall_time_s"]
                targets.append(("within 3× of solve_bvp (at ≤ 0.01°)", ratio <= 3.0,
                                f"{ratio:.2f}× ({best['wall_time_s'] * 1e3:.2f} ms at {best['label']})"))
    near = pick("warp_rods implicit", 179.9, 4.0, 100)
    if near:
        targets.append(("near bifurcation (φ=179.9°, Λ=4, N=100) ≤ 50 ms", near["wall_time_s"] <= 0.050,
                        f"{near['wall_time_s'] * 1e3:.2f} ms, {near['iterations']} iterations"))
    print()
    print_table(["target", "holds", "measured"], [[t, "yes" if ok else "NO", m] for t, ok, m in targets])
    print(f"\ntotal benchmark time {total:.1f} s")
    info["load_average"] = list(os.getloadavg())
    write_json(args.json, {"machine": info, "rows": rows,
                           "targets": [{"target": t, "holds": ok, "measured": m} for t, ok, m in targets]})
    plot(args.plot, rows, cases)
    print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

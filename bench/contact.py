"""Contact benchmark (issue 10, Speed): an N = 200 cantilever sagging under its weight onto the
floor of a straight tube meshed with 35,000 wall triangles (≥ 20 samples in contact), relaxed with
the implicit solver; iterations to converge, and the contact term's cost per iteration against the
bend–twist term's (kernels timed after warm-up).

    python -m bench.contact [--segments 200] [--friction 0.0] [--json bench/results/contact.json]
    python -m bench.contact --friction 0.1 --json bench/results/contact_friction.json

Per iteration (timed as the solver runs it: the launches recorded in a graph, replayed; also
launched one by one from Python) the solver calls, for bend–twist: evaluate (energy, gradient, Hessian band) and
energy (trial); for contact: begin_step (lagged normal force, friction only), evaluate,
limit_step (continuous collision check) and energy (trial, with the crossing check).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import warp_rods as wr  # noqa: E402
from bench.common import machine_info  # noqa: E402
from warp_rods.terms import Assembly, default_terms  # noqa: E402
from warp_rods.terms.bend_twist import BendTwistTerm  # noqa: E402
from warp_rods.terms.contact import ContactTerm  # noqa: E402
from warp_rods.vessels import Lumen  # noqa: E402

L = 0.0246
R = 0.4e-3


def tube_lumen(radius, x0, x1, sections, rings) -> Lumen:
    from _contact_meshes import tube

    t = tube(radius, x0, x1, sections=sections, rings=rings)
    return Lumen.from_arrays(t.vertices, t.faces, cap_faces=t.cap_faces)


def time_calls(fns: dict, repeats: int, rounds: int = 7) -> dict:
    """Best mean time per call [s] of each function, measured in alternating rounds (the machine
    is shared: interleaving exposes every function to the same load, the minimum rejects bursts)."""
    for fn in fns.values():
        fn()
    wp.synchronize()
    best = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(repeats):
                fn()
            wp.synchronize()
            best[k] = min(best[k], (time.perf_counter() - t0) / repeats)
    return best


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=200)
    p.add_argument("--friction", type=float, default=0.0)
    p.add_argument("--sections", type=int, default=100)
    p.add_argument("--rings", type=int, default=175)
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--json", default="bench/results/contact.json")
    args = p.parse_args(argv)

    lumen = tube_lumen(2e-3, -0.01, L + 0.01, args.sections, args.rings)
    wall_faces = int(np.count_nonzero(~lumen.cap_faces))
    b = wr.RodBuilder()
    b.set_gravity((0.0, 0.0, -9.81))
    b.add_rod(length=L, segments=args.segments, section=wr.CircularSection(R), youngs_modulus=909e3)
    model = b.finalize()
    control = model.control()
    contact = ContactTerm(lumen, friction=args.friction)
    terms = [*default_terms(model, control), contact]
    solver = wr.SolverImplicit(model, terms)
    state = model.state()
    t0 = time.perf_counter()
    result = solver.relax(state, control)  # includes kernel builds / loads
    first = time.perf_counter() - t0
    state = model.state()
    result = solver.relax(state, control)
    active = contact.active_contacts(model, state)
    fn, ff = contact.contact_forces(model, state, control)
    weight = float(model.node_mass.numpy().sum()) * 9.81

    # per-iteration cost of each term at the converged state (contacts active)
    bend = BendTwistTerm()
    out = Assembly(model)
    ones = wp.ones(model.rod_count, dtype=wp.int32)
    trial = model.state()
    trial.assign(state)
    limit = wp.ones(model.rod_count, dtype=wp.float64)
    e1, e2 = wp.zeros(1, dtype=wp.float64), wp.zeros(1, dtype=wp.float64)

    def bend_iteration():
        bend.evaluate(model, state, control, out, ones, True)
        bend.energy(model, trial, control, e1, e2, ones)

    def contact_iteration():
        contact.begin_step(model, state, control, ones)
        contact.evaluate(model, state, control, out, ones, True)
        contact.limit_step(model, state, trial, control, limit, ones)
        contact.energy(model, trial, control, e1, e2, ones)

    # a trial one small step away (every sample moves: the collision check does real work)
    x = state.x.numpy()
    trial.x.assign(x + np.array([0.0, 2e-6, -1e-6]))
    graphs = {}
    for name, body in (("bend", bend_iteration), ("contact", contact_iteration)):
        body()
        wp.synchronize()
        with wp.ScopedCapture(device=model.device, force_module_load=False) as cap:
            body()
        graphs[name] = cap.graph
    t = time_calls({
        # as the solver runs them: recorded in a graph (no Python launch overhead)
        "bend": lambda: wp.capture_launch(graphs["bend"]),
        "contact": lambda: wp.capture_launch(graphs["contact"]),
        "bend_launched": bend_iteration,
        "contact_launched": contact_iteration,
        "contact_eval": lambda: contact.evaluate(model, state, control, out, ones, True),
        "bend_eval": lambda: bend.evaluate(model, state, control, out, ones, True),
    }, args.repeats)
    t_bend, t_contact, t_contact_eval, t_bend_eval = t["bend"], t["contact"], t["contact_eval"], t["bend_eval"]

    res = {
        "segments": args.segments,
        "samples": contact.sample_count,
        "samples_per_edge": int(contact.per_edge[0]),
        "wall_triangles": wall_faces,
        "friction": args.friction,
        "converged": bool(result.converged),
        "iterations": int(result.iterations[0]),
        "solve_time_s": result.solve_time_s,
        "first_solve_time_s": first,
        "active_contacts": active,
        "wall_share_of_weight": float(fn.sum(axis=0)[2] / weight),  # the clamp carries the rest
        "min_clearance_m": contact.min_clearance(model, state),
        "max_penetration_m": contact.max_penetration(model, state),
        "contact_per_iteration_s": t_contact,
        "bend_twist_per_iteration_s": t_bend,
        "contact_per_iteration_launched_s": t["contact_launched"],
        "bend_twist_per_iteration_launched_s": t["bend_launched"],
        "contact_evaluate_s": t_contact_eval,
        "bend_twist_evaluate_s": t_bend_eval,
        "contact_over_bend_twist": t_contact / t_bend,
        "machine": machine_info(),
    }
    print(f"{'quantity':<36}{'value':>16}")
    for k in ("segments", "samples", "wall_triangles", "friction", "converged", "iterations", "active_contacts",
              "min_clearance_m", "max_penetration_m"):
        print(f"{k:<36}{res[k]!s:>16}")
    print(f"{'solve time [ms]':<36}{res['solve_time_s'] * 1e3:>16.2f}")
    print(f"{'contact per iteration [ms]':<36}{t_contact * 1e3:>16.3f}")
    print(f"{'bend-twist per iteration [ms]':<36}{t_bend * 1e3:>16.3f}")
    print(f"{'  same, launched from Python [ms]':<36}{t['contact_launched'] * 1e3:>16.3f}")
    print(f"{'  bend-twist launched [ms]':<36}{t['bend_launched'] * 1e3:>16.3f}")
    print(f"{'contact evaluate only [ms]':<36}{t_contact_eval * 1e3:>16.3f}")
    print(f"{'bend-twist evaluate only [ms]':<36}{t_bend_eval * 1e3:>16.3f}")
    print(f"{'contact / bend-twist':<36}{res['contact_over_bend_twist']:>16.3f}")
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main()

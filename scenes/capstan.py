"""Capstan (Euler–Eytelwein): a flexible rod pulled quasi-statically through a bent tube against a dead
load; the pull force over the load must equal e^{μθ} (validation 3 of the contact term).

    python -m scenes.capstan --turn-deg 180 --mu 0.3 --segments 150 --json out/capstan.json --plot out/capstan.png

A closed swept tube (circumscribed radius ``--tube-radius``, 32-sided section with a face on the
inner side of the bend) runs straight along +x, turns left by θ (``--turn-deg``) on a torus arc of
radius ``--bend-radius`` (rings every 1°) and runs straight out. The rod enters along the inner
wall: its near end is clamped, its far end carries a dead load T (``--dead-load``, N) along the
exit direction. The clamp is moved back along −x in ``--increments`` steps of ``--pull-step``
(one relaxation each: friction's reference configuration is the previous increment's state), so
the rod slides round the bend. Once every contact slides (the pull force stops changing) the pull
force — the clamp's reaction along the entry axis, :func:`warp_rods.analysis.measures.base_reaction` — over
the dead load is compared with e^{μθ}.

A rope must be perfectly flexible: the default rod has E·I/(T ρ²) ≈ 1e-4 (ρ the radius of the
rod's path round the bend; printed as ``bending_over_tension``), far below μ. Measured at
θ = 180°, μ = 0.3, N = 100: the force ratio moves by 0.04 % from E·I/(T ρ²) = 1e-5 to 1e-3 and by
0.3 % at 1e-2 (``bench/contact_validation.py``). The rod is stiffened axially (``--stretch-scale``)
so the tension stretches it by < 0.7 %, and it starts taut (rest lengths shortened by T/(E·A)).

Each increment is one relaxation; friction's reference configuration is its starting state and
its normal force is lagged per iterate (the contact term's design), so at a converged increment
Coulomb's law holds with the converged normal force.
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import create_parser, plot_path, print_table, run_scene, write_json

DEFAULTS = dict(
    tube_radius=0.6e-3,  # m (circumscribed)
    bend_radius=10e-3,  # m (tube centreline)
    rod_radius=0.1e-3,  # m
    youngs_modulus=1.2e6,  # Pa: E·I/(T ρ²) ≈ 1e-4 at T = 0.01 N, ρ ≈ 9.5 mm
    stretch_scale=100.0,  # E·A ×100: axial strain T/(E·A) ≈ 0.3 % at the load
    dead_load=0.01,  # N
    pull_step=40e-6,  # m per increment (≫ the slip length)
    increments=10,
    straight_in=12e-3,  # m of rod in the entry run at the start
    tail=4e-3,  # m of rod beyond the bend at the start
)


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    g = p.add_argument_group("capstan")
    g.add_argument("--turn-deg", type=float, default=180.0, help="turning angle of the bend theta [deg]")
    g.add_argument("--mu", type=float, default=0.3, help="friction coefficient")
    g.add_argument("--segments", type=int, default=150, help="number of rod edges N")
    g.add_argument("--dead-load", type=float, default=DEFAULTS["dead_load"], help="dead load T at the far end [N]")
    g.add_argument("--pull-step", type=float, default=DEFAULTS["pull_step"], help="clamp displacement per increment [m]")
    g.add_argument("--increments", type=int, default=DEFAULTS["increments"], help="number of pull increments")
    g.add_argument("--bend-radius", type=float, default=DEFAULTS["bend_radius"], help="bend radius of the tube axis [m]")
    g.add_argument("--tube-radius", type=float, default=DEFAULTS["tube_radius"], help="tube radius [m]")
    g.add_argument("--radius", type=float, default=DEFAULTS["rod_radius"], help="rod radius [m]")
    g.add_argument("--youngs-modulus", type=float, default=DEFAULTS["youngs_modulus"], help="E [Pa]")
    g.add_argument("--stretch-scale", type=float, default=DEFAULTS["stretch_scale"], help="factor on E*A")
    g.add_argument("--slip-length", type=float, default=None, help="friction slip length [m] (term default)")
    g.add_argument("--activation-distance", type=float, default=None,
                   help="barrier activation distance [m] (default 0.1 rod radius, the term's default)")
    return p


def _path_points(tube, offset: float, s0: float, length: float, count: int) -> np.ndarray:
    """``count`` points at uniform arc length along the line parallel to the tube axis at lateral
    ``offset`` towards the bend centre, from axis abscissa ``s0`` (in the entry run) on, over ``length``."""
    a, r, th = tube.straight_in, tube.bend_radius, tube.turn
    rp = r - offset  # radius of the offset path round the bend
    seg_in = a - s0
    arc = rp * th
    out = []
    c = tube.bend_center
    t_exit = np.array([math.cos(th), math.sin(th), 0.0])
    n_exit = np.array([-math.sin(th), math.cos(th), 0.0])
    for u in np.linspace(0.0, length, count):
        if u <= seg_in:
            out.append([s0 + u, offset, 0.0])
        elif u <= seg_in + arc:
            b = (u - seg_in) / rp
            out.append([c[0] + rp * math.sin(b), c[1] - rp * math.cos(b), 0.0])
        else:
            p_end = c - rp * n_exit
            out.append(p_end + (u - seg_in - arc) * t_exit)
    return np.asarray(out, dtype=float)


def run(turn: float, mu: float, *, segments: int = 150, dead_load: float = DEFAULTS["dead_load"],
        pull_step: float = DEFAULTS["pull_step"], increments: int = DEFAULTS["increments"],
        bend_radius: float = DEFAULTS["bend_radius"], tube_radius: float = DEFAULTS["tube_radius"],
        rod_radius: float = DEFAULTS["rod_radius"], youngs_modulus: float = DEFAULTS["youngs_modulus"],
        stretch_scale: float = DEFAULTS["stretch_scale"], slip_length: float | None = None,
        activation_distance: float | None = None, stiffness: float | None = None, device: str = "cpu", max_iterations: int = 500,
        steady_tol: float = 1e-2, steady_window: int = 5) -> dict:
    """Run the capstan case; returns a dict with ``force_ratio`` (steady pull force / dead load),
    ``expected`` e^{μθ}, the history per increment and diagnostics (SI units)."""
    import warp_rods as wr
    from warp_rods import analysis
    from warp_rods.terms.bend_twist import BendTwistTerm
    from warp_rods.terms.contact import ContactTerm
    from warp_rods.terms.load import PointLoadTerm, tip_node
    from warp_rods.terms.stretch import StretchTerm
    from warp_rods.validation import check_int_at_least, check_nonnegative, check_positive
    from warp_rods.vessels import Lumen

    from .contact_geometry import bent_tube
    from .contact_setups import sample_clearance, set_state_on_curve

    mu = check_nonnegative("mu", mu)
    segments = check_int_at_least("segments", segments, 10)
    increments = check_int_at_least("increments", increments, 1)
    for name, v in (("dead_load", dead_load), ("pull_step", pull_step), ("bend_radius", bend_radius),
                    ("tube_radius", tube_radius), ("radius", rod_radius), ("youngs_modulus", youngs_modulus),
                    ("stretch_scale", stretch_scale)):
        check_positive(name, v)
    if not (0.0 < turn < 2.0 * math.pi):
        raise ValueError(f"turn_deg must be in (0, 360), got {math.degrees(turn)!r}")
    if rod_radius >= 0.8 * tube_radius:
        raise ValueError(f"radius ({rod_radius}) must be below 0.8 x tube_radius ({tube_radius})")
    d_hat = 0.1 * rod_radius if activation_distance is None else check_positive(
        "activation_distance", activation_distance, "m")
    pull_total = pull_step * increments
    straight_in = DEFAULTS["straight_in"]
    tail = DEFAULTS["tail"]
    # entry run: the clamp starts straight_in before the bend and must stay inside while pulled back
    a_in = straight_in + pull_total + 4.0 * tube_radius
    a_out = tail + 4.0 * tube_radius
    v, f, tube = bent_tube(tube_radius, bend_radius, turn, a_in, a_out)
    lumen = Lumen.from_arrays(v, f, units="m", name="capstan tube")
    # the rod starts 3 d̂ off the inner wall, plus the sagitta h²/(8ρ) by which its chords cut
    # towards the wall round the bend
    s0 = a_in - straight_in
    rod_length = straight_in + (bend_radius - tube.inner_wall + rod_radius) * turn + tail
    sagitta = (rod_length / segments) ** 2 / (8.0 * (bend_radius - tube.inner_wall))
    offset = tube.inner_wall - rod_radius - 3.0 * d_hat - sagitta
    rod_length = straight_in + (bend_radius - offset) * turn + tail
    pts = _path_points(tube, offset, s0, rod_length, segments + 1)
    seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    rod_length = float(seg_len.sum())  # chords of the arc: the polygon's own length

    ei = youngs_modulus * math.pi * rod_radius**4 / 4.0
    ea = youngs_modulus * math.pi * rod_radius**2 * stretch_scale
    rho = bend_radius - (tube.inner_wall - rod_radius)  # rod axis radius round the bend
    # Rest lengths shortened by the load's strain T/(E·A): the rod starts taut. A slack string has
    # no transverse stiffness (only E·I, 1e-4 of T ρ²), so a first Newton step from it is huge and
    # the collision filter cuts it to ~1e-4 of itself every iteration.
    prestrain = dead_load / ea
    seg_len = seg_len / (1.0 + prestrain)
    rod_length = float(seg_len.sum())
    b = wr.RodBuilder()
    straight = pts[0] + np.outer(np.concatenate([[0.0], np.cumsum(seg_len)]), [1.0, 0.0, 0.0])
    b.add_rod(length=rod_length, segments=segments, section=wr.CircularSection(rod_radius),
              youngs_modulus=youngs_modulus, rest_positions=straight, stretch_scale=stretch_scale)
    model = b.finalize(device)
    state = model.state()
    set_state_on_curve(model, state, pts)
    control = model.control()
    t_exit = tube.exit_tangent()
    load = PointLoadTerm(model, [tip_node(model)], dead_load * t_exit)
    # Barrier stiffness from the line load the wall carries, q ≈ T/ρ, not the term's default
    # 100·E·I/(L³ ĝ) (made for bending-dominated rods: this string's line load is ~1e4 E·I/L³, the
    # equilibrium gap ~1e-4 ĝ, and the friction force, lagged per iterate from λ ∝ 1/g, then makes
    # the iteration cycle at the facet edges: 500 iterations per increment, measured).
    # κ = 0.5 q/ĝ: the gap is ~ĝ/3 at the load end, smaller towards the clamp (the barrier force
    # per length at g = ĝ/2 is 1.19 κ ĝ).
    kappa = 0.5 * dead_load / (rho * d_hat) if stiffness is None else check_positive("stiffness", stiffness, "N/m^2")
    kw = {"friction": mu, "activation_distance": d_hat, "stiffness": kappa}
    if slip_length is not None:
        kw["slip_length"] = check_positive("slip_length", slip_length, "m")
    contact = ContactTerm(lumen, **kw)
    terms = [StretchTerm(), BendTwistTerm(), contact, load]
    solver = wr.SolverImplicit(model, terms, max_iterations=max_iterations)

    expected = math.exp(mu * turn)
    history = []
    min_clear = math.inf  # rod surface clearance at 8 points per edge (denser than the term's samples)
    max_pen = 0.0  # at the contact term's own samples
    frame = model.base_frame_np[0]
    base0 = pts[0].copy()
    t0 = time.perf_counter()
    for k in range(increments + 1):
        control.set_base_pose([base0 - np.array([pull_step * k, 0.0, 0.0])], [frame])
        res = solver.relax(state, control)
        react = analysis.base_reaction(model, state, control, terms)
        pull = -float(react["force"][0])
        x = state.x.numpy()
        e0 = float(np.linalg.norm(x[1] - x[0]))
        tension0 = ea * (e0 / float(model.rest_length.numpy()[0]) - 1.0)
        clear = sample_clearance(model, state, lumen)
        min_clear = min(min_clear, clear)
        max_pen = max(max_pen, contact.max_penetration(model, state))
        history.append({
            "increment": k,
            "base_x_m": float(base0[0] - pull_step * k),
            "status": res.status[0],
            "iterations": int(res.iterations[0]),
            "residual": float(res.residual[0]),
            "pull_force_N": pull,
            "ratio": pull / dead_load,
            "first_edge_tension_N": tension0,
            "tip_m": x[-1].tolist(),
            "min_sample_clearance_m": clear,
        })
    wall_s = time.perf_counter() - t0
    ratios = np.array([h["ratio"] for h in history])
    # Steady sliding: over the last `steady_window` increments the ratio varies by less than
    # steady_tol (what remains is a ripple of ~±0.2 % as nodes pass over the 1° facets of the
    # bend); the force ratio is their mean.
    last = ratios[-steady_window:]
    steady = bool(len(last) == steady_window and np.ptp(last) <= steady_tol * np.mean(last))
    ratio = float(np.mean(last))
    out = {
        "turn_deg": math.degrees(turn),
        "mu": mu,
        "segments": segments,
        "force_ratio": ratio,
        "expected_ratio": expected,
        "relative_error": ratio / expected - 1.0,
        "steady": steady,
        "converged": all(h["status"] == "converged" for h in history),
        "iterations": [h["iterations"] for h in history],
        "max_penetration_m": max_pen,
        "max_penetration_dense_m": max(0.0, -min_clear),
        "min_sample_clearance_m": min_clear,
        "ratio_ripple": float(np.ptp(last) / np.mean(last)),
        "dead_load_N": dead_load,
        "pull_step_m": pull_step,
        "increments": increments,
        "bending_over_tension": ei / (dead_load * rho**2),
        "axial_strain_at_base": dead_load * expected / ea,
        "path_radius_m": rho,
        "tube_radius_m": tube_radius,
        "bend_radius_m": bend_radius,
        "rod_radius_m": rod_radius,
        "activation_distance_m": d_hat,
        "barrier_stiffness_N_per_m2": kappa,
        "slip_length_m": float(contact.eps_np[0]),
        "triangles": int(len(lumen.faces)),
        "stiffness_ratio": float(model.rod_stiffness_ratio_np[0]),
        "solve_time_s": wall_s,
        "history": history,
        "centerline_m": state.x.numpy().tolist(),
        "tube": {"straight_in": tube.straight_in, "straight_out": tube.straight_out, "bend_radius": bend_radius,
                 "turn": turn, "radius": tube_radius},
    }
    return out


def plot(path: str, out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .contact_geometry import BentTube

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    ax = axes[0]
    t = out["tube"]
    tube = BentTube(t["radius"], t["bend_radius"], t["turn"], t["straight_in"], t["straight_out"], 32)
    s = np.linspace(0.0, tube.length, 400)
    for side in (-1.0, 1.0):
        w = np.array([tube.frame(u)[0] + side * tube.inner_wall * tube.frame(u)[2] for u in s])
        ax.plot(w[:, 0] * 1e3, w[:, 1] * 1e3, color="0.5", lw=1.0)
    x = np.asarray(out["centerline_m"])
    ax.plot(x[:, 0] * 1e3, x[:, 1] * 1e3, "C0-", lw=1.5, label="rod (last increment)")
    ax.plot(x[0, 0] * 1e3, x[0, 1] * 1e3, "ks", ms=5, label="clamp (pulled)")
    ax.annotate("", xy=(x[-1, 0] * 1e3 + 2 * math.cos(t["turn"]), x[-1, 1] * 1e3 + 2 * math.sin(t["turn"])),
                xytext=(x[-1, 0] * 1e3, x[-1, 1] * 1e3), arrowprops=dict(arrowstyle="->", color="C3"))
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"θ = {out['turn_deg']:.4g}°, μ = {out['mu']:.3g}", fontsize=10)
    ax = axes[1]
    h = out["history"]
    ax.plot([q["increment"] for q in h], [q["ratio"] for q in h], "o-", label="pull force / dead load")
    ax.axhline(out["expected_ratio"], color="k", ls="--", label=r"$e^{\mu\theta}$")
    ax.axhline(math.exp(-out["mu"] * math.radians(out["turn_deg"])), color="0.5", ls=":", label=r"$e^{-\mu\theta}$")
    ax.set_xlabel("increment (clamp pulled back by the step)")
    ax.set_ylabel("force ratio")
    ax.set_title(f"steady ratio {out['force_ratio']:.5f} vs e^(μθ) = {out['expected_ratio']:.5f} "
                 f"({100 * out['relative_error']:+.2f} %)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from warp_rods.validation import check_device, check_finite, check_nonnegative

    check_finite("turn_deg", args.turn_deg)
    if not (0.0 < args.turn_deg < 360.0):
        raise ValueError(f"turn_deg must be in (0, 360), got {args.turn_deg!r}")
    check_finite("mu", args.mu)
    check_nonnegative("mu", args.mu)
    device = check_device(args.device)
    out = run(math.radians(args.turn_deg), args.mu, segments=args.segments, dead_load=args.dead_load,
              pull_step=args.pull_step, increments=args.increments, bend_radius=args.bend_radius,
              tube_radius=args.tube_radius, rod_radius=args.radius, youngs_modulus=args.youngs_modulus,
              stretch_scale=args.stretch_scale, slip_length=args.slip_length,
              activation_distance=args.activation_distance, device=device)
    out["device"] = device
    if not args.quiet:
        rows = [[h["increment"], h["status"], h["iterations"], h["pull_force_N"], h["ratio"],
                 h["min_sample_clearance_m"]] for h in out["history"]]
        print_table(["increment", "status", "its", "pull force [N]", "ratio", "min clearance [m]"], rows)
        print(f"force ratio {out['force_ratio']:.6f}, e^(mu theta) = {out['expected_ratio']:.6f} "
              f"({100 * out['relative_error']:+.3f} %), steady: {out['steady']}, "
              f"EI/(T rho^2) = {out['bending_over_tension']:.2e}")
    write_json(args.json, out)
    path = plot_path(args.plot, "capstan.png")
    if path:
        plot(path, out)
    return 0 if out["converged"] and out["steady"] else 1


if __name__ == "__main__":
    run_scene(main)

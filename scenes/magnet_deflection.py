"""A magnetic cantilever deflected by a cylindrical N52 permanent magnet as the magnet approaches,
solved with the full model and with the magnetic body force switched off (paper Sec. 4.3).

    python -m scenes.magnet_deflection --json out/magnet_deflection.json --plot out/magnet_deflection.png
    python -m scenes.magnet_deflection --distances 0.08 0.1 0.15 --angle-deg -60 --polarity repel
    python -m scenes.magnet_deflection --field-model dipole --magnet-size 0.025 0.025

The rod (default: the paper's material, L = 24.6 mm, axially magnetised) is clamped at the
origin along +x. The magnet (default Ø50 × 50 mm, Br = 1.45 T, about the size of the hand-held
magnets Kim et al. 2019 steered their robots with) sits at distance d from the rod's rest tip, in
the direction ``--angle-deg`` (xy-plane, from +x; default −90°: below the tip), with its axis
along that direction. ``attract`` (default): magnetised away from the rod, so the field at the
rod points at the magnet, the tip turns toward it and the body force (∇B)ᵀm pulls it further;
``repel``: the reverse (the tip turns away and the body force opposes). The sweep runs from the
farthest distance inward, each relaxation warm-started from the previous one. The field is
magpylib's, gridded once around the rod's reach for all poses (``--field-model grid``), or the
magnet's equivalent point dipole (``dipole``). The torque-only model freezes the field per
pseudo-time step (warp_rods.terms.magnetic.MagneticTorqueTerm).
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, plot_path, print_table, run_scene, spec_from_args, write_json

DEFAULT_DISTANCES = (0.06, 0.08, 0.1, 0.12, 0.15, 0.2, 0.25, 0.3)  # m, magnet centre to rest tip


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p, segments=50)
    g = p.add_argument_group("magnet (SI units)")
    g.add_argument("--magnet-shape", choices=("cylinder", "cuboid"), default="cylinder")
    g.add_argument("--magnet-size", type=float, nargs="+", default=[0.05, 0.05], metavar="SIZE",
                   help="cylinder 'diameter height', cuboid 'a b c' (c along the axis) [m]")
    g.add_argument("--magnet-remanence", type=float, default=1.45, help="remanence Br [T] (N52: 1.45)")
    g.add_argument("--distances", type=float, nargs="+", default=list(DEFAULT_DISTANCES), metavar="D",
                   help="magnet centre to rest-tip distances [m]")
    g.add_argument("--angle-deg", type=float, default=-90.0,
                   help="direction from the rest tip to the magnet, xy-plane, degrees from +x")
    g.add_argument("--polarity", choices=("attract", "repel"), default="attract",
                   help="attract: magnetised away from the rod (field at the rod points at the magnet); repel: reverse")
    g.add_argument("--field-model", choices=("grid", "dipole"), default="grid",
                   help="magpylib field on an interpolation grid, or the equivalent point dipole")
    g.add_argument("--grid-spacing", type=float, default=None, metavar="H",
                   help="interpolation grid spacing [m] (default: from the closest pose, see scenes.magnet_cli)")
    return p


def _magnet(args):
    from scenes.magnet_cli import magnet_from_args

    return magnet_from_args(args)


def body_force(model, state, field) -> np.ndarray:
    """Net magnetic body force Σ_j V_j (∇B(x̄_j))ᵀ m_j [N] on the rod in ``state``."""
    from warp_rods import analysis
    from warp_rods import fields as mg

    x = analysis.centerline(model, state)
    _, g = mg.field_at(field, 0.5 * (x[1:] + x[:-1]))
    d1, d2, t = analysis.material_frames(model, state)
    mag = model.magnetization_np
    m = model.volume.numpy()[:, None] * (mag[:, :1] * d1 + mag[:, 1:2] * d2 + mag[:, 2:] * t)
    return np.einsum("nji,nj->i", g, m)


def measure(model, state, result, spec, u) -> dict:
    from warp_rods import analysis

    L = spec.length
    tip = analysis.tip_position(model, state)
    rest_tip = np.array([L, 0.0, 0.0])
    return {
        "converged": result.converged,
        "status": result.status[0],
        "iterations": int(result.iterations[0]),
        "residual": float(result.residual[0]),
        "solve_time_s": result.solve_time_s,
        "tip_position_over_L": (tip / L).tolist(),
        "tip_deflection_over_L": float(np.linalg.norm(tip - rest_tip) / L),
        "tip_toward_magnet_over_L": float(np.dot(tip - rest_tip, u) / L),
        "tip_angle_deg": math.degrees(analysis.planar_tip_angle(model, state)),
        "centerline_over_L": (analysis.centerline(model, state) / L).tolist(),
    }


def plot(path: str, out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = out["results"]
    d = np.array([r["distance_m"] for r in rows]) * 1e3
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.3))
    for key, style, label in (("full", "o-", "torque + body force"), ("torque_only", "s--", "torque only")):
        axes[0].plot(d, [r[key]["tip_deflection_over_L"] for r in rows], style, label=label)
        axes[1].plot(d, [r[key]["tip_angle_deg"] for r in rows], style, label=label)
    axes[0].set_xlabel("magnet distance d [mm]")
    axes[0].set_ylabel("tip deflection |δ| / L")
    axes[1].set_xlabel("magnet distance d [mm]")
    axes[1].set_ylabel("tip angle [deg] (from +x)")
    cmap = plt.get_cmap("viridis")
    for k, r in enumerate(rows):
        c = cmap(k / max(1, len(rows) - 1))
        full = np.asarray(r["full"]["centerline_over_L"])
        tq = np.asarray(r["torque_only"]["centerline_over_L"])
        axes[2].plot(full[:, 0], full[:, 1], "-", color=c, lw=1.4, label=f"d = {d[k]:.0f} mm")
        axes[2].plot(tq[:, 0], tq[:, 1], "--", color=c, lw=1.0)
    u = np.asarray(out["magnet_direction"])
    axes[2].plot([0.0, 1.0], [0.0, 0.0], color="0.6", lw=0.8)  # rest
    axes[2].annotate("", xy=(1 + 0.3 * u[0], 0.3 * u[1]), xytext=(1.0, 0.0),
                     arrowprops=dict(arrowstyle="->", color="crimson"))
    axes[2].plot([1 + 0.4 * u[0]], [0.4 * u[1]], alpha=0.0)  # keep the label inside the axes
    axes[2].text(1 + 0.4 * u[0], 0.4 * u[1], "to magnet", color="crimson", fontsize=8, ha="center")
    axes[2].set_aspect("equal")
    axes[2].set_xlabel("x / L")
    axes[2].set_ylabel("y / L")
    axes[2].set_title("solid: full model, dashed: torque only", fontsize=9)
    axes[2].legend(fontsize=7, loc="best")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend()
    m = out["magnet"]
    fig.suptitle(f"{m['shape']} {m['size_m']} m, Br = {m['remanence_T']} T, {out['polarity']}, "
                 f"field model: {out['field_model']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import warp_rods as wr
    from scenes.magnet_cli import REACH_MARGIN, default_spacing
    from warp_rods.analysis import checks
    from warp_rods import fields as mg
    from warp_rods.rod.presets import cantilever_model
    from warp_rods.terms import default_terms
    from warp_rods.validation import check_device, check_finite, check_positive

    device = check_device(args.device)
    spec = spec_from_args(args)
    magnet = _magnet(args)
    distances = np.asarray(args.distances, dtype=float)
    check_finite("distances", distances)
    if np.any(distances <= 0.0):
        raise ValueError(f"distances must be > 0 m, got {distances.tolist()}")
    check_finite("angle_deg", args.angle_deg)
    L = spec.length
    order = np.argsort(-distances)  # far to near: continuation
    a = math.radians(args.angle_deg)
    u = np.array([math.cos(a), math.sin(a), 0.0])
    axis = u if args.polarity == "attract" else -u
    rotation = mg.rotation_from_axis(axis)
    rest_tip = np.array([L, 0.0, 0.0])
    positions = rest_tip + distances[:, None] * u
    base = np.zeros(3)
    radius = (1.0 + REACH_MARGIN) * L
    for d, p in zip(distances, positions):
        try:
            mg.check_magnet_clearance(magnet, p, rotation, base, radius)
        except ValueError as exc:
            raise ValueError(f"distance {d} m: {exc}") from None

    t0 = time.perf_counter()
    m_eq = mg.equivalent_moment(magnet)
    if args.field_model == "grid":
        if args.grid_spacing is None:
            spacing = min(default_spacing(magnet, p, axis, radius, base) for p in positions)
        else:
            spacing = check_positive("grid_spacing", args.grid_spacing, "m")
        bounds = mg.workspace_bounds(base, radius, positions, rotation)
        try:
            field = mg.MagnetField(magnet, positions[order[0]], rotation, bounds=bounds, spacing=spacing,
                                   device=device)
        except ValueError as exc:
            raise ValueError(f"distances {distances.tolist()} m: {exc}") from None
    else:
        field = mg.DipoleField(m_eq * axis, positions[order[0]], device=device)
    grid_time = time.perf_counter() - t0

    model = cantilever_model(spec, device=device)
    control = model.control(field)
    kw = dict(tolerance=args.tolerance, max_iterations=args.max_iterations)
    solvers = {"full": wr.SolverImplicit(model, terms=default_terms(model, control), **kw),
               "torque_only": wr.SolverImplicit(model, terms=default_terms(model, control, gradient_force=False), **kw)}
    t0 = time.perf_counter()
    for s in solvers.values():
        s.relax(model.state(), control, max_iterations=1)  # builds (or loads) every kernel
    build_time = time.perf_counter() - t0

    states = {k: model.state() for k in solvers}
    area = spec.section().area
    rows = [None] * len(distances)
    iterator = order
    if not args.quiet:
        from tqdm import tqdm

        iterator = tqdm(order, desc="magnet distance", unit="pose", leave=False)
    for k in iterator:
        field.set(position=positions[k])
        b_tip, g_tip = mg.field_at(field, [rest_tip])
        row = {
            "distance_m": float(distances[k]),
            "magnet_position_m": positions[k].tolist(),
            "field_at_rest_tip_mT": (b_tip[0] * 1e3).tolist(),
            "field_gradient_at_rest_tip_T_per_m": float(np.linalg.norm(g_tip[0])),
            "load_at_rest_tip": spec.load_for_field(float(np.linalg.norm(b_tip[0]))),
        }
        for name, solver in solvers.items():
            result = solver.relax(states[name], control)
            row[name] = measure(model, states[name], result, spec, u)
        f_rest = body_force(model, model.state(), field)
        f_full = body_force(model, states["full"], field)
        equiv = spec.magnetization * area * float(np.linalg.norm(b_tip[0]))
        row["body_force_rest_N"] = f_rest.tolist()
        row["body_force_deformed_N"] = f_full.tolist()
        row["torque_equivalent_tip_force_N"] = equiv  # M|B|A (Sec. 2.4), field at the rest tip
        row["body_force_over_torque_force_rest"] = float(np.linalg.norm(f_rest) / equiv)
        row["body_force_over_torque_force_deformed"] = float(np.linalg.norm(f_full) / equiv)
        row["tip_angle_difference_deg"] = row["full"]["tip_angle_deg"] - row["torque_only"]["tip_angle_deg"]
        row["deflection_change_from_body_force"] = (
            (row["full"]["tip_deflection_over_L"] - row["torque_only"]["tip_deflection_over_L"])
            / max(row["torque_only"]["tip_deflection_over_L"], 1e-300))
        if args.field_model == "grid":
            pts = np.asarray(row["full"]["centerline_over_L"]) * L
            ref = checks.magpylib_B(field, pts)
            b_pts, _ = mg.field_at(field, pts, gradient=False)
            row["grid_B_error_on_rod"] = float(np.max(np.linalg.norm(b_pts - ref, axis=1) / np.linalg.norm(ref, axis=1)))
        rows[k] = row

    converged = all(r["full"]["converged"] and r["torque_only"]["converged"] for r in rows)
    out = {
        "magnet": {"shape": args.magnet_shape, "size_m": list(map(float, args.magnet_size)),
                   "remanence_T": float(args.magnet_remanence), "equivalent_moment_A_m2": m_eq,
                   "axis": axis.tolist()},
        "polarity": args.polarity,
        "angle_deg": float(args.angle_deg),
        "magnet_direction": u.tolist(),
        "field_model": args.field_model,
        "segments": spec.segments,
        "length_m": L,
        "converged": converged,
        "build_time_s": build_time,
        "field_setup_time_s": grid_time,
        "total_solve_time_s": {k: sum(r[k]["solve_time_s"] for r in rows) for k in solvers},
        "device": device,
        "results": rows,
    }
    if args.field_model == "grid":
        out["grid"] = {"spacing_m": field.spacing.tolist(), "nodes": field.grid_nodes, "bytes": field.grid_bytes,
                       "bounds_local_m": field.bounds.tolist()}
    if not args.quiet:
        table = []
        for r in rows:
            f, t = r["full"], r["torque_only"]
            table.append([f"{r['distance_m'] * 1e3:.0f}", float(np.linalg.norm(r["field_at_rest_tip_mT"])),
                          r["load_at_rest_tip"], f["tip_deflection_over_L"], t["tip_deflection_over_L"],
                          f["tip_toward_magnet_over_L"], t["tip_toward_magnet_over_L"],
                          f["tip_angle_deg"], t["tip_angle_deg"], r["body_force_over_torque_force_deformed"],
                          f"{f['iterations']}/{t['iterations']}",
                          "yes" if f["converged"] and t["converged"] else "NO"])
        print_table(["d [mm]", "|B| tip [mT]", "Λ tip", "|δ|/L full", "|δ|/L torque", "δ·u/L full", "δ·u/L torque",
                     "θ full [°]", "θ torque [°]",
                     "F_body/MBA", "iterations", "converged"], table)
        print(f"solve time: full {out['total_solve_time_s']['full'] * 1e3:.1f} ms, torque only "
              f"{out['total_solve_time_s']['torque_only'] * 1e3:.1f} ms over {len(rows)} poses; "
              f"build {build_time:.2f} s, field set-up {grid_time:.2f} s")
    write_json(args.json, out)
    path = plot_path(args.plot, "magnet_deflection.png")
    if path:
        plot(path, out)
    return 0 if converged else 1


if __name__ == "__main__":
    run_scene(main)

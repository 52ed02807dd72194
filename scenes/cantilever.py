"""A magnetic cantilever in a uniform field, relaxed to equilibrium and checked against the
closed-form hard-magnetic elastica when the case is planar.

    python -m scenes.cantilever --phi-deg 135 --load 10 --json out/cantilever.json --plot out/cantilever.png
    python -m scenes.cantilever --field-dir 0 1 1 --field-mt 20 --magnetization-dir 0 1 0
    python -m scenes.cantilever --magnet-position 0.02 0.06 0 --magnet-remanence 1.45 --magnet-size 0.05 0.05 \
        --magnet-axis 0 -1 0            # a cylindrical N52 magnet (add --torque-only to drop the body force)

The rod is clamped at the origin along +x with d1 = +y, d2 = +z at the base. The field is set
by its direction (``--phi-deg`` in the xy-plane, or ``--field-dir``) and its strength (the
dimensionless load Λ = M|B|A L²/(E I) with ``--load``, or ``--field-mt`` in mT) — or by a
permanent magnet (``--magnet-*`` flags, see scenes/magnet_cli.py), whose field is non-uniform, so
the body force (∇B)ᵀm acts too unless ``--torque-only``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.magnet_cli import add_magnet_arguments, describe_magnet, magnet_field_from_args, magnet_terms
from scenes.common import (
    add_rod_arguments,
    create_parser,
    plot_path,
    print_table,
    run_scene,
    spec_from_args,
    write_json,
)


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p)
    f = p.add_argument_group("applied field")
    d = f.add_mutually_exclusive_group()
    d.add_argument("--phi-deg", type=float, default=None, help="field direction in the xy-plane, degrees from +x")
    d.add_argument("--field-dir", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="field direction (any 3D vector, world frame)")
    s = f.add_mutually_exclusive_group()
    s.add_argument("--load", type=float, default=None, help="dimensionless load Lambda = M|B|A L^2/(E I)")
    s.add_argument("--field-mt", type=float, default=None, help="field strength |B| [mT]")
    add_magnet_arguments(p)
    p.add_argument("--solver", choices=("implicit", "explicit"), default="implicit",
                   help="implicit damped Newton (default) or the explicit FIRE baseline")
    p.add_argument("--max-steps", type=int, default=2_000_000, help="cap on explicit time steps")
    return p


def field_direction(args) -> np.ndarray:
    from warp_rods.fields import direction

    if args.field_dir is not None:
        return direction(args.field_dir, "field_dir")
    phi = math.radians(135.0 if args.phi_deg is None else args.phi_deg)
    if not math.isfinite(phi):
        raise ValueError(f"phi_deg must be finite, got {args.phi_deg!r}")
    return np.array([math.cos(phi), math.sin(phi), 0.0])


def analytic_comparison(spec, b_vec: np.ndarray, load: float, tip_angle: float, tip_over_l: np.ndarray,
                        line_over_l: np.ndarray) -> tuple[dict | None, dict | None]:
    """Closed-form reference for planar cases (axial magnetisation, field in the xy-plane)."""
    import analytic

    axial = np.allclose(np.asarray(spec.magnetization_dir) / np.linalg.norm(spec.magnetization_dir), [0, 0, 1])
    if not axial or abs(b_vec[2]) > 1e-14 * max(np.linalg.norm(b_vec), 1e-300) or load <= 0.0:
        return None, None
    phi = math.atan2(b_vec[1], b_vec[0])
    sign = 1.0
    if phi < 0.0:  # mirror image of the case with −φ
        phi, sign = -phi, -1.0
    if phi == 0.0:
        return None, None
    th = float(analytic.tip_angle(phi, load))
    dx, dy = (float(v) for v in analytic.tip_position(phi, load))
    xy, _ = analytic.centerline(phi, load, num_points=len(line_over_l))
    ref_tip = np.array([dx, sign * dy, 0.0])
    ref_line = np.column_stack([xy[:, 0], sign * xy[:, 1], np.zeros(len(xy))])
    block = {
        "phi_deg": math.degrees(phi) * sign,
        "tip_angle_deg": math.degrees(th),
        "tip_position_over_L": ref_tip.tolist(),
        "centerline_over_L": ref_line.tolist(),
    }
    err = {
        "tip_angle_deg": abs(math.degrees(tip_angle) - math.degrees(th)),
        "tip_position_over_L": float(np.linalg.norm(tip_over_l - ref_tip)),
        "centerline_max_over_L": float(np.max(np.linalg.norm(line_over_l - ref_line, axis=1))),
    }
    return block, err


def plot(path: str, line: np.ndarray, ref: dict | None, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(line[:, 0], line[:, 1], "o-", ms=2.5, lw=1.2, label="warp_rods (DER)")
    if ref is not None:
        r = np.asarray(ref["centerline_over_L"])
        ax.plot(r[:, 0], r[:, 1], "k--", lw=1.2, label="closed form (eqs. 41, 46)")
    ax.set_aspect("equal")
    ax.set_xlabel("x / L")
    ax.set_ylabel("y / L")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import warp_rods as wr
    from warp_rods import analysis
    from warp_rods.rod.presets import cantilever_model
    from warp_rods.validation import check_device, check_finite, check_nonnegative

    spec = spec_from_args(args)  # rod and field flags first: bad input never initialises Warp
    direction = field_direction(args)
    if args.field_mt is not None:
        check_finite("field_mt", args.field_mt)
        b_mag = check_nonnegative("field_mt", args.field_mt, "mT") * 1e-3
        load = spec.load_for_field(b_mag)
    else:
        load = check_nonnegative("load", 10.0 if args.load is None else args.load)
        b_mag = spec.field_for_load(load)
    b_vec = direction * b_mag
    device = check_device(args.device)

    t0 = time.perf_counter()
    model = cantilever_model(spec, device=device)
    magnet = magnet_field_from_args(args, model.rod_count, device)
    if magnet is not None:
        if args.phi_deg is not None or args.field_dir is not None or args.load is not None or args.field_mt is not None:
            raise ValueError("give either a uniform field (--phi-deg/--field-dir, --load/--field-mt) or a magnet "
                             "(--magnet-*), not both")
        control = model.control(magnet)
        terms = magnet_terms(model, control, args)
    else:
        if args.torque_only:
            raise ValueError("--torque-only applies to a magnet (--magnet-*); a uniform field has no body force")
        control = model.control(wr.UniformField(b_vec, model.rod_count, device))
        terms = None
    if args.solver == "implicit":
        solver = wr.SolverImplicit(model, terms, tolerance=args.tolerance, max_iterations=args.max_iterations)
        solver.relax(model.state(), control, max_iterations=1)  # builds (or loads) every kernel
    else:
        solver = wr.SolverExplicit(model, terms, tolerance=args.tolerance, max_iterations=args.max_steps)
        solver.relax(model.state(), control, max_iterations=1)
    build_time = time.perf_counter() - t0

    state = model.state()
    result = solver.relax(state, control, progress=not args.quiet and args.solver == "explicit")
    L = spec.length
    line = analysis.centerline(model, state) / L
    tip = line[-1]
    angle = analysis.tip_angle(model, state, control)
    if magnet is None:
        ref, err = analytic_comparison(spec, b_vec, load, angle, tip, line)
    else:
        from warp_rods.fields import field_at

        ref = err = None
        b_tip, g_tip = field_at(magnet, analysis.tip_position(model, state)[None, :])
        b_vec = np.asarray(b_tip[0])
        b_mag = float(np.linalg.norm(b_vec))
        load = spec.load_for_field(b_mag)
    out = {
        "load": load,
        "field_T": b_vec.tolist(),
        "field_mT": b_mag * 1e3,
        "tip_angle_deg": math.degrees(angle),
        "tip_position_over_L": tip.tolist(),
        "tip_frame": analysis.tip_frame(model, state),
        "centerline_over_L": line.tolist(),
        "converged": result.converged,
        "status": result.status[0],
        "residual": float(result.residual[0]),
        "tolerance": float(result.tolerance[0]),
        "iterations": int(result.iterations[0]),
        "solver": args.solver,
        "solve_time_s": result.solve_time_s,
        "build_time_s": build_time,
        "segments": spec.segments,
        "max_axial_strain": analysis.max_axial_strain(model, state),
        "stiffness_ratio": float(model.rod_stiffness_ratio_np[0]),
        "base_reaction": analysis.base_reaction(model, state, control, solver.terms),
        "device": device,
    }
    if magnet is not None:
        out["magnet"] = describe_magnet(args, magnet)
        out["field_at_tip_T"] = b_vec.tolist()
        out["field_gradient_at_tip_T_per_m"] = np.asarray(g_tip[0]).tolist()
        out["load"] = load  # Λ of the field at the tip
    if ref is not None:
        out["analytic"] = ref
        out["error"] = err
    if not args.quiet:
        rows = [
            ["load Λ", f"{load:.6g}"],
            ["|B| [mT]", f"{b_mag * 1e3:.6g}"],
            ["status", f"{result.status[0]} ({result.iterations[0]} iterations, residual {result.residual[0]:.2e})"],
            ["tip angle [deg]", f"{math.degrees(angle):.6f}"],
            ["tip / L", np.array2string(tip, precision=6)],
            ["solve time [ms]", f"{result.solve_time_s * 1e3:.2f}"],
            ["build time [s]", f"{build_time:.2f}"],
        ]
        if ref is not None:
            rows += [
                ["closed-form tip angle [deg]", f"{ref['tip_angle_deg']:.6f}"],
                ["tip angle error [deg]", f"{err['tip_angle_deg']:.2e}"],
                ["tip position error [L]", f"{err['tip_position_over_L']:.2e}"],
            ]
        print_table(["quantity", "value"], rows)
    write_json(args.json, out)
    path = plot_path(args.plot, "cantilever.png")
    if path:
        plot(path, line, ref, f"Λ = {load:.4g}, N = {spec.segments}, tip angle {math.degrees(angle):.3f}°")
    return 0 if result.converged else 1


if __name__ == "__main__":
    run_scene(main)

"""Figs. 6–7 of the paper simulated: tip angle θ_L and tip deflection δy/L against the load Λ for
field angles φ = 30° … 180°, every (φ, Λ) pair one rod of a single batched model, over the
closed-form curves, with the error table.

    python -m scenes.deflection_sweep --segments 100 --plot out/sweep --json out/sweep.json
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, plot_path, print_table, run_scene, spec_from_args, write_json


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p)
    p.add_argument("--phi-deg", type=float, nargs="+", default=[30, 60, 90, 120, 150, 180],
                   help="field angles [deg] from +x")
    p.add_argument("--loads", type=float, nargs="+", default=[0.5, 1, 2, 3, 5, 7.5, 10, 15, 20, 30],
                   help="dimensionless loads Lambda")
    return p


def plot(path: str, phis, loads, sim_angle, sim_dy, spec) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import analytic

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    fine = np.linspace(1e-3, max(loads) * 1.02, 300)
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(phis)))
    for k, phi in enumerate(phis):
        th = np.array([analytic.tip_angle(math.radians(phi), lam) for lam in fine])
        dy = np.array([analytic.tip_position(math.radians(phi), lam)[1] for lam in fine])
        axes[0].plot(fine, np.degrees(th), "-", color=colors[k], lw=1.2)
        axes[1].plot(fine, dy, "-", color=colors[k], lw=1.2, label=f"φ = {phi:g}°")
        axes[0].plot(loads, np.degrees(sim_angle[k]), "o", color=colors[k], ms=4, mfc="none")
        axes[1].plot(loads, sim_dy[k], "o", color=colors[k], ms=4, mfc="none")
    axes[0].set_ylabel("tip angle θ_L [deg]")
    axes[1].set_ylabel("tip deflection δy / L")
    for ax in axes:
        ax.set_xlabel("Λ = M B A L² / (E I)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8)
    fig.suptitle(f"lines: closed form (eqs. 41, 46); circles: warp_rods, N = {spec.segments}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import analytic
    import warp_rods as wr
    from warp_rods.rod.presets import cantilever_model, planar_field
    from warp_rods.validation import check_device, check_nonnegative, check_range

    device = check_device(args.device)
    spec = spec_from_args(args)
    if not np.allclose(np.asarray(spec.magnetization_dir) / np.linalg.norm(spec.magnetization_dir), [0, 0, 1]):
        raise ValueError("magnetization_dir must be axial (0 0 1) for the closed-form comparison")
    phis = [check_range("phi_deg", p, 0.0, 180.0, low_open=True) for p in args.phi_deg]
    loads = [check_nonnegative("loads", lam) for lam in args.loads]
    grid_phi, grid_load = np.meshgrid(np.radians(phis), loads, indexing="ij")

    t0 = time.perf_counter()
    model = cantilever_model(spec, rod_count=grid_phi.size, device=device)
    control = model.control(planar_field(spec, grid_phi.ravel(), grid_load.ravel(), device))
    solver = wr.SolverImplicit(model, tolerance=args.tolerance, max_iterations=args.max_iterations)
    solver.relax(model.state(), control, max_iterations=1)
    build_time = time.perf_counter() - t0
    state = model.state()
    result = solver.relax(state, control, progress=not args.quiet)

    x = state.x.numpy()
    t = state.tangent.numpy()
    ns, es, seg = model.rod_node_start.numpy(), model.rod_edge_start.numpy(), model.rod_segments_np
    tip = np.array([x[ns[r] + seg[r]] for r in range(model.rod_count)]) / spec.length
    tt = np.array([t[es[r] + seg[r] - 1] for r in range(model.rod_count)])
    ang = np.arctan2(tt[:, 1], tt[:, 0])
    # φ = 180°: the buckled branch may bend toward −y; report it mirrored to +y like the paper
    flip = (grid_phi.ravel() >= math.pi - 1e-12) & (ang < 0)
    ang[flip] *= -1.0
    tip[flip, 1] *= -1.0
    rows, cases = [], []
    for r, (phi, lam) in enumerate(zip(grid_phi.ravel(), grid_load.ravel())):
        th = analytic.tip_angle(phi, lam)
        dx, dy = analytic.tip_position(phi, lam)
        e_ang = abs(math.degrees(ang[r] - th))
        e_pos = math.hypot(tip[r, 0] - dx, tip[r, 1] - dy)
        cases.append({
            "phi_deg": math.degrees(phi), "load": lam, "tip_angle_deg": math.degrees(ang[r]),
            "analytic_tip_angle_deg": math.degrees(th), "tip_position_over_L": tip[r].tolist(),
            "analytic_tip_position_over_L": [dx, dy, 0.0], "error_tip_angle_deg": e_ang,
            "error_tip_position_over_L": e_pos, "status": result.status[r], "iterations": int(result.iterations[r]),
        })
        rows.append([f"{math.degrees(phi):g}", f"{lam:g}", f"{math.degrees(ang[r]):.4f}", f"{math.degrees(th):.4f}",
                     f"{e_ang:.1e}", f"{e_pos:.1e}", int(result.iterations[r]), result.status[r]])
    if not args.quiet:
        print_table(["phi [deg]", "load", "tip angle", "closed form", "err [deg]", "err [L]", "iters", "status"], rows)
        print(f"\n{model.rod_count} rods × N = {spec.segments} relaxed as one batch in {result.solve_time_s:.3f} s "
              f"(kernel build / load {build_time:.2f} s); max errors: "
              f"{max(c['error_tip_angle_deg'] for c in cases):.2e} deg, "
              f"{max(c['error_tip_position_over_L'] for c in cases):.2e} L")
    out = {
        "segments": spec.segments, "rod_count": model.rod_count, "converged": result.converged,
        "solve_time_s": result.solve_time_s, "build_time_s": build_time,
        "max_error_tip_angle_deg": max(c["error_tip_angle_deg"] for c in cases),
        "max_error_tip_position_over_L": max(c["error_tip_position_over_L"] for c in cases),
        "cases": cases,
    }
    write_json(args.json, out)
    path = plot_path(args.plot, "deflection_sweep.png")
    if path:
        plot(path, phis, loads, ang.reshape(grid_phi.shape), tip[:, 1].reshape(grid_phi.shape), spec)
    return 0 if result.converged else 1


if __name__ == "__main__":
    run_scene(main)

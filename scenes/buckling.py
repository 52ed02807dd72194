"""Buckling of a hard-magnetic beam in an antiparallel field (Sec. 3.3, eqs. 56–59, Fig. 8).

The rectangular beam of Sec. 3.3 (L/C = 20.5, G = 303 kPa, E = 3G, M = 114 kA/m, magnetised
along its axis) with the field along −x. Reports the critical load three ways — linear stability
of the straight state (smallest stiffness eigenvalue crossing zero), the onset in a quasi-static
sweep of B, and the closed form π²/4 — and the post-buckled tip angles against eq. 56.

    python -m scenes.buckling --plot out/buckling --json out/buckling.json
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import create_parser, plot_path, print_table, run_scene, write_json

LENGTH = 0.0246  # m
SLENDERNESS = 20.5  # L/C, Sec. 3.3
WIDTH = 5.0e-3  # m (does not enter the planar problem)
SHEAR_MODULUS = 303e3  # Pa
MAGNETIZATION = 114e3  # A/m. The paper (Sec. 3.1) prints M = 144 kA/m, a typo: Zhao et al., JMPS 2019, whose samples it uses,
# print |Br| = 0.143 T, i.e. M = Br/mu0 = 114 kA/m, and 114 kA/m is what gives the paper's own buckling
# field of 3.9 mT (eq. 59 with G = 303 kPa, E = 3G, L/C = 20.5: B_cr = 0.0014678 G/M = 3.90 mT; 144 kA/m
# would give 3.09 mT).


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=100, help="number of edges N")
    p.add_argument("--max-load", type=float, default=30.0, help="largest Lambda of the post-buckling sweep")
    p.add_argument("--imperfection-deg", type=float, default=0.0,
                   help="misalign the field from antiparallel by this angle [deg] (0: exact; the solver "
                        "leaves the unstable straight state along negative curvature)")
    p.add_argument("--tolerance", type=float, default=1e-8, help="residual tolerance")
    p.add_argument("--magnetization", type=float, default=MAGNETIZATION,
                   help="remanent magnetisation M [A/m] (Zhao et al. 2019: 114e3; the paper's misprint: 144e3); "
                        "sets only B_cr in mT, Lambda is dimensionless")
    return p


def beam_spec(segments: int, magnetization: float = MAGNETIZATION):
    from warp_rods.rod.presets import CantileverSpec

    return CantileverSpec(length=LENGTH, segments=segments, radius=None, width=WIDTH,
                          thickness=LENGTH / SLENDERNESS, youngs_modulus=3.0 * SHEAR_MODULUS, poisson_ratio=0.5,
                          magnetization=magnetization)


def plot(path, loads, sim_theta, sim_dy, crit, to_mbg):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import analytic

    fine = np.linspace(0.0, loads.max(), 400)
    th = np.array([analytic.tip_angle(math.pi, lam) for lam in fine])
    dy = np.array([analytic.tip_position(math.pi, lam)[1] for lam in fine])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
    for ax, ref, sim, lab in [(axes[0], np.degrees(th), np.degrees(sim_theta), "tip angle θ_L [deg]"),
                              (axes[1], dy, sim_dy, "tip deflection δy / L")]:
        ax.plot(to_mbg(fine), ref, "k-", lw=1.2, label="closed form (eqs. 51, 56, 57)")
        ax.plot(to_mbg(loads), sim, "o", ms=4, mfc="none", label="warp_rods")
        ax.axvline(to_mbg(crit), color="tab:red", ls=":", label="MB_cr/G (eq. 59)")
        ax.set_xlabel("M B / G")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"antiparallel field, L/C = {SLENDERNESS}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import analytic
    import warp_rods as wr
    from warp_rods.rod.presets import cantilever_model, planar_field
    from warp_rods.analysis.stability import critical_field_scale
    from warp_rods.validation import check_device, check_int_at_least, check_positive, check_range

    device = check_device(args.device)
    spec = beam_spec(check_int_at_least("segments", args.segments, 2),
                     check_positive("magnetization", args.magnetization, "A/m"))
    max_load = check_positive("max_load", args.max_load)
    imperfection = math.radians(check_range("imperfection_deg", args.imperfection_deg, 0.0, 10.0))
    phi = math.pi - imperfection
    lam_cr = analytic.critical_load()
    to_mbg = lambda lam: np.asarray(lam) / (4.0 * SLENDERNESS**2)  # noqa: E731  Λ = 4 (MB/G)(L/C)² for E = 3G

    t0 = time.perf_counter()
    # 1. linear stability of the straight state: H(s) = H_el + s H_mag singular at s = Λ_cr
    model1 = cantilever_model(spec, device="cpu")
    control1 = model1.control(planar_field(spec, math.pi, 1.0))
    crit_eigen = critical_field_scale(model1, model1.state(), control1)
    t_eigen = time.perf_counter() - t0

    # 2. quasi-static sweep of B through the onset (warm-started continuation, one rod)
    model = cantilever_model(spec, device=device)
    field = planar_field(spec, phi, 0.0, device)
    control = model.control(field)
    solver = wr.SolverImplicit(model, tolerance=args.tolerance)
    sweep = np.linspace(0.8 * lam_cr, 1.3 * lam_cr, 26)
    state = model.state()
    sweep_theta, sweep_ok = [], True
    iterator = sweep
    if not args.quiet:
        from tqdm import tqdm

        iterator = tqdm(sweep, desc="B sweep", unit="step", leave=False)
    for lam in iterator:
        field.set(planar_field(spec, phi, lam).values)
        r = solver.relax(state, control)
        sweep_ok &= r.converged
        t = state.tangent.numpy()[-1]
        sweep_theta.append(abs(math.atan2(t[1], t[0])))
    sweep_theta = np.array(sweep_theta)
    # Post-buckling θ_L² ≈ c (Λ − Λ_cr) near onset: extrapolate a straight-line fit of the
    # deflected points within 10 % above the first deflected one.
    deflected = np.flatnonzero(sweep_theta > 1e-6)
    crit_sweep = float("nan")
    if deflected.size >= 2:
        first = deflected[0]
        sel = deflected[sweep[deflected] <= sweep[first] * 1.1]
        if sel.size < 2:
            sel = deflected[:2]
        c, b0 = np.polyfit(sweep[sel], sweep_theta[sel] ** 2, 1)
        crit_sweep = float(-b0 / c)

    # 3. post-buckling branch, one batched model
    loads = np.concatenate([np.linspace(0.5, 2.4, 5), np.linspace(2.6, 5.0, 7), np.linspace(6.0, max_load, 10)])
    model3 = cantilever_model(spec, rod_count=len(loads), device=device)
    control3 = model3.control(planar_field(spec, np.full(len(loads), phi), loads, device))
    state3 = model3.state()
    result3 = wr.SolverImplicit(model3, tolerance=args.tolerance).relax(state3, control3)
    t = state3.tangent.numpy()
    x = state3.x.numpy()
    es, ns, seg = model3.rod_edge_start.numpy(), model3.rod_node_start.numpy(), model3.rod_segments_np
    theta = np.array([abs(math.atan2(t[es[r] + seg[r] - 1, 1], t[es[r] + seg[r] - 1, 0])) for r in range(len(loads))])
    dy = np.array([abs(x[ns[r] + seg[r], 1]) for r in range(len(loads))]) / spec.length
    post = []
    for lam, th, ok in zip(loads, theta, result3.status):
        ref = analytic.tip_angle(math.pi - imperfection, lam)
        post.append({"load": float(lam), "mb_over_g": float(to_mbg(lam)), "tip_angle_deg": math.degrees(th),
                     "analytic_tip_angle_deg": math.degrees(ref), "error_deg": abs(math.degrees(th - ref)),
                     "status": ok})
    area = spec.section().area
    b_cr = crit_eigen * spec.bending_stiffness / (spec.magnetization * area * spec.length**2)
    out = {
        "segments": spec.segments,
        "slenderness_L_over_C": SLENDERNESS,
        "imperfection_deg": args.imperfection_deg,
        "critical_load_eigen": crit_eigen,
        "critical_load_sweep": crit_sweep,
        "analytic_critical_load": lam_cr,
        "critical_mb_over_g": float(to_mbg(crit_eigen)),
        "analytic_critical_mb_over_g": analytic.critical_mb_over_g_rectangular(SLENDERNESS),
        "critical_field_mT": b_cr * 1e3,
        "sweep": [{"load": float(l), "tip_angle_deg": math.degrees(th)} for l, th in zip(sweep, sweep_theta)],
        "sweep_converged": bool(sweep_ok),
        "post_buckling": post,
        "post_buckling_converged": result3.converged,
        "eigen_time_s": t_eigen,
        "post_buckling_solve_time_s": result3.solve_time_s,
    }
    if not args.quiet:
        print_table(["quantity", "value"], [
            ["Λ_cr, linear stability (eigen)", f"{crit_eigen:.6f}  ({(crit_eigen / lam_cr - 1) * 100:+.3f} %)"],
            ["Λ_cr, quasi-static sweep", f"{crit_sweep:.6f}  ({(crit_sweep / lam_cr - 1) * 100:+.3f} %)"],
            ["Λ_cr, closed form π²/4 (eq. 58)", f"{lam_cr:.6f}"],
            ["MB_cr/G (eq. 59: π²C²/(16L²))", f"{to_mbg(crit_eigen):.6f} (closed form {out['analytic_critical_mb_over_g']:.6f})"],
            [f"B_cr for G = 303 kPa, M = {spec.magnetization * 1e-3:g} kA/m",
             f"{b_cr * 1e3:.3f} mT (the paper prints 3.9 mT, from M = 114 kA/m; see MAGNETIZATION)"],
        ])
        print()
        print_table(["load Λ", "MB/G", "tip angle [deg]", "closed form", "error [deg]", "status"],
                    [[f"{p['load']:.3f}", f"{p['mb_over_g']:.5f}", f"{p['tip_angle_deg']:.4f}",
                      f"{p['analytic_tip_angle_deg']:.4f}", f"{p['error_deg']:.1e}", p["status"]] for p in post])
    write_json(args.json, out)
    path = plot_path(args.plot, "buckling.png")
    if path:
        plot(path, loads, theta, dy, crit_eigen, to_mbg)
    return 0 if (result3.converged and sweep_ok) else 1


if __name__ == "__main__":
    run_scene(main)

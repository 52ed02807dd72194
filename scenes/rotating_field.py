"""A magnetic cantilever following a slowly rotating uniform field: quasi-static sweeps of the
field angle forward (0 → 360°) and back, showing the snap-through and its hysteresis past 180°.

    python -m scenes.rotating_field --json out/rotating_field.json --plot out/rotating_field.png
    python -m scenes.rotating_field --load 20 --step-deg 2 --case tilted --tilt-deg 45
    python -m scenes.rotating_field --width 0.8e-3 --thickness 0.4e-3      # a strip: a hysteresis loop

The rod (axially magnetised, clamped at the origin along +x) sees B(φ) = |B| (cos φ u + sin φ v)
rotating right-handedly about an axis â: ``planar`` has â = +z, u = +x (the field turns in the
xy-plane, the bending plane); ``tilted`` tilts â by ``--tilt-deg`` from +z toward +x, so the field
plane leaves the xy-plane and the rod deforms in 3D. Each step relaxes from the previous step's
equilibrium (a quasi-static sequence: the field rotates slowly compared with the rod's dynamics),
so the rod stays on its branch past φ = 180° until that branch ends and it snaps through; the
backward sweep snaps at the mirror angle. The tip angle ψ is the angle of the tip tangent in the
field plane (from u, unwrapped along the sweep); its elevation is the angle out of that plane.
Planar steps with 0 < φ ≤ 180° on the forward sweep are compared with the closed-form elastica.

In 3D a rod of circular section has no metastable branch past 180°: rotating its bent centerline
about the clamp axis while the material frame counter-rotates costs no elastic energy (isotropic
bending, no twist) and, for φ > 180°, lowers the magnetic energy, so the equilibrium becomes a
saddle at once and the rod swings out of plane onto the mirror branch (the solver leaves the
saddle along that mode). A strip (``--width`` > ``--thickness``) resists the swing and stays on
its branch until an in-plane fold: a true hysteresis loop (Λ = 6: snap at ≈ 225° forward,
≈ 135° backward).
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, plot_path, print_table, run_scene, spec_from_args, write_json

#: A step is a snap-through when the tip angle departs from following the field, |Δψ − Δφ|, by
#: more than one field step and more than SNAP_MIN_DEG, or when the solver had to leave a saddle
#: (the previous branch ended in an unstable equilibrium).
SNAP_MIN_DEG = 30.0


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p, segments=50)
    f = p.add_argument_group("rotating field")
    s = f.add_mutually_exclusive_group()
    s.add_argument("--load", type=float, default=None, help="dimensionless load Lambda = M|B|A L^2/(E I) (default 6)")
    s.add_argument("--field-mt", type=float, default=None, help="field strength |B| [mT]")
    f.add_argument("--step-deg", type=float, default=5.0, help="field-angle step [deg]")
    f.add_argument("--tilt-deg", type=float, default=30.0,
                   help="tilted case: rotation axis tilted from +z toward +x [deg]")
    f.add_argument("--case", choices=("planar", "tilted", "both"), default="both")
    return p


def sweep_angles(step_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward 0 → 360° and backward 360° → 0 field angles [deg], each including both ends."""
    n = int(round(360.0 / step_deg))
    if n < 4 or abs(n * step_deg - 360.0) > 1e-9 * 360.0:
        raise ValueError(f"step_deg must divide 360 into at least 4 steps, got {step_deg!r}")
    fwd = np.linspace(0.0, 360.0, n + 1)
    return fwd, fwd[::-1].copy()


def tip_angles(model, state, basis) -> tuple[float, float]:
    """(in-plane angle from u [rad, (−π, π]], elevation out of the field plane [rad]) of the tip tangent."""
    from warp_rods import analysis

    u, v, a = basis
    t = analysis.material_frames(model, state)[2][-1]
    return math.atan2(float(t @ v), float(t @ u)), math.asin(float(np.clip(t @ a, -1.0, 1.0)))


def run_case(name, spec, model, solver, rotating, angles_fwd, angles_bwd, quiet) -> dict:
    from warp_rods import analysis

    basis = rotating.basis()
    control = model.control(rotating.field)
    state = model.state()
    out = {}
    steps = [("forward", angles_fwd), ("backward", angles_bwd)]
    step_deg = abs(float(angles_fwd[1] - angles_fwd[0]))
    prev = None
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(angles_fwd) + len(angles_bwd), desc=f"{name} sweep", unit="step", leave=False)
    for sweep, angles in steps:
        rows = []
        for phi_deg in angles:
            rotating.set_angle(math.radians(phi_deg))
            result = solver.relax(state, control)
            psi, elev = tip_angles(model, state, basis)
            if prev is not None:  # unwrap along the sweep
                psi += 2 * math.pi * round((prev - psi) / (2 * math.pi))
            prev = psi
            rows.append({
                "field_angle_deg": float(phi_deg),
                "tip_angle_deg": math.degrees(psi),
                "tip_elevation_deg": math.degrees(elev),
                "tip_position_over_L": (analysis.tip_position(model, state) / spec.length).tolist(),
                "converged": result.converged,
                "iterations": int(result.iterations[0]),
                "escapes": int(result.escapes[0]),
                "residual": float(result.residual[0]),
                "solve_time_s": result.solve_time_s,
            })
            if bar is not None:
                bar.update(1)
        snaps = []
        for a, b in zip(rows[:-1], rows[1:]):
            jump = b["tip_angle_deg"] - a["tip_angle_deg"]
            lag = jump - (b["field_angle_deg"] - a["field_angle_deg"])
            if abs(lag) > max(step_deg, SNAP_MIN_DEG) or b["escapes"] > 0:
                snaps.append({"field_angle_from_deg": a["field_angle_deg"], "field_angle_to_deg": b["field_angle_deg"],
                              "tip_angle_jump_deg": jump, "left_saddle": b["escapes"] > 0})
        out[sweep] = {"steps": rows, "snaps": snaps,
                      "converged": all(r["converged"] for r in rows),
                      "solve_time_s": sum(r["solve_time_s"] for r in rows)}
    if bar is not None:
        bar.close()
    # hysteresis: difference of the two branches at the same field angle (modulo a full turn)
    fwd = {r["field_angle_deg"]: r["tip_angle_deg"] for r in out["forward"]["steps"]}
    gap = []
    for r in out["backward"]["steps"]:
        d = r["tip_angle_deg"] - fwd[r["field_angle_deg"]]
        gap.append(abs(d - 360.0 * round(d / 360.0)))
    out["hysteresis_max_deg"] = float(max(gap))
    split = [r["field_angle_deg"] for r, g in zip(out["backward"]["steps"], gap) if g > 1.0]
    out["bistable_field_range_deg"] = [min(split), max(split)] if split else None
    u, v, a = basis
    out["basis"] = {"u": u.tolist(), "v": v.tolist(), "axis": a.tolist()}
    return out


def analytic_check(case: dict, load: float) -> dict:
    """Forward planar branch vs the closed-form tip angle (eq. 41) for 0 < φ ≤ 180°."""
    import analytic

    errs = []
    for r in case["forward"]["steps"]:
        phi = r["field_angle_deg"]
        if 0.0 < phi <= 180.0:
            ref = math.degrees(float(analytic.tip_angle(math.radians(phi), load)))
            errs.append((phi, ref, r["tip_angle_deg"] - ref))
    worst = max(errs, key=lambda e: abs(e[2]))
    return {"max_error_deg": abs(worst[2]), "at_field_angle_deg": worst[0], "points": len(errs),
            "reference": "analytic.tip_angle (paper eq. 41), non-inflectional branch"}


def plot(path: str, out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = out["cases"]
    fig, axes = plt.subplots(1, len(cases) + 1, figsize=(5.2 * (len(cases) + 1), 4.4))
    for ax, (name, case) in zip(axes, cases.items()):
        for sweep, style in (("forward", "o-"), ("backward", "s--")):
            st = case[sweep]["steps"]
            ax.plot([r["field_angle_deg"] for r in st], [r["tip_angle_deg"] for r in st], style, ms=2.5, lw=1.1,
                    label=f"{sweep} sweep")
        ax.plot([0, 360], [0, 360], ":", color="0.5", lw=0.8, label="tip along field")
        ax.set_xlabel("field angle φ [deg]")
        ax.set_ylabel("tip angle ψ in the field plane [deg]")
        ax.set_title(f"{name}: Λ = {out['load']:.3g}", fontsize=10)
        ax.axvline(180.0, color="0.7", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax = axes[-1]
    for name, case in cases.items():
        for sweep, style in (("forward", "-"), ("backward", "--")):
            st = case[sweep]["steps"]
            ax.plot([r["field_angle_deg"] for r in st], [r["tip_elevation_deg"] for r in st], style, lw=1.1,
                    label=f"{name} {sweep}")
    ax.set_xlabel("field angle φ [deg]")
    ax.set_ylabel("tip elevation out of the field plane [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import warp_rods as wr
    from warp_rods import fields as mg
    from warp_rods.rod.presets import cantilever_model
    from warp_rods.validation import check_device, check_finite, check_nonnegative, check_positive

    device = check_device(args.device)
    spec = spec_from_args(args)
    step = check_positive("step_deg", args.step_deg, "deg")
    fwd, bwd = sweep_angles(step)
    check_finite("tilt_deg", args.tilt_deg)
    if not -90.0 < args.tilt_deg < 90.0:
        raise ValueError(f"tilt_deg must be in (-90, 90) deg, got {args.tilt_deg!r}")
    if args.field_mt is not None:
        b_mag = check_nonnegative("field_mt", args.field_mt, "mT") * 1e-3
        load = spec.load_for_field(b_mag)
    else:
        load = check_nonnegative("load", 6.0 if args.load is None else args.load)
        b_mag = spec.field_for_load(load)
    tilt = math.radians(args.tilt_deg)
    setups = {"planar": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
              "tilted": ((math.sin(tilt), 0.0, math.cos(tilt)), (1.0, 0.0, 0.0))}
    names = list(setups) if args.case == "both" else [args.case]

    t0 = time.perf_counter()
    model = cantilever_model(spec, device=device)
    kw = dict(tolerance=args.tolerance, max_iterations=args.max_iterations)
    cases = {}
    build_time = None
    for name in names:
        axis, start = setups[name]
        rotating = mg.RotatingFieldSchedule(b_mag, axis=axis, start=start, device=device)
        solver = wr.SolverImplicit(model, **kw)
        if build_time is None:
            solver.relax(model.state(), model.control(rotating.field), max_iterations=1)  # builds every kernel
            build_time = time.perf_counter() - t0
        cases[name] = run_case(name, spec, model, solver, rotating, fwd, bwd, args.quiet)
        cases[name]["rotation_axis"] = list(axis)
    if "planar" in cases and load > 0.0:
        cases["planar"]["analytic"] = analytic_check(cases["planar"], load)
    converged = all(c[s]["converged"] for c in cases.values() for s in ("forward", "backward"))
    out = {"load": load, "field_mT": b_mag * 1e3, "step_deg": step, "tilt_deg": float(args.tilt_deg),
           "segments": spec.segments, "converged": converged, "build_time_s": build_time, "device": device,
           "cases": cases}
    if not args.quiet:
        rows = []
        for name, c in cases.items():
            for sweep in ("forward", "backward"):
                s = c[sweep]
                snaps = "; ".join(f"{x['field_angle_from_deg']:.0f}→{x['field_angle_to_deg']:.0f}° "
                                  f"(Δψ {x['tip_angle_jump_deg']:+.0f}°)" for x in s["snaps"]) or "none"
                unconv = sum(not r["converged"] for r in s["steps"])
                rows.append([name, sweep, snaps, f"{len(s['steps']) - unconv}/{len(s['steps'])}",
                             max(r["iterations"] for r in s["steps"]), s["solve_time_s"] * 1e3])
        print_table(["case", "sweep", "snap-through (field angle, tip jump)", "converged", "max iterations",
                     "solve time [ms]"], rows)
        for name, c in cases.items():
            rng = c["bistable_field_range_deg"]
            where = "nowhere" if rng is None else f"for φ in [{rng[0]:.0f}°, {rng[1]:.0f}°]"
            print(f"{name}: forward and backward branches differ (> 1°) {where}, by up to "
                  f"{c['hysteresis_max_deg']:.1f}° of tip angle")
        if "planar" in cases and "analytic" in cases["planar"]:
            a = cases["planar"]["analytic"]
            print(f"planar forward branch vs closed form (0 < φ ≤ 180°): max error {a['max_error_deg']:.2e}° "
                  f"at φ = {a['at_field_angle_deg']:.0f}°")
    write_json(args.json, out)
    path = plot_path(args.plot, "rotating_field.png")
    if path:
        plot(path, out)
    return 0 if converged else 1


if __name__ == "__main__":
    run_scene(main)

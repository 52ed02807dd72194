"""Contact validations 2–4 with the full numbers (the tests run a subset of these).

    python -m bench.contact_validation                      # ~40 s on 2 CPU cores
    python -m bench.contact_validation --json bench/results/contact_validation.json

* wall contact (``scenes.wall_contact``): φ = 90°, Λ = 5, wall 0.5 L and φ = 60°, Λ = 20, wall 0.3 L,
  N = 25, 50, 100, 200: errors against ``analytic.contact`` (nominal, and with the barrier's
  equilibrium gap taken out), observed orders;
* capstan (``scenes.capstan``): θ = 90°, 180°, μ = 0.05, 0.3, N = 100 and 150: steady force ratio
  against e^{μθ}; the bending-to-tension ratio swept 1e-5…1e-2 at θ = 180°, μ = 0.3;
* incline (``scenes.contact_setups.incline``): tan α / μ = 0.5, 0.95 (stick: creep per increment
  against ε(1 − √(1 − tan α/μ))) and 1.05, 2 (slide: displacement of the first increment).
"""

from __future__ import annotations

import math
import time


def wall_table(device: str) -> list[dict]:
    from scenes.wall_contact import run
    from warp_rods.rod.presets import CantileverSpec

    rows = []
    for phi_deg, load, wall in ((90.0, 5.0, 0.5), (60.0, 20.0, 0.3)):
        for n in (25, 50, 100, 200):
            o = run(CantileverSpec(segments=n), math.radians(phi_deg), load, wall, device=device)
            rows.append({"phi_deg": phi_deg, "load": load, "wall": wall, "segments": n, "status": o["status"],
                         "iterations": o["iterations"], "solve_time_s": o["solve_time_s"],
                         "gap_over_L": o["tip_gap_over_L"], "reaction": -o["reaction"][1],
                         "reaction_reference": o["reference"]["reaction"], "error": o["error"],
                         "error_gap_corrected": o["error_gap_corrected"]})
    for r in rows:
        prev = next((q for q in rows if q["phi_deg"] == r["phi_deg"] and q["segments"] == r["segments"] // 2), None)
        r["order"] = None if prev is None else {
            k: math.log2(prev["error_gap_corrected"][k] / r["error_gap_corrected"][k])
            for k in ("tip_angle_deg", "tip_position_over_L", "reaction_relative")}
    return rows


def capstan_table(device: str) -> tuple[list[dict], list[dict]]:
    from scenes.capstan import run

    rows = []
    for n in (100, 150):
        for turn in (90.0, 180.0):
            for mu in (0.05, 0.3):
                o = run(math.radians(turn), mu, segments=n, device=device)
                rows.append({k: o[k] for k in ("turn_deg", "mu", "segments", "force_ratio", "expected_ratio",
                                               "relative_error", "ratio_ripple", "steady", "converged",
                                               "iterations", "max_penetration_m", "max_penetration_dense_m",
                                               "bending_over_tension", "axial_strain_at_base", "solve_time_s")})
    sweep = []
    for e_mod, scale in ((1.2e5, 1000.0), (1.2e6, 100.0), (1.2e7, 10.0), (1.2e8, 1.0)):
        o = run(math.pi, 0.3, segments=100, youngs_modulus=e_mod, stretch_scale=scale, device=device)
        sweep.append({"bending_over_tension": o["bending_over_tension"], "force_ratio": o["force_ratio"],
                      "relative_error": o["relative_error"], "converged": o["converged"], "steady": o["steady"]})
    return rows, sweep


def incline_table(device: str) -> list[dict]:
    from scenes.contact_setups import incline

    rows = []
    for mu in (0.05, 0.3):
        for ratio in (0.5, 0.95, 1.05, 2.0):
            o = incline(math.atan(ratio * mu), mu, increments=2 if ratio < 1 else 0, device=device)
            eps = o["slip_length_m"]
            rows.append({"mu": mu, "tan_alpha_over_mu": ratio, "slip_length_m": eps,
                         "predicted_creep_over_eps": (1.0 - math.sqrt(1.0 - ratio)) if ratio < 1 else None,
                         "downhill_over_eps": [s["downhill_m"] / eps for s in o["steps"]],
                         "status": [s["status"] for s in o["steps"]],
                         "iterations": [s["iterations"] for s in o["steps"]]})
    return rows


def main(argv=None) -> int:
    from scenes.common import create_parser, print_table, write_json
    from warp_rods.validation import check_device

    args = create_parser(__doc__.splitlines()[0]).parse_args(argv)
    device = check_device(args.device)
    t0 = time.perf_counter()
    wall = wall_table(device)
    cap, sweep = capstan_table(device)
    inc = incline_table(device)
    print("wall contact (errors vs solve_bvp; 'corr.' = reference at the wall minus the barrier gap)")
    print_table(["φ", "Λ", "N", "status", "its", "ms", "gap/L", "tip° err", "tip/L err", "R rel err", "corr. tip°",
                 "order"], [[r["phi_deg"], r["load"], r["segments"], r["status"], r["iterations"],
                             f"{1e3 * r['solve_time_s']:.1f}", f"{r['gap_over_L']:.2e}",
                             f"{r['error']['tip_angle_deg']:.3e}", f"{r['error']['tip_position_over_L']:.3e}",
                             f"{r['error']['reaction_relative']:.3e}", f"{r['error_gap_corrected']['tip_angle_deg']:.3e}",
                             "—" if r["order"] is None else f"{r['order']['tip_angle_deg']:.3f}"] for r in wall])
    print()
    print("capstan (steady pull force / dead load vs e^(μθ))")
    print_table(["θ", "μ", "N", "ratio", "e^(μθ)", "error %", "ripple %", "steady", "converged", "its (max)", "s"],
                [[r["turn_deg"], r["mu"], r["segments"], f"{r['force_ratio']:.5f}", f"{r['expected_ratio']:.5f}",
                  f"{100 * r['relative_error']:+.3f}", f"{100 * r['ratio_ripple']:.2f}", r["steady"], r["converged"],
                  max(r["iterations"]), f"{r['solve_time_s']:.1f}"] for r in cap])
    print_table(["E·I/(T ρ²)", "ratio", "error %"], [[f"{s['bending_over_tension']:.1e}", f"{s['force_ratio']:.5f}",
                                                      f"{100 * s['relative_error']:+.3f}"] for s in sweep])
    print()
    print("incline (downhill displacement per increment / slip length ε)")
    print_table(["μ", "tan α/μ", "predicted creep/ε", "measured/ε", "status"],
                [[r["mu"], r["tan_alpha_over_mu"], "—" if r["predicted_creep_over_eps"] is None else
                  f"{r['predicted_creep_over_eps']:.5f}", ", ".join(f"{v:.5g}" for v in r["downhill_over_eps"]),
                  ", ".join(r["status"])] for r in inc])
    elapsed = time.perf_counter() - t0
    print(f"\n{elapsed:.1f} s")
    from bench.common import machine_info

    write_json(args.json, {"device": device, "machine": machine_info(), "wall": wall, "capstan": cap,
                           "capstan_bending_sweep": sweep, "incline": inc, "elapsed_s": elapsed})
    return 0


if __name__ == "__main__":
    from scenes.common import run_scene

    run_scene(main)

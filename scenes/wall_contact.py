"""A magnetic cantilever bent by a uniform field until its tip presses on a flat wall, against an
independent ``solve_bvp`` of the elastica with an unknown tip reaction (validation 2 of the contact term).

    python -m scenes.wall_contact --phi-deg 90 --load 5 --wall-distance 0.5 --plot out/wall.png --json out/wall.json

The rod (the reference cantilever: clamped at the origin along +x, axial magnetisation) bends in
the xy-plane towards the wall y = h (``--wall-distance`` h in units of L); the wall is one face of
a box lumen whose other faces are far away. Contact is frictionless (the reference has a normal
reaction only). The reference (:func:`analytic.contact.wall_contact_reference`) solves
θ'' + Λ sin(φ − θ) − R cos θ = 0 with the rod's surface on the wall at the tip, R unknown, at
collocation tolerance 1e-10, with the rod's own stiffness ratio E·A·L²/(E·I) (axial strain from
the reaction).

The barrier keeps a small equilibrium gap between the rod surface and the wall, bounded by the
barrier's activation distance d̂ (``--activation-distance``, default 1e-5 L): the gap is reported and
is an error source of order the gap itself in the tip position.
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, plot_path, print_table, run_scene, spec_from_args, write_json

DEFAULT_PHI_DEG = 90.0
DEFAULT_LOAD = 5.0
DEFAULT_WALL = 0.5  # L
DEFAULT_ACTIVATION = 1e-6  # L


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p)
    g = p.add_argument_group("field and wall")
    g.add_argument("--phi-deg", type=float, default=DEFAULT_PHI_DEG, help="field angle in the xy-plane from +x [deg]")
    g.add_argument("--load", type=float, default=DEFAULT_LOAD, help="dimensionless load Lambda = M|B|A L^2/(E I)")
    g.add_argument("--wall-distance", type=float, default=DEFAULT_WALL,
                   help="wall height h: the plane y = h*L (h in units of L, above the clamp axis)")
    g.add_argument("--activation-distance", type=float, default=None,
                   help=f"barrier activation distance [m] (default {DEFAULT_ACTIVATION:g} L)")
    return p


def run(spec, phi: float, load: float, wall: float, *, activation_distance: float | None = None,
        stiffness: float | None = None,
        tolerance: float = 1e-8, max_iterations: int = 500, device: str = "cpu", reference: bool = True,
        gap_corrected: bool = True) -> dict:
    """Relax the cantilever against the wall and compare with the reference.

    ``phi`` [rad], ``load`` Λ, ``wall`` h / L, ``activation_distance`` [m] (default 1e-5 L),
    ``stiffness`` κ [N/m²] of the barrier (default: the tip force max(Λ, 1)·E·I/L² is held at a
    gap of ĝ/2).
    Returns a dict (lengths in L, forces in E·I/L² unless the key names a unit).
    """
    import warp_rods as wr
    from warp_rods import analysis
    from warp_rods.rod.presets import cantilever_model, planar_field
    from warp_rods.terms import default_terms
    from warp_rods.terms.contact import ContactTerm
    from warp_rods.validation import check_positive

    from .contact_setups import contact_nodal_forces, sample_clearance, wall_lumen

    length = spec.length
    radius = spec.radius if (spec.width is None and spec.thickness is None) else None
    if radius is None:
        raise ValueError("wall_contact needs a circular section (--radius), the reference's contact radius")
    if not (math.isfinite(wall) and wall * length > radius):
        raise ValueError(f"wall_distance must be finite and exceed the rod radius / L ({radius / length:.4g}), "
                         f"got {wall!r}")
    d_hat = DEFAULT_ACTIVATION * length if activation_distance is None else check_positive(
        "activation_distance", activation_distance, "m")
    model = cantilever_model(spec, device=device)
    control = model.control(planar_field(spec, phi, load, device))
    lumen = wall_lumen(wall * length, length)
    state = model.state()
    ei = spec.bending_stiffness
    f_scale = ei / length**2
    if stiffness is None:
        # The tip reaction is a point force carried by the tip node's sample alone (weight w = h/(2S)
        # [m]): pick κ so that a force max(Λ, 1)·E·I/L² holds it at g = ĝ/2 (barrier force per
        # length 1.19 κ ĝ there), whatever the load. (The term's default, made for line loads of
        # order E·I/L³, leaves 0.02–0.1 ĝ here; the gap must stay well above the float64 clearance's
        # round-off, ~1e-17 m, or the barrier force's noise exceeds the residual tolerance: the
        # term's first default, 100× softer, stalled at 1e-3 ĝ.)
        probe = ContactTerm(lumen, friction=0.0, activation_distance=d_hat)
        probe.sample_points(model, state)  # lays out the samples
        w_tip = float(probe.sample_w.numpy()[-1])
        stiffness = max(load, 1.0) * f_scale / (1.19 * w_tip * d_hat)
    contact = ContactTerm(lumen, friction=0.0, activation_distance=d_hat, stiffness=stiffness)
    terms = default_terms(model, control) + [contact]
    solver = wr.SolverImplicit(model, terms, tolerance=tolerance, max_iterations=max_iterations)
    t0 = time.perf_counter()
    result = solver.relax(state, control)
    wall_s = time.perf_counter() - t0
    forces = contact_nodal_forces(model, state, control, contact)
    total = forces.sum(axis=0)
    line = analysis.centerline(model, state) / length
    tip = line[-1]
    angle = analysis.planar_tip_angle(model, state)
    react = analysis.base_reaction(model, state, control, terms)
    out = {
        "phi_deg": math.degrees(phi),
        "load": load,
        "wall_distance_over_L": wall,
        "radius_over_L": radius / length,
        "segments": spec.segments,
        "activation_distance_m": d_hat,
        "activation_distance_over_L": d_hat / length,
        "barrier_stiffness_N_per_m2": stiffness,
        "stiffness_ratio": float(model.rod_stiffness_ratio_np[0]),
        "converged": result.converged,
        "status": result.status[0],
        "iterations": int(result.iterations[0]),
        "residual": float(result.residual[0]),
        "tolerance": float(result.tolerance[0]),
        "solve_time_s": wall_s,
        "tip_angle_deg": math.degrees(angle),
        "tip_position_over_L": tip.tolist(),
        "tip_gap_over_L": wall - radius / length - float(tip[1]),
        "reaction": (total / f_scale).tolist(),
        "reaction_N": total.tolist(),
        "contact_nodes": int(np.count_nonzero(np.linalg.norm(forces, axis=1) > 1e-12 * max(np.abs(total).max(), 1e-300))),
        "base_reaction_N": react["force"],
        "min_sample_clearance_m": sample_clearance(model, state, lumen),
        "centerline_over_L": line.tolist(),
    }
    out["min_clearance_m"] = float(contact.min_clearance(model, state))  # at the term's samples
    out["max_penetration_m"] = float(contact.max_penetration(model, state))
    out["max_axial_strain"] = analysis.max_axial_strain(model, state)
    if reference:
        from analytic.contact import wall_contact_reference

        ref = wall_contact_reference(phi, load, wall, radius / length,
                                     stiffness_ratio=float(model.rod_stiffness_ratio_np[0]))
        r_line = ref.centerline(len(line))
        out["reference"] = {
            "reaction": ref.reaction,
            "tip_angle_deg": math.degrees(ref.tip_angle),
            "tip_position_over_L": list(ref.tip_position),
            "tip_contact_only": ref.tip_contact_only,
            "tol": ref.tol,
            "centerline_over_L": r_line.tolist(),
        }
        if not ref.tip_contact_only:
            out["reference_note"] = ("the reference is not a tip-only contact (reaction < 0 or the rod's "
                                     "highest point is not its tip): no error reported")
        out["error"] = {} if not ref.tip_contact_only else {
            "tip_angle_deg": abs(math.degrees(angle - ref.tip_angle)),
            "tip_position_over_L": float(np.hypot(tip[0] - ref.tip_position[0], tip[1] - ref.tip_position[1])),
            "reaction_relative": abs(-total[1] / f_scale - ref.reaction) / abs(ref.reaction),
            "reaction_tangential": abs(total[0] / f_scale) / abs(ref.reaction),
            "centerline_max_over_L": float(np.max(np.linalg.norm(line[:, :2] - r_line, axis=1))),
        }
        if ref.tip_contact_only and gap_corrected:
            # the same reference with the wall where the barrier holds the rod (h − gap): what is
            # left is the discretisation error alone
            gap = out["tip_gap_over_L"]
            ref_g = wall_contact_reference(phi, load, wall - gap, radius / length,
                                           stiffness_ratio=float(model.rod_stiffness_ratio_np[0]))
            out["error_gap_corrected"] = {
                "tip_angle_deg": abs(math.degrees(angle - ref_g.tip_angle)),
                "tip_position_over_L": float(np.hypot(tip[0] - ref_g.tip_position[0], tip[1] - ref_g.tip_position[1])),
                "reaction_relative": abs(-total[1] / f_scale - ref_g.reaction) / abs(ref_g.reaction),
            }
    return out


def plot(path: str, out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    line = np.asarray(out["centerline_over_L"])
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(line[:, 0], line[:, 1], "o-", ms=2.0, lw=1.2, label=f"warp_rods (N = {out['segments']})")
    if "reference" in out:
        r = np.asarray(out["reference"]["centerline_over_L"])
        ax.plot(r[:, 0], r[:, 1], "k--", lw=1.2, label="solve_bvp with tip reaction")
    h = out["wall_distance_over_L"]
    ax.axhline(h, color="0.3", lw=2.0)
    ax.fill_between([-0.05, 1.1], h, h + 0.04, color="0.8")
    tip = line[-1]
    rx, ry = out["reaction"][0], out["reaction"][1]
    s = 0.05 / max(math.hypot(rx, ry), 1e-300)
    ax.annotate("", xy=(tip[0] + s * rx, tip[1] + s * ry), xytext=(tip[0], tip[1]),
                arrowprops=dict(arrowstyle="->", color="C3"))
    ax.set_aspect("equal")
    ax.set_xlim(-0.05, 1.1)
    ax.set_xlabel("x / L")
    ax.set_ylabel("y / L")
    title = f"φ = {out['phi_deg']:.4g}°, Λ = {out['load']:.4g}, wall y = {h:.4g} L"
    if out.get("error"):
        title += f"\ntip angle error {out['error']['tip_angle_deg']:.1e}°, reaction error {out['error']['reaction_relative']:.1e}"
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from warp_rods.validation import check_device, check_finite, check_range

    spec = spec_from_args(args)
    check_finite("phi_deg", args.phi_deg)
    phi = math.radians(check_range("phi_deg", args.phi_deg, 0.0, 180.0, low_open=True))
    load = check_range("load", args.load, 0.0, 1e4, low_open=True)
    device = check_device(args.device)
    out = run(spec, phi, load, args.wall_distance, activation_distance=args.activation_distance,
              tolerance=args.tolerance, max_iterations=args.max_iterations, device=device)
    out["device"] = device
    if not args.quiet:
        rows = [
            ["status", f"{out['status']} ({out['iterations']} iterations, residual {out['residual']:.2e})"],
            ["tip angle [deg]", f"{out['tip_angle_deg']:.6f}"],
            ["tip / L", np.array2string(np.asarray(out["tip_position_over_L"]), precision=6)],
            ["wall reaction [EI/L^2]", np.array2string(np.asarray(out["reaction"][:2]), precision=6)],
            ["gap at the tip [L]", f"{out['tip_gap_over_L']:.3e}"],
            ["min sample clearance [m]", f"{out['min_sample_clearance_m']:.3e}"],
        ]
        if out.get("error"):
            ref, err = out["reference"], out["error"]
            rows += [
                ["reference tip angle [deg]", f"{ref['tip_angle_deg']:.6f}"],
                ["reference reaction [EI/L^2]", f"{ref['reaction']:.6f}"],
                ["tip angle error [deg]", f"{err['tip_angle_deg']:.2e}"],
                ["tip position error [L]", f"{err['tip_position_over_L']:.2e}"],
                ["reaction error (relative)", f"{err['reaction_relative']:.2e}"],
            ]
        print_table(["quantity", "value"], rows)
        if "reference_note" in out:
            print(out["reference_note"])
    write_json(args.json, out)
    path = plot_path(args.plot, "wall_contact.png")
    if path:
        plot(path, out)
    return 0 if out["converged"] else 1


if __name__ == "__main__":
    run_scene(main)

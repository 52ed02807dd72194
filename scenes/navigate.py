"""Navigate a magnetic guidewire through a 3D vessel to a target, steered by an external field.

    python -m scenes.navigate                                  # phantom, aneurysm, browser viewer
    python -m scenes.navigate --test --viewer null             # headless check (exit 1 unless reached)
    python -m scenes.navigate --vessel arch.stl --units mm --inlet X Y Z --target-point X Y Z
    python -m scenes.navigate --vessel aorta.stl --units mm --list-openings [--json out.json]
    python -m scenes.navigate --vessel closed.stl --units mm --inlet X Y Z --inlet-dir 0 1 0 --target-point X Y Z
    python -m scenes.navigate --case aorta_vmtk --test --viewer null           # a named case (cases.PRESETS)

The default vessel is the procedural phantom (``--seed``) with its aneurysm as the target
(``--target NAME`` picks another named target). A user's own lumen mesh (STL/OBJ/PLY/VTP/VTK, open
at its openings or closed, normals either way) is given with ``--vessel PATH --units mm|cm|m`` and
the inlet and target points in the mesh's units; the inlet is opening ``--inlet-opening K`` (see
``--list-openings``) or the opening nearest to ``--inlet``; a closed surface (or an inlet point away
from the openings) with ``--inlet-dir`` is cut open by the plane through ``--inlet`` normal to it,
and what was cut is printed. ``--case NAME`` runs a named real or generated case. The route is planned from the mesh alone (voxel flood and clearance-weighted
Dijkstra, :mod:`warp_rods.vessels.route`).

The guidewire (defaults from Kim et al., Sci. Robot. 2019, see :mod:`warp_rods.navigation.robot`)
starts in a straight introducer sheath behind the inlet and is pushed in by increments of
``--increment-mm`` from its clamped proximal end, each increment relaxed quasi-statically with
frictional wall contact (no sample of the rod's surface ever crosses the wall); the controller
(:mod:`warp_rods.navigation.steering`) sets a uniform field, or places a permanent magnet, every
increment so that the magnetised tip follows the route, and retracts and retries when the tip
takes a wrong branch. "Reached": the tip's arc length along the route within ``--reach-mm`` of the
target's, with the tip inside the target's vessel (:mod:`warp_rods.navigation.reach`). ``--json``
adds the per-increment record (control, wall and insertion forces, depth, progress, events);
``--plot`` also writes ``<name>_history.png`` (those against insertion depth).
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import create_parser, plot_path, print_table, run_scene, write_json

MAX_INCREMENT_MM = 5.0


def build_parser():
    from warp_rods.navigation.robot import (DEFAULT_BODY_MODULUS, DEFAULT_DISTAL_MODULUS, DEFAULT_MAGNETIZATION,
                                            DEFAULT_RADIUS, DEFAULT_TIP_LENGTH, DEFAULT_TIP_MODULUS)

    p = create_parser(__doc__.splitlines()[0])
    p.add_argument("--viewer", choices=("viser", "null"), default="viser")
    p.add_argument("--port", type=int, default=8080, help="viser port (0: any free port)")
    p.add_argument("--test", action="store_true",
                   help="headless check: exit 1 unless the target is reached with no penetration")
    v = p.add_argument_group("vessel")
    v.add_argument("--seed", type=int, default=0, help="procedural phantom seed")
    v.add_argument("--target", default="aneurysm", help="named target of the phantom")
    v.add_argument("--case", default=None, help="a named case (real anatomies, generated user-style meshes): "
                   "aorta_vmtk, carotid_gmsh, capped_phantom, arch_descending, coarse_arch; --target picks its target")
    v.add_argument("--vessel", metavar="PATH", default=None, help="your own lumen mesh (STL/OBJ/PLY/VTP/VTK)")
    v.add_argument("--units", choices=("mm", "cm", "m"), default=None, help="units of --vessel and of the points")
    v.add_argument("--list-openings", action="store_true",
                   help="print the openings of --vessel (index, centre, radius, inward normal; mesh units) and exit")
    v.add_argument("--inlet-opening", type=int, metavar="K", default=None,
                   help="insert through opening K of --list-openings (instead of --inlet)")
    v.add_argument("--inlet", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="a point at the inlet opening, or inside a closed vessel's end (mesh units)")
    v.add_argument("--inlet-dir", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="insertion direction (into the lumen): checked against the opening, or the normal of the "
                        "plane that cuts a closed surface open at --inlet")
    v.add_argument("--target-point", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="target point inside the lumen (mesh units)")
    r = p.add_argument_group("guidewire (SI units)")
    r.add_argument("--length", type=float, default=None, help="rod length [m] (default: route length x 1.2 + 20 mm)")
    r.add_argument("--diameter", type=float, default=2 * DEFAULT_RADIUS, help="rod diameter [m]")
    r.add_argument("--tip-length", type=float, default=DEFAULT_TIP_LENGTH, help="magnetised tip length [m]")
    r.add_argument("--tip-modulus", type=float, default=DEFAULT_TIP_MODULUS, help="tip Young's modulus [Pa]")
    r.add_argument("--body-modulus", type=float, default=DEFAULT_BODY_MODULUS,
                   help="proximal body (nitinol-cored) effective Young's modulus [Pa]")
    r.add_argument("--distal-modulus", type=float, default=DEFAULT_DISTAL_MODULUS,
                   help="modulus of the 40 mm of body behind the tip (tapered core) [Pa]")
    r.add_argument("--magnetization", type=float, default=DEFAULT_MAGNETIZATION,
                   help="tip remanent magnetisation [A/m] (axial)")
    r.add_argument("--max-edge", type=float, default=None,
                   help="longest (proximal) edge [m] (default: the median lumen radius, 1.5-5 mm)")
    n = p.add_argument_group("navigation")
    n.add_argument("--source", choices=("uniform", "magnet"), default="uniform",
                   help="uniform field (electromagnetic navigation system) or a permanent magnet's pose")
    n.add_argument("--increment-mm", type=float, default=1.0,
                   help=f"insertion per increment [mm], in (0, {MAX_INCREMENT_MM:g}]")
    n.add_argument("--friction", type=float, default=0.05, help="wall friction coefficient mu (hydrogel skin)")
    n.add_argument("--max-field-mt", type=float, default=30.0, help="largest field the controller uses [mT]")
    n.add_argument("--max-steps", type=int, default=None, help="cap on increments (default: from the rod length)")
    n.add_argument("--speed-mm-s", type=float, default=10.0, help="insertion speed in the viewer [mm/s]")
    p.add_argument("--seconds", type=float, default=0.0, help="viser: run this long, then exit (0: until Ctrl-C)")
    add_steering_flags(p)
    return p


def add_steering_flags(p) -> None:
    """Steering limits and the reach criterion (warp_rods.navigation.limits / reach)."""
    from warp_rods.navigation.limits import SteeringLimits

    d = SteeringLimits()
    s = p.add_argument_group("steering limits and reach")
    s.add_argument("--reach-mm", type=float, default=2.0,
                   help="reached: tip within this arc length along the route of the target [mm], inside its vessel")
    s.add_argument("--max-field-step-mt", type=float, default=d.max_field_step * 1e3,
                   help="largest field change per increment [mT]")
    s.add_argument("--max-turn-deg", type=float, default=d.max_turn_deg,
                   help="largest field direction (or magnet axis) change per increment [deg]")
    s.add_argument("--magnet-distance-mm", type=float, nargs=2, metavar=("MIN", "MAX"),
                   default=(d.min_distance * 1e3, d.max_distance * 1e3), help="magnet centre to tip distance bounds [mm]")
    s.add_argument("--max-magnet-step-mm", type=float, default=d.max_magnet_step * 1e3,
                   help="largest magnet translation per increment [mm]")
    s.add_argument("--open-loop", action="store_true",
                   help="closed-form elastica commands only (no sensitivity feedback), still rate limited")


def steering_limits(args):
    """The SteeringLimits of the flags (ValueError naming the flag's parameter when out of range)."""
    from warp_rods.navigation.limits import SteeringLimits

    check_reach = float(args.reach_mm)
    if not (math.isfinite(check_reach) and check_reach > 0.0):
        raise ValueError(f"reach_mm must be > 0 (mm), got {args.reach_mm}")
    return SteeringLimits(max_field=args.max_field_mt * 1e-3, max_field_step=args.max_field_step_mt * 1e-3,
                          max_turn_deg=args.max_turn_deg, min_distance=args.magnet_distance_mm[0] * 1e-3,
                          max_distance=args.magnet_distance_mm[1] * 1e-3, max_magnet_step=args.max_magnet_step_mm * 1e-3,
                          closed_loop=not args.open_loop)


def _check_args(args):
    from warp_rods.validation import check_device, check_positive

    check_device(args.device)
    inc = check_positive("increment_mm", args.increment_mm, "mm")
    if inc > MAX_INCREMENT_MM:
        raise ValueError(f"increment_mm must be in (0, {MAX_INCREMENT_MM:g}] mm, got {args.increment_mm}")
    if not (math.isfinite(args.friction) and args.friction >= 0.0):
        raise ValueError(f"friction must be >= 0 and finite, got {args.friction}")
    check_positive("max_field_mt", args.max_field_mt, "mT")
    steering_limits(args)  # the steering flags' ranges (SteeringLimits validates them)
    check_positive("speed_mm_s", args.speed_mm_s, "mm/s")
    if not (math.isfinite(args.seconds) and args.seconds >= 0.0):
        raise ValueError(f"seconds must be >= 0, got {args.seconds}")
    for name in ("diameter", "tip_length", "tip_modulus", "body_modulus", "distal_modulus"):
        check_positive(name, getattr(args, name))
    if args.length is not None:
        check_positive("length", args.length, "m")
    if args.vessel is not None and args.case is not None:
        raise ValueError("--vessel and --case exclude each other: give one")
    if args.vessel is not None:
        if args.units is None:
            raise ValueError("--vessel needs --units mm, cm or m (the units of the mesh and of the points)")
        if args.list_openings:
            return
        if args.inlet is not None and args.inlet_opening is not None:
            raise ValueError("--inlet and --inlet-opening exclude each other: give one")
        if (args.inlet is None and args.inlet_opening is None) or args.target_point is None:
            raise ValueError("--vessel needs --inlet X Y Z (a point at the inlet opening) or --inlet-opening K, "
                             "and --target-point X Y Z")
    elif args.list_openings:
        raise ValueError("--list-openings applies to --vessel PATH --units U")
    elif (args.inlet is not None or args.target_point is not None or args.inlet_opening is not None
          or args.inlet_dir is not None):
        raise ValueError("--inlet/--inlet-dir/--inlet-opening/--target-point apply to --vessel; a phantom's or a "
                         "case's target is chosen with --target NAME")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {args.max_steps}")


def list_openings(args) -> int:
    """--list-openings: one line per opening (mesh units), JSON with --json; exit 0."""
    from warp_rods.navigation.cases import list_openings as openings_of
    from warp_rods.vessels import load_lumen

    lumen = load_lumen(args.vessel, units=args.units)
    rows = openings_of(lumen)
    write_json(args.json, {"vessel": args.vessel, "units": args.units, "openings": rows})
    if not rows:
        print(f"{args.vessel}: no openings (a closed surface): cut it open with --inlet X Y Z --inlet-dir DX DY DZ")
    for o in rows:
        c, n = ", ".join(f"{x:.4g}" for x in o["center"]), ", ".join(f"{x:.4f}" for x in o["normal"])
        flat = "" if o["planar"] else f"  not planar ({o['deviation']:.2f} of its radius): outlet only"
        print(f"#{o['index']}  centre ({c}) {args.units}  radius {o['radius']:.4g} {args.units}  "
              f"inward normal ({n}){flat}")
    return 0


def build_case(args):
    from warp_rods.navigation.cases import PRESETS, check_target, phantom_case, preset_case, user_case
    from warp_rods.vessels.lumen import UNITS

    units = args.units
    if args.case is not None:
        case = preset_case(args.case, None if args.target == "aneurysm" and args.case != "capped_phantom"
                           else args.target)
        units = PRESETS[args.case]["units"]
    elif args.vessel is None:
        case = phantom_case(args.seed, args.target)
    else:
        case = user_case(args.vessel, units=args.units, inlet=args.inlet, target=args.target_point,
                         inlet_dir=args.inlet_dir, inlet_opening=args.inlet_opening)
    if getattr(case.lumen, "cut", None) is not None and not args.quiet:
        print(f"{case.name}: {case.lumen.cut.describe(units)}")
    check_target(case.lumen, case.target, 0.5 * args.diameter, scale=UNITS[units or "m"], unit=units or "m")
    return case


def build_navigator(args, case, route):
    from warp_rods.navigation.navigator import Navigator
    from warp_rods.navigation.robot import GuidewireSpec

    radius = 0.5 * args.diameter
    length = args.length if args.length is not None else 1.2 * route.length + 0.02
    from warp_rods.navigation.robot import max_edge_for

    max_edge = args.max_edge if args.max_edge is not None else max_edge_for(route.clearance)
    spec = GuidewireSpec(length=length, radius=radius, tip_length=args.tip_length, tip_modulus=args.tip_modulus,
                         body_modulus=args.body_modulus, distal_modulus=args.distal_modulus,
                         magnetization=args.magnetization,
                         max_edge=max(max_edge, 1e-3))
    return Navigator(spec, case.lumen, case.inlet, route, case.target, source=args.source,
                     increment=args.increment_mm * 1e-3, friction=args.friction, device=args.device,
                     limits=steering_limits(args), reach_tolerance=args.reach_mm * 1e-3)


def summary(nav, res, route, setup_time: float) -> dict:
    from warp_rods.navigation.record import history_columns

    steps = max(res.steps, 1)
    return {
        "reach": nav.reach.as_dict(),
        "tip_arc_error_m": res.tip_arc_error,
        "furthest_arc_length_m": res.furthest_s,
        "furthest_position_m": res.furthest_position,
        "failure_reason": None if res.reached else res.message,
        "limits": nav.limits.as_dict(),
        "sensitivity_failures": nav.sensitivity_failures,
        "history": history_columns(nav.history),
        "reached": res.reached,
        "outcome": res.outcome,
        "message": res.message,
        "target": nav.target,
        "target_m": nav.target,
        "reach_tolerance_m": nav.reach_tolerance,  # along the route (arc length)
        "tip_position_m": res.tip_position,
        "tip_distance_to_target_m": res.tip_distance_to_target,
        "insertion_length_m": res.insertion_length,
        "rod_length_m": nav.spec.length,
        "rod_radius_m": nav.spec.radius,
        "segments": nav.insertion.guidewire.segments,
        "route_length_m": route.length,
        "route_min_clearance_m": route.min_clearance,
        "final_centerline_m": res.centerline,
        "tip_trail_m": res.trail,
        "max_penetration_m": res.max_penetration,
        "min_clearance_m": res.min_clearance,
        "retractions": res.retractions,
        "retraction_events": nav.events,
        "failed_relaxations": nav.relax_failures,
        "steps": res.steps,
        "relaxations": res.relaxes,
        "solver_iterations": res.iterations,
        "iterations_per_step": res.iterations / steps,
        "wall_time_s": res.wall_time_s,
        "solve_time_s": res.solve_time_s,
        "setup_time_s": setup_time,
        "frames_per_second": res.steps / max(res.wall_time_s, 1e-9),
        "source": nav.source,
        "increment_m": nav.increment,
        "friction": nav.insertion.friction,
    }


def plot(path, case, route, res, nav) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    v, f = case.lumen.vertices, case.lumen.faces[~case.lumen.cap_faces]
    centre = v.mean(axis=0)
    _, _, axes = np.linalg.svd(v - centre, full_matrices=False)
    to2 = lambda p: (np.asarray(p) - centre) @ axes[:2].T * 1e3  # noqa: E731  (mm, principal plane)
    fig, ax = plt.subplots(figsize=(8, 7))
    ax.add_collection(PolyCollection(to2(v)[f], facecolors=(0.75, 0.25, 0.25, 0.06), edgecolors="none"))
    r2 = to2(route.points)
    ax.plot(r2[:, 0], r2[:, 1], "--", color="tab:blue", lw=1, label="planned route")
    t2 = to2(res.trail)
    ax.plot(t2[:, 0], t2[:, 1], "-", color="tab:green", lw=0.8, alpha=0.8, label="tip trail")
    c2 = to2(res.centerline)
    ax.plot(c2[:, 0], c2[:, 1], "-", color="k", lw=1.6, label="guidewire (final)")
    tip = nav.insertion.guidewire.tip_edges
    ax.plot(c2[tip[0]:, 0], c2[tip[0]:, 1], "-", color="tab:orange", lw=2.5, label="magnetised tip")
    g2 = to2(nav.target)
    ax.add_patch(plt.Circle(g2, nav.reach_tolerance * 1e3, color="tab:red", fill=False, lw=1.2))
    ax.plot(*g2, "x", color="tab:red", label=f"target ({'reached' if res.reached else res.outcome})")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("principal axis 1 [mm]")
    ax.set_ylabel("principal axis 2 [mm]")
    ax.set_title(f"{case.name}: {res.steps} increments, {res.retractions} retractions, "
                 f"tip {res.tip_distance_to_target * 1e3:.2f} mm from target")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_history(path, hist: dict, res) -> None:
    """The per-increment record against insertion depth: control, wall forces, insertion force,
    tip progress along the route; retractions and retries marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    depth = np.asarray(hist["insertion_depth_m"], float) * 1e3
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    b = np.array([f if f is not None else [np.nan] * 3 for f in hist["field_T"]], float) * 1e3
    ax = axes[0]
    for k, name in enumerate("xyz"):
        ax.plot(depth, b[:, k], lw=0.9, label=f"B{name}")
    ax.plot(depth, np.linalg.norm(b, axis=1), "k-", lw=1.4, label="|B|")
    ax.set_ylabel("field at the tip [mT]")
    if any(p is not None for p in hist["magnet_position_m"]):
        tip = np.asarray(hist["tip_position_m"], float)
        mag = np.array([p if p is not None else [np.nan] * 3 for p in hist["magnet_position_m"]], float)
        ax2 = ax.twinx()
        ax2.plot(depth, np.linalg.norm(mag - tip, axis=1) * 1e3, "--", color="tab:purple", lw=1.0)
        ax2.set_ylabel("magnet to tip [mm]", color="tab:purple")
    ax.legend(loc="upper left", fontsize=7, ncol=4)
    axes[1].plot(depth, np.asarray(hist["wall_force_max_N"], float) * 1e3, label="largest (one node)")
    axes[1].plot(depth, np.asarray(hist["wall_force_total_N"], float) * 1e3, label="total (sum of magnitudes)")
    axes[1].set_ylabel("wall contact force [mN]")
    axes[1].legend(loc="upper left", fontsize=7)
    axes[2].plot(depth, np.asarray(hist["insertion_force_N"], float) * 1e3, color="tab:brown")
    axes[2].set_ylabel("proximal insertion force [mN]")
    axes[3].plot(depth, np.asarray(hist["tip_arc_length_m"], float) * 1e3, color="tab:green")
    axes[3].set_ylabel("tip arc length on route [mm]")
    axes[3].set_xlabel("insertion depth [mm]")
    for d, ev in zip(depth, hist["events"]):
        for e in ev:
            color = {"retract": "tab:red", "retry": "tab:blue"}.get(e, "tab:gray")
            for a in axes:
                a.axvline(d, color=color, lw=0.7, alpha=0.6)
    axes[0].set_title(f"{res.outcome}: {res.steps} increments, {res.retractions} retractions "
                      "(red: retract, blue: retry, grey: other events)", fontsize=9)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    _check_args(args)
    if args.list_openings:
        return list_openings(args)
    if args.test:
        args.viewer = "null"
    t0 = time.perf_counter()
    case = build_case(args)
    from warp_rods.navigation.cases import plan

    route = plan(case, 0.5 * args.diameter, device=args.device)
    nav = build_navigator(args, case, route)
    setup_time = time.perf_counter() - t0
    if not args.quiet:
        print(f"{case.name}: route {route.length * 1e3:.1f} mm to {case.target_name} (narrowest clearance "
              f"{route.min_clearance * 1e3:.2f} mm); guidewire {nav.spec.length * 1e3:.0f} mm, "
              f"{nav.insertion.guidewire.segments} edges; setup {setup_time:.1f} s")
    if args.viewer == "viser":
        from scenes.navigate_live import run_live

        res = run_live(args, case, route, nav, build_navigator)
    else:
        if not args.quiet:
            import tqdm  # noqa: F401  (the progress bar's module, ~20–40 ms: set-up, not the navigation's time)
        nav._t0 = time.perf_counter()
        res = nav.run(args.max_steps, progress=not args.quiet)
    data = summary(nav, res, route, setup_time)
    data.update(case=case.name, target_name=case.target_name)
    write_json(args.json, data)
    path = plot_path(args.plot, "navigate.png")
    if path is not None:
        plot(path, case, route, res, nav)
        plot_history(path[:-4] + "_history.png", data["history"], res)
    if not args.quiet:
        print_table(["outcome", "tip to target [mm]", "inserted [mm]", "increments", "retractions",
                     "iterations/incr.", "max penetration [m]", "wall time [s]", "increments/s"],
                    [[res.outcome, res.tip_distance_to_target * 1e3, res.insertion_length * 1e3, res.steps,
                      res.retractions, data["iterations_per_step"], res.max_penetration, res.wall_time_s,
                      data["frames_per_second"]]])
        if res.message:
            print(res.message)
    if args.test:
        ok = res.reached and res.max_penetration == 0.0
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    run_scene(main)

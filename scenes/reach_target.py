"""Inverse design (Fig. 10 from simulation): the uniform field or magnet pose that puts the tip at a target.

    python -m scenes.reach_target --target-over-L -0.55 0.55 0            # planar: compare analytic.inverse
    python -m scenes.reach_target --target-over-L 0.2 0.5 0.6 --magnetization-dir 0 1 0
    python -m scenes.reach_target --target-over-L 0.6 -0.3 0.4 --source magnet --json out/reach.json

The rod is clamped at the origin along +x (d1 = +y, d2 = +z), axially magnetised by default. The
search starts at the nearest sample of a workspace map (computed once per rod and source and
cached under ``--map-cache``), then Levenberg–Marquardt refines the control through the
equilibrium with implicit-function-theorem sensitivities (warp_rods.design.inverse). The answer is
checked by a fresh solve from the straight rod with the load ramped up. A target outside the
workspace is reported unreachable (exit code 1) with the closest point reached and its control.
``wall_time_s`` is the search (starts, LM, checks; for a magnet also sampling its field grid),
not the start map (computed once, cached).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, plot_path, print_table, run_scene, spec_from_args, write_json


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p, segments=100)
    p.add_argument("--target-over-L", type=float, nargs=3, required=True, metavar=("X", "Y", "Z"),
                   help="target tip position / L (world frame, base at the origin)")
    p.add_argument("--target-direction", type=float, nargs=3, default=None, metavar=("TX", "TY", "TZ"),
                   help="also ask for this tip direction (unit tangent, world frame)")
    p.add_argument("--source", choices=("uniform", "magnet"), default="uniform", help="what applies the field")
    p.add_argument("--tolerance-over-L", type=float, default=1e-6, help="position tolerance / L")
    p.add_argument("--max-load", type=float, default=1000.0, help="largest load Lambda a uniform field may use")
    p.add_argument("--map-cache", default=os.path.join(os.path.expanduser("~"), ".cache", "warp_rods", "maps"),
                   help="directory for the cached start maps")
    p.add_argument("--no-cache", action="store_true", help="compute the start map afresh, do not save it")
    m = p.add_argument_group("magnet (--source magnet): an N52 cylinder on a shell around the base")
    m.add_argument("--magnet-size", type=float, nargs=2, default=(0.02, 0.02), metavar=("D", "H"),
                   help="cylinder diameter and height [m]")
    m.add_argument("--magnet-remanence", type=float, default=1.45, help="remanence Br [T]")
    m.add_argument("--magnet-shell-radius", type=float, default=0.05,
                   help="the start map puts the magnet centre on this sphere around the base [m]")
    return p


def _cached_map(sweep, args):
    from warp_rods.design.workspace import WorkspaceMap, run_sweep, sweep_key

    path = None
    if not args.no_cache:
        os.makedirs(args.map_cache, exist_ok=True)
        path = os.path.join(args.map_cache, f"{sweep.kind}-{sweep_key(sweep)[:16]}.npz")
        cached = WorkspaceMap.load_file(path, sweep)
        if cached is not None:
            return cached, 0.0, path
    t0 = time.perf_counter()
    wmap = run_sweep(sweep)
    if path is not None:
        tmp = path + ".tmp.npz"
        wmap.save(tmp)
        os.replace(tmp, path)  # never a half-written cache file
    return wmap, time.perf_counter() - t0, path


def _magnet_shell(spec, magnet, radius):
    from warp_rods.fields import rotation_from_axis
    from warp_rods.design.inverse import field_direction
    from warp_rods.design.workspace import magnet_sweep

    pos, rots = [], []
    for phi in np.radians(np.arange(15.0, 166.0, 15.0)):
        for psi in np.radians(np.arange(-180.0, 180.0, 30.0)):
            u = field_direction(phi, psi)
            for tilt in np.radians([-20.0, 0.0, 20.0]):
                c, s = math.cos(tilt), math.sin(tilt)
                pos.append(radius * u)
                rots.append(rotation_from_axis(-u) @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]))
    return magnet_sweep(spec, magnet, np.array(pos), rotations=np.array(rots), ramp_steps=4)


def solve_uniform(spec, target, tdir, args):
    from warp_rods.design import inverse as iv
    from warp_rods.validation import check_positive
    from warp_rods.design.workspace import planar_sweep, sphere_sweep

    max_load = check_positive("max_load", args.max_load)
    m = np.asarray(spec.magnetization_dir, float)
    planar = bool(np.allclose(m / np.linalg.norm(m), (0, 0, 1)) and target[2] == 0.0
                  and (tdir is None or tdir[2] == 0.0))
    loads = np.geomspace(0.25, max_load, 14)
    if planar:
        sweep = planar_sweep(spec, np.arange(10.0, 181.0, 10.0), loads)
    else:
        sweep = sphere_sweep(spec, 96, loads)
    wmap, map_time, path = _cached_map(sweep, args)
    prob = iv.UniformInverse(spec, max_load=max_load)
    mirror = planar and target[1] < 0.0
    look = target * (1, -1, 1) if mirror else target
    # 3D: more starts (a transverse-magnetised rod mostly twists: many controls give nearly the same
    # tip and LM from the wrong side of such a valley crawls)
    starts = prob.starts_from_map(wmap, look, None if tdir is None else (tdir * (1, -1, 1) if mirror else tdir),
                                  count=3 if planar else 8)
    if mirror:
        for p0 in starts:
            p0[1] = math.pi
    res = iv.solve_from_starts(prob, target, starts, target_direction=tdir, tolerance=args.tolerance_over_L,
                               fixed=(1,) if planar else (), max_iterations=40 if planar else 20)
    return res, prob, {"kind": "planar" if planar else "sphere", "samples": wmap.sample_count,
                       "compute_time_s": map_time, "path": path}


def solve_magnet(spec, target, tdir, args):
    from warp_rods.design import inverse as iv
    from warp_rods.fields import Cylinder

    magnet = Cylinder(args.magnet_size[0], args.magnet_size[1], args.magnet_remanence)
    sweep = _magnet_shell(spec, magnet, args.magnet_shell_radius)
    wmap, map_time, path = _cached_map(sweep, args)
    d = np.linalg.norm(wmap.tip_over_L - target, axis=1)
    d[wmap.status != 1] = np.inf
    best, wall, relax = None, 0.0, 0
    for k in np.argsort(d)[:3]:  # the three nearest samples as starts; the best answer wins
        r = int(wmap.rod[k])
        position, axis = sweep.positions[r], sweep.axes[r]
        for _ in range(4):
            # each start samples the magnet's field around its own relative pose; when LM stops at
            # the edge of that region, the field is sampled again around where it stopped
            t0 = time.perf_counter()
            prob = iv.MagnetInverse(spec, magnet, position, axis, ramp_steps=sweep.ramp_steps)
            wall += time.perf_counter() - t0  # sampling the field grid counts: it is part of this solve
            p0 = np.concatenate([position, prob._axis_angles(axis)])
            res = iv.solve(prob, target, p0, target_direction=tdir, tolerance=args.tolerance_over_L)
            wall, relax = wall + res.wall_time_s, relax + res.relaxations
            if best is None or res.position_error_over_L < best[0].position_error_over_L:
                best = (res, prob)
            moved = np.asarray(res.control["magnet_position_m"]) - position
            if res.reachable or np.linalg.norm(moved) < 0.1 * prob.margin:
                break
            position, axis = np.asarray(res.control["magnet_position_m"]), np.asarray(res.control["magnet_axis"])
        if best[0].reachable:
            break
    best[0].wall_time_s, best[0].relaxations = wall, relax
    return (*best, {"kind": "magnet shell", "samples": wmap.sample_count, "compute_time_s": map_time, "path": path})


def plot(path, prob, res, spec) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    state, _ = prob.ramp(_params(prob, res))
    line = state.x.numpy() / spec.length
    fig = plt.figure(figsize=(10, 4.6))
    for i, (a, b, name) in enumerate(((0, 1, "xy"), (0, 2, "xz"))):
        ax = fig.add_subplot(1, 2, i + 1)
        ax.plot(line[:, a], line[:, b], "-", lw=2, label="rod at the control found")
        ax.plot(*res.target_over_L[[a, b]], "rx", ms=9, label="target")
        ax.set_aspect("equal")
        ax.set_xlabel(f"{name[0]} / L")
        ax.set_ylabel(f"{name[1]} / L")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=8)
    fig.suptitle(f"{'reached' if res.reachable else 'UNREACHABLE'}: error {res.position_error_over_L:.2e} L, "
                 f"{res.iterations} LM iterations, {res.wall_time_s * 1e3:.0f} ms", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _params(prob, res):
    c = res.control
    if "load" in c:
        return np.array([math.radians(c["phi_deg"]), math.radians(c["psi_deg"]), c["load"]])
    return np.concatenate([c["magnet_position_m"], prob._axis_angles(c["magnet_axis"])])


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from warp_rods.design.inverse import check_target
    from warp_rods.validation import check_positive

    spec = spec_from_args(args)
    target = check_target(args.target_over_L, "target_over_L")
    tdir = None
    if args.target_direction is not None:
        tdir = check_target(args.target_direction, "target_direction")
        if np.linalg.norm(tdir) == 0.0:
            raise ValueError("target_direction must be a nonzero vector")
        tdir = tdir / np.linalg.norm(tdir)
    check_positive("tolerance_over_L", args.tolerance_over_L)
    if args.source == "uniform":
        res, prob, map_info = solve_uniform(spec, target, tdir, args)
        c = res.control
        out = {"field_direction": c["field_direction"], "load": c["load"], "field_mt": c["field_mt"],
               "phi_deg": c["phi_deg"], "psi_deg": c["psi_deg"], "field_T": c["field_T"]}
    else:
        from warp_rods.fields import field_at

        res, prob, map_info = solve_magnet(spec, target, tdir, args)
        prob.set_control(_params(prob, res))
        b = np.asarray(field_at(prob.field, (res.tip_position_over_L * spec.length)[None, :])[0][0])
        bn = float(np.linalg.norm(b))
        out = {"magnet": {"kind": "cylinder", "size_m": list(args.magnet_size), "remanence_T": args.magnet_remanence,
                          "position_m": res.control["magnet_position_m"], "axis": res.control["magnet_axis"]},
               "field_direction": (b / bn).tolist() if bn > 0 else [0.0, 0.0, 0.0], "field_mt": bn * 1e3,
               "load": spec.load_for_field(bn), "phi_deg": math.degrees(math.acos(np.clip(b[0] / bn, -1, 1))) if bn else 0.0,
               "field_at": "tip"}
    out.update({
        "reachable": res.reachable, "reason": res.reason, "source": args.source,
        "target_over_L": target.tolist(), "target_direction": None if tdir is None else tdir.tolist(),
        "tip_position_over_L": res.tip_position_over_L.tolist(), "tip_direction": res.tip_direction.tolist(),
        "position_error_over_L": res.position_error_over_L, "direction_error": res.direction_error,
        "branch_error_over_L": res.branch_error_over_L, "iterations": res.iterations,
        "relaxations": res.relaxations, "wall_time_s": res.wall_time_s, "start": res.start,
        "residual_history_over_L": res.history, "segments": spec.segments, "map": map_info,
    })
    if not res.reachable:
        out["closest_reachable_point_over_L"] = res.tip_position_over_L.tolist()
    if not args.quiet:
        made = "cached" if map_info["compute_time_s"] == 0.0 else f"computed in {map_info['compute_time_s']:.1f} s"
        rows = [["reachable", res.reachable], ["reason", res.reason],
                ["tip / L", np.array2string(res.tip_position_over_L, precision=6)],
                ["position error [L]", f"{res.position_error_over_L:.3e}"],
                ["iterations (relaxations)", f"{res.iterations} ({res.relaxations})"],
                ["wall time [s]", f"{res.wall_time_s:.3f}"],
                ["start map", f"{map_info['kind']}, {map_info['samples']} samples, {made}"]]
        if args.source == "uniform":
            rows += [["phi [deg] (field to rod axis)", f"{out['phi_deg']:.6f}"], ["load Lambda", f"{out['load']:.6g}"],
                     ["|B| [mT]", f"{out['field_mt']:.6g}"]]
        else:
            rows += [["magnet position [m]", np.array2string(np.asarray(out["magnet"]["position_m"]), precision=5)],
                     ["magnet axis", np.array2string(np.asarray(out["magnet"]["axis"]), precision=4)]]
        print_table(["quantity", "value"], rows)
    write_json(args.json, out)
    path = plot_path(args.plot, "reach_target.png")
    if path:
        plot(path, prob, res, spec)
    return 0 if res.reachable else 1


if __name__ == "__main__":
    run_scene(main)

"""Workspace maps from simulation (Fig. 9a/b), a 3D uniform-field workspace and a magnet workspace,
as batched continuation sweeps that run on Dask (in-process threads, a LocalCluster, or a cluster).

    python -m scenes.workspace --plot out/ws --json out/ws.json
    python -m scenes.workspace --parts planar --num-phi 100 --num-loads 100 --workers 2   # 10,000 samples
    python -m scenes.workspace --parts 3d --magnetization-dir 0 1 0                          # transverse M
    python -m scenes.workspace --scheduler tcp://10.0.0.5:8786                               # a running cluster

Every rod starts straight and the load ramps up (warm-started steps), so each sample is on the
stable branch leaving the straight state (bistable fields near 180° report that branch only; at
exactly 180° the δy ≥ 0 branch). Planar: the boundary (image of the φ × Λ rectangle's edges) is
compared with analytic.workspace_boundary at the same load cap; the largest distance is printed.
"""

from __future__ import annotations

import math
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, plot_path, print_table, run_scene, spec_from_args, write_json

PARTS = ("planar", "3d", "magnet")


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p, segments=50)
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS), help="which workspaces to compute")
    g = p.add_argument_group("planar sweep (Fig. 9)")
    g.add_argument("--num-phi", type=int, default=36, help="field angles, evenly spaced in (0, 180] deg")
    g.add_argument("--num-loads", type=int, default=30, help="loads per angle, geometric in [min-load, max-load]")
    g.add_argument("--min-load", type=float, default=0.05, help="smallest load Lambda")
    g.add_argument("--max-load", type=float, default=30.0, help="largest load Lambda (the workspace's load cap)")
    g.add_argument("--no-refine-critical", dest="refine_critical", action="store_false",
                   help="do not add 8 loads just above the buckling load pi^2/4 (where the inner boundary starts)")
    g3 = p.add_argument_group("3D uniform-field sweep")
    g3.add_argument("--directions", type=int, default=160, help="field directions on the sphere (golden spiral)")
    g3.add_argument("--loads-3d", type=int, default=10, help="loads per direction, geometric up to --max-load")
    gm = p.add_argument_group("magnet sweep (an N52 cylinder on a shell around the base)")
    gm.add_argument("--magnet-size", type=float, nargs=2, default=(0.02, 0.02), metavar=("D", "H"),
                    help="cylinder diameter and height [m]")
    gm.add_argument("--magnet-shell-radius", type=float, default=0.05,
                    help="the magnet centres lie on the sphere of this radius [m] around the rod's base")
    gm.add_argument("--magnet-grid", type=int, nargs=2, default=(8, 5), metavar=("NPHI", "NPSI"),
                    help="positions on the shell: NPHI angles from +x in [20, 160] deg x NPSI azimuths about +x "
                         "in [-60, 60] deg")
    gm.add_argument("--magnet-tilts", type=int, default=3,
                    help="orientations per position: axis towards the base, tilted by [-30, 30] deg")
    d = p.add_argument_group("execution (Dask)")
    d.add_argument("--workers", type=int, default=None, help="run on a LocalCluster of K worker processes")
    d.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run on the Dask cluster at ADDRESS")
    d.add_argument("--shards", type=int, default=None, help="shards per sweep (default: workers or cores)")
    d.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for --scheduler to answer")
    return p


def _execution(args) -> dict:
    from warp_rods.validation import check_int_at_least

    if args.workers is not None:
        check_int_at_least("workers", args.workers, 1)
    if args.shards is not None:
        check_int_at_least("shards", args.shards, 1)
    if args.workers is not None and args.scheduler is not None:
        raise ValueError("give --workers (a LocalCluster) or --scheduler ADDRESS, not both")
    return {"workers": args.workers, "scheduler": args.scheduler, "shards": args.shards, "timeout": args.timeout}


def _run(sweep, ex, client):
    from warp_rods.design.workspace import run_sweep

    shards = ex["shards"]
    if shards is not None:
        shards = min(shards, sweep.rod_count)
    if client is not None:
        return run_sweep(sweep, shards=shards, client=client)
    return run_sweep(sweep, shards=shards)


def planar_part(spec, args, ex, client) -> tuple[dict, object, np.ndarray]:
    import analytic
    from warp_rods.validation import check_int_at_least, check_positive
    from warp_rods.design.workspace import planar_sweep
    from warp_rods.design.workspace_shape import boundary_distance, planar_boundary

    n_phi = check_int_at_least("num_phi", args.num_phi, 2)
    n_load = check_int_at_least("num_loads", args.num_loads, 2)
    lo = check_positive("min_load", args.min_load)
    hi = check_positive("max_load", args.max_load)
    if hi <= lo:
        raise ValueError(f"max_load ({hi}) must exceed min_load ({lo}): the load range is empty")
    phis = np.linspace(180.0 / n_phi, 180.0, n_phi)
    loads = np.geomspace(lo, hi, n_load)
    if args.refine_critical:
        # the φ = 180° (inner) trajectory leaves (1, 0) like sqrt(Λ − Λ_cr): sample it densely there
        extra = analytic.CRITICAL_LOAD * (1.0 + np.geomspace(1e-3, 1.0, 8))
        loads = np.unique(np.concatenate([loads, extra[(extra > lo) & (extra < hi)]]))
    sweep = planar_sweep(spec, phis, loads)
    wmap = _run(sweep, ex, client)
    boundary = planar_boundary(wmap)
    ref = analytic.workspace_boundary(num_phi=721, max_load=hi, num_points=721, phi_values=[math.pi])
    dist = boundary_distance(boundary, ref.boundary)
    phi_s = np.degrees(np.arctan2(sweep.directions[wmap.rod, 1], sweep.directions[wmap.rod, 0]))
    closed = np.array([analytic.tip_position(math.radians(p), l) for p, l in zip(phi_s, wmap.load)])
    tip_err = np.linalg.norm(wmap.tip_over_L[:, :2] - closed, axis=1)
    out = {
        "samples": wmap.sample_count, "rods": sweep.rod_count, "converged": wmap.converged,
        "wall_time_s": wmap.wall_time_s, "shard_times_s": wmap.shard_times_s, "execution": wmap.execution,
        "phi_deg": phi_s, "load": wmap.load, "tip_position_over_L": wmap.tip_over_L,
        "boundary_over_L": boundary, "analytic_boundary_over_L": ref.boundary,
        "boundary_distance_over_L": dist, "tip_error_max_over_L": float(tip_err.max()),
        "mirrored_samples": int(np.count_nonzero(wmap.mirrored)) if wmap.mirrored is not None else 0,
    }
    return out, wmap, ref


def sphere_part(spec, args, ex, client) -> tuple[dict, object]:
    import analytic
    from warp_rods.validation import check_int_at_least
    from warp_rods.design.workspace import sphere_sweep
    from warp_rods.design.workspace_shape import radial_profile, slice_hulls

    nd = check_int_at_least("directions", args.directions, 2)
    nl = check_int_at_least("loads_3d", args.loads_3d, 1)
    sweep = sphere_sweep(spec, nd, np.geomspace(args.max_load / 100.0, args.max_load, nl))
    wmap = _run(sweep, ex, client)
    prof = radial_profile(wmap.tip_over_L, bins=20)
    out = {"samples": wmap.sample_count, "converged": wmap.converged, "wall_time_s": wmap.wall_time_s,
           "execution": wmap.execution, "magnetization_dir": list(spec.magnetization_dir),
           "field_direction": sweep.directions[wmap.rod], "load": wmap.load, "tip_position_over_L": wmap.tip_over_L,
           "radial_profile_over_L": prof,
           "slice_hulls_over_L": [{"x": h["x"], "polygon_yz": h["polygon"]} for h in slice_hulls(wmap.tip_over_L)]}
    axial = np.allclose(np.asarray(spec.magnetization_dir) / np.linalg.norm(spec.magnetization_dir), (0, 0, 1))
    if axial:
        # surface of revolution: (x, |(y, z)|) of each sample against the planar closed form at (φ, Λ)
        d = sweep.directions[wmap.rod]
        phi = np.arccos(np.clip(d[:, 0], -1.0, 1.0))
        ok = (phi > 1e-6) & (phi < math.pi - 1e-6)
        ref = np.array([analytic.tip_position(p, l) for p, l in zip(phi[ok], wmap.load[ok])])
        meridian = np.column_stack([wmap.tip_over_L[ok, 0], np.linalg.norm(wmap.tip_over_L[ok, 1:], axis=1)])
        out["revolution_error_max_over_L"] = float(np.max(np.linalg.norm(meridian - ref, axis=1)))
    return out, wmap


def magnet_part(spec, args, ex, client) -> tuple[dict, object]:
    from warp_rods.fields import N52_REMANENCE, Cylinder
    from warp_rods.validation import check_int_at_least, check_positive
    from warp_rods.design.workspace import magnet_sweep
    from warp_rods.design.workspace_shape import slice_hulls

    from warp_rods.fields import rotation_from_axis
    from warp_rods.design.inverse import field_direction

    nx, nz = (check_int_at_least("magnet_grid", v, 1) for v in args.magnet_grid)
    na = check_int_at_least("magnet_tilts", args.magnet_tilts, 1)
    radius = check_positive("magnet_shell_radius", args.magnet_shell_radius, "m")
    pos, rots = [], []
    for phi in np.radians(np.linspace(20.0, 160.0, nx)):
        for psi in np.radians(np.linspace(-60.0, 60.0, nz)) if nz > 1 else [0.0]:
            u = field_direction(phi, psi)
            ra = rotation_from_axis(-u)  # magnetised towards the base
            for tilt in np.radians(np.linspace(-30.0, 30.0, na)) if na > 1 else [0.0]:
                c, s = math.cos(tilt), math.sin(tilt)
                pos.append(radius * u)
                rots.append(ra @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]))
    magnet = Cylinder(args.magnet_size[0], args.magnet_size[1], N52_REMANENCE)
    sweep = magnet_sweep(spec, magnet, np.array(pos), rotations=np.array(rots))
    wmap = _run(sweep, ex, client)
    out = {"samples": wmap.sample_count, "converged": wmap.converged, "wall_time_s": wmap.wall_time_s,
           "execution": wmap.execution, "magnet": {"kind": "cylinder", "size_m": list(args.magnet_size),
                                                   "remanence_T": N52_REMANENCE, "grid_spacing_m": sweep.spacing,
                                                   "shell_radius_m": radius},
           "magnet_position_m": sweep.positions, "magnet_axis": sweep.axes, "tip_position_over_L": wmap.tip_over_L,
           "slice_hulls_over_L": [{"x": h["x"], "polygon_yz": h["polygon"]} for h in slice_hulls(wmap.tip_over_L, 8)]}
    return out, wmap


def plot_planar(directory, out, wmap, ref, spec) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import analytic

    paths = []
    fig, ax = plt.subplots(figsize=(6, 5.2))
    phis = np.degrees(np.arctan2(wmap.sweep.directions[:, 1], wmap.sweep.directions[:, 0]))
    tips = wmap.grid("tip_over_L")
    show = np.unique(np.round(np.linspace(0, len(phis) - 1, 7)).astype(int))
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(show)))
    for c, k in zip(colors, show):
        _, _, xy = analytic.tip_trajectory(math.radians(phis[k]), float(wmap.sweep.loads[-1]), 201)
        ax.plot(xy[:, 0], xy[:, 1], "-", color=c, lw=1.0)
        ax.plot(tips[k, :, 0], tips[k, :, 1], "o", color=c, ms=3, mfc="none", label=f"φ = {phis[k]:.0f}°")
    ax.set_title(f"Fig. 9a from simulation: tip trajectories, Λ ≤ {wmap.sweep.loads[-1]:g} (N = {spec.segments})\n"
                 "circles: warp_rods, lines: closed form (eq. 46)", fontsize=9)
    for a in (ax,):
        a.set_aspect("equal")
        a.set_xlabel("δx / L")
        a.set_ylabel("δy / L")
        a.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    paths.append(plot_path(directory, "fig9a_trajectories.png"))
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 5.2))
    t = wmap.tip_over_L
    ax.plot(t[:, 0], t[:, 1], ".", ms=2, color="0.6", label=f"{wmap.sample_count} simulated tips")
    b = np.vstack([out["boundary_over_L"], out["boundary_over_L"][:1]])
    r = np.vstack([ref.boundary, ref.boundary[:1]])
    ax.plot(r[:, 0], r[:, 1], "k--", lw=1.2, label="analytic.workspace_boundary")
    ax.plot(b[:, 0], b[:, 1], "-", color="tab:red", lw=1.0, label="simulated boundary")
    ax.set_aspect("equal")
    ax.set_xlabel("δx / L")
    ax.set_ylabel("δy / L")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    d = out["boundary_distance_over_L"]["hausdorff"]
    ax.set_title(f"Fig. 9b from simulation: workspace, Λ ≤ {wmap.sweep.loads[-1]:g}; largest boundary distance "
                 f"{d:.2e} L", fontsize=9)
    fig.tight_layout()
    paths.append(plot_path(directory, "fig9b_workspace.png"))
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)
    return paths


def plot_cloud(path, out, title) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(out["tip_position_over_L"])
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    sc = ax.scatter(t[:, 0], t[:, 1], t[:, 2], c=t[:, 0], s=3, cmap="viridis")
    ax.set_xlabel("x / L")
    ax.set_ylabel("y / L")
    ax.set_zlabel("z / L")
    ax.set_title(title, fontsize=9)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="x / L")
    ax2 = fig.add_subplot(1, 2, 2)
    for h in out["slice_hulls_over_L"]:
        p = np.vstack([h["polygon_yz"], h["polygon_yz"][:1]])
        ax2.plot(p[:, 0], p[:, 1], "-", lw=0.8, color=plt.cm.viridis((h["x"] - t[:, 0].min()) / max(np.ptp(t[:, 0]), 1e-12)))
    ax2.set_aspect("equal")
    ax2.set_xlabel("y / L")
    ax2.set_ylabel("z / L")
    ax2.set_title("convex hull per x-slice (colour: x)", fontsize=9)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    spec = spec_from_args(args)
    ex = _execution(args)
    results: dict = {"segments": spec.segments, "length_m": spec.length}
    client = cluster = None
    t0 = time.perf_counter()
    try:
        if ex["workers"] is not None or ex["scheduler"] is not None:
            from distributed import Client, LocalCluster

            if ex["workers"] is not None:
                cluster = LocalCluster(n_workers=ex["workers"], threads_per_worker=1, processes=True,
                                       dashboard_address=None)
                client = Client(cluster)
            else:
                try:
                    client = Client(ex["scheduler"], timeout=ex["timeout"])
                except (OSError, TimeoutError) as exc:
                    raise ValueError(f"scheduler {ex['scheduler']!r} did not answer within {ex['timeout']:g} s: "
                                     f"{exc}") from None
        figures = []
        if "planar" in args.parts:
            out, wmap, ref = planar_part(spec, args, ex, client)
            results["planar"] = out
            if args.plot:
                figures += plot_planar(args.plot if not args.plot.endswith(".png") else args.plot[:-4], out, wmap,
                                       ref, spec)
        if "3d" in args.parts:
            out, _ = sphere_part(spec, args, ex, client)
            results["uniform_3d"] = out
            if args.plot:
                figures.append(plot_path(args.plot, "workspace_3d.png"))
                plot_cloud(figures[-1], out, f"uniform field, M along {tuple(spec.magnetization_dir)} (material frame)")
        if "magnet" in args.parts:
            out, _ = magnet_part(spec, args, ex, client)
            results["magnet"] = out
            if args.plot:
                figures.append(plot_path(args.plot, "workspace_magnet.png"))
                plot_cloud(figures[-1], out, "N52 cylinder magnet: positions on a shell × axis tilts")
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    results["wall_time_s"] = time.perf_counter() - t0
    if not args.quiet:
        rows = []
        for name, key in (("planar", "planar"), ("3d", "uniform_3d"), ("magnet", "magnet")):
            if key in results:
                r = results[key]
                extra = ""
                if key == "planar":
                    extra = (f"boundary distance {r['boundary_distance_over_L']['hausdorff']:.2e} L, "
                             f"tip error max {r['tip_error_max_over_L']:.2e} L")
                elif "revolution_error_max_over_L" in r:
                    extra = f"revolution error max {r['revolution_error_max_over_L']:.2e} L"
                rows.append([name, r["samples"], r["converged"], f"{r['wall_time_s']:.2f}", r["execution"], extra])
        print_table(["part", "samples", "converged", "time [s]", "execution", "check"], rows)
    write_json(args.json, results)
    ok = all(results[k]["converged"] for k in ("planar", "uniform_3d", "magnet") if k in results)
    return 0 if ok else 1


if __name__ == "__main__":
    run_scene(main)

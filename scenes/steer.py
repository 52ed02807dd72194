"""Steer a magnetic cantilever live in the browser: sliders set the field direction and strength,
the rod relaxes (warm-started) after every change and the viewer redraws it.

    python -m scenes.steer                       # open the printed URL; Ctrl-C to stop
    python -m scenes.steer --rotate --seconds 20 # the field turns by itself, then the scene exits

Without a browser attached it still runs (``--viewer null`` skips the server altogether), so
``--seconds`` doubles as a smoke test; ``--json`` writes the last state's summary.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from scenes.common import add_rod_arguments, create_parser, print_table, run_scene, spec_from_args, write_json


def build_parser():
    p = create_parser(__doc__.splitlines()[0])
    add_rod_arguments(p, segments=60)
    p.add_argument("--viewer", choices=("viser", "null"), default="viser")
    p.add_argument("--port", type=int, default=8080, help="viser port (0: any free port)")
    p.add_argument("--phi-deg", type=float, default=90.0, help="initial field azimuth from +x in the xy-plane [deg]")
    p.add_argument("--elevation-deg", type=float, default=0.0, help="initial field elevation out of the xy-plane [deg]")
    p.add_argument("--load", type=float, default=5.0, help="initial dimensionless load Lambda")
    p.add_argument("--rotate", action="store_true", help="turn the field azimuth continuously")
    p.add_argument("--rate-deg-s", type=float, default=30.0, help="azimuth rate with --rotate [deg/s]")
    p.add_argument("--seconds", type=float, default=0.0, help="run this long, then exit (0: until Ctrl-C)")
    return p


def field_vector(spec, phi_deg, elevation_deg, load):
    phi, el = math.radians(phi_deg), math.radians(elevation_deg)
    return spec.field_for_load(load) * np.array([math.cos(el) * math.cos(phi), math.cos(el) * math.sin(phi),
                                                 math.sin(el)])


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from warp_rods.validation import check_device, check_finite, check_nonnegative

    spec = spec_from_args(args)
    for name in ("phi_deg", "elevation_deg", "rate_deg_s"):
        check_finite(name, getattr(args, name))
    check_nonnegative("load", args.load)
    check_nonnegative("seconds", args.seconds, "s")
    device = check_device(args.device)

    import warp_rods as wr
    from warp_rods import analysis
    from warp_rods.rod.presets import cantilever_model
    from warp_rods.viewer import ViewerNull, ViewerViser

    model = cantilever_model(spec, device=device)
    field = wr.UniformField(field_vector(spec, args.phi_deg, args.elevation_deg, args.load), 1, device)
    control = model.control(field)
    solver = wr.SolverImplicit(model, tolerance=args.tolerance, max_iterations=args.max_iterations)
    state = model.state()
    viewer = ViewerNull(model) if args.viewer == "null" else ViewerViser(model, port=args.port)
    if args.viewer == "viser" and not args.quiet:
        print(f"viewer: http://127.0.0.1:{viewer.port}  (Ctrl-C to stop)")

    params = {"phi": args.phi_deg, "elevation": args.elevation_deg, "load": args.load, "dirty": True}
    lock = threading.Lock()
    if args.viewer == "viser":
        gui = viewer.gui
        s_phi = gui.add_slider("field azimuth φ [deg]", -180.0, 180.0, 1.0, float(args.phi_deg))
        s_el = gui.add_slider("field elevation [deg]", -90.0, 90.0, 1.0, float(args.elevation_deg))
        s_load = gui.add_slider("load Λ = MBAL²/EI", 0.0, 50.0, 0.1, float(args.load))
        rotate = gui.add_checkbox("rotate the field", bool(args.rotate))

        def on_change(_event=None):
            with lock:
                params.update(phi=s_phi.value, elevation=s_el.value, load=s_load.value, dirty=True)

        for handle in (s_phi, s_el, s_load):
            handle.on_update(on_change)
    else:
        rotate = None

    history = []
    t_start = time.perf_counter()
    last = t_start
    try:
        while True:
            now = time.perf_counter()
            spinning = rotate.value if rotate is not None else args.rotate
            with lock:
                if spinning:
                    params["phi"] = (params["phi"] + args.rate_deg_s * (now - last) + 180.0) % 360.0 - 180.0
                    params["dirty"] = True
                dirty, phi, el, lam = params["dirty"], params["phi"], params["elevation"], params["load"]
                params["dirty"] = False
            last = now
            if dirty:
                field.set(field_vector(spec, phi, el, lam))
                result = solver.relax(state, control)
                tip = analysis.tip_position(model, state) / spec.length
                angle = math.degrees(analysis.tip_angle(model, state, control))
                history.append({"phi_deg": phi, "elevation_deg": el, "load": lam, "tip_angle_deg": angle,
                                "tip_position_over_L": tip.tolist(), "status": result.status[0],
                                "iterations": int(result.iterations[0]), "solve_time_s": result.solve_time_s})
                viewer.update(state, control,
                              text=f"**Λ = {lam:.2f}**, φ = {phi:.0f}°, elevation {el:.0f}°  \n"
                                   f"tip angle {angle:.2f}°, {result.status[0]} in {result.iterations[0]} "
                                   f"iterations ({result.solve_time_s * 1e3:.1f} ms)")
            if args.seconds and now - t_start >= args.seconds:
                break
            time.sleep(0.02)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    if not args.quiet and history:
        h = history[-1]
        print_table(["quantity", "value"], [["updates", len(history)], ["last tip angle [deg]", f"{h['tip_angle_deg']:.4f}"],
                                             ["last status", h["status"]],
                                             ["mean solve time [ms]",
                                              f"{1e3 * np.mean([x['solve_time_s'] for x in history]):.2f}"]])
    write_json(args.json, {"updates": len(history), "frames": viewer.frames, "history": history,
                           "converged": all(x["status"] == "converged" for x in history)})
    return 0 if all(x["status"] == "converged" for x in history) else 1


if __name__ == "__main__":
    run_scene(main)

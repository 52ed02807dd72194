"""Redraw rate of the viser viewer: ``ViewerViser.update()`` for a rod of N nodes inside a vessel
mesh of ~30,000 triangles (static, drawn once), the rod advancing along the vessel every frame.

    python -m bench.viewer_fps                      # server side only
    python -m bench.viewer_fps --browser --json out.json   # with headless Chromium connected

``--browser`` connects Debian's Chromium (software WebGL) and also reports how many websocket
messages per second reach the page and its requestAnimationFrame rate (the browser's own frame
rate, which on a GPU-less machine measures SwiftShader, not the viewer).

    python -m bench.viewer_fps --navigate --browser --json out.json

``--navigate`` measures the redraw rate *while navigating*: the live loop of ``scenes.navigate``
(``scenes.navigate_live.LiveSession``: one increment of the automatic navigation of the default
phantom, then one ``viewer.update``, paced at the requested increments per second) at the scene's
default pace (10 mm/s in 1 mm increments: 10/s), at the GUI's fastest (60/s) and unpaced. Per
pace: redraws per second achieved against the requested rate, the time per ``viewer.update`` and
per increment, and (``--browser``) the websocket messages per second reaching the page.
"""

from __future__ import annotations

import argparse
import shutil
import threading
import time

import numpy as np

from bench.common import machine_info


def browse(url: str, stats: dict, ready: threading.Event, stop: threading.Event) -> None:
    """Headless Chromium on ``url`` until ``stop``: counts websocket frames into ``stats``."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"),
                                     args=["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader"])
        page = browser.new_page(viewport={"width": 1280, "height": 800})

        def on_ws(ws):
            ws.on("framereceived", lambda _payload: stats.__setitem__("ws_messages", stats["ws_messages"] + 1))

        page.on("websocket", on_ws)
        page.goto(url)
        page.get_by_text("Connected").wait_for(timeout=30000)
        page.wait_for_timeout(3000)
        page.screenshot()  # first frame drawn (shaders compiled)
        page.evaluate("() => { window.__raf = 0; const f = () => { window.__raf++; requestAnimationFrame(f); };"
                      " requestAnimationFrame(f); }")
        ready.set()
        while not stop.is_set():
            page.wait_for_timeout(100)
        stats["raf"] = page.evaluate("() => window.__raf")
        browser.close()


#: Paces of the live loop measured by ``--navigate`` [increments (redraws) per second]: the scene's
#: default (--speed-mm-s 10 / --increment-mm 1), the GUI slider's largest, unpaced.
NAVIGATE_PACES = (10.0, 60.0, None)


def navigate_rates(seconds: float, stats: dict | None, viewer_factory, connect=None,
                   paces=NAVIGATE_PACES) -> list[dict]:
    """The live navigation loop's redraw rate at each pace (see the module docstring). Each pace
    starts the default phantom's navigation from the sheath and runs ``seconds`` of navigating; a
    navigation that ends (the target reached: the scene pauses the motion) restarts from the sheath
    as the viewer's Reset does (a new navigator, motion back to "insert"). A restart's set-up is
    not navigating: its time is left out of the window, and only ticks with an increment count
    (a paused loop redraws nothing new)."""
    from scenes.navigate import build_case, build_navigator, build_parser
    from scenes.navigate_live import LiveSession
    from warp_rods.navigation.cases import plan

    args = build_parser().parse_args(["--quiet", "--port", "0"])
    case = build_case(args)
    route = plan(case, 0.5 * args.diameter, device=args.device)
    nav = build_navigator(args, case, route)
    viewer = viewer_factory(nav.insertion.model)
    session = LiveSession(args, case, route, nav, build_navigator, viewer=viewer)
    rows = []
    try:
        if connect is not None:
            connect(viewer.url)  # the browser on the page before the first pace
        def restart():
            session.nav = build_navigator(args, case, route)  # from the sheath, as Reset does
            viewer.set_controls(motion="insert")

        for pace in paces:
            restart()
            update_s, step_s, redraws, excluded = [], [], 0, 0.0
            real_update = viewer.update

            def timed_update(*a, **k):
                t = time.perf_counter()
                real_update(*a, **k)
                update_s.append(time.perf_counter() - t)

            viewer.update = timed_update
            ws0 = stats["ws_messages"] if stats is not None else 0
            t0 = time.perf_counter()
            increments = 0
            try:
                while time.perf_counter() - t0 - excluded < seconds:
                    if session.nav.done:
                        tr = time.perf_counter()
                        restart()
                        excluded += time.perf_counter() - tr
                    t1 = time.perf_counter()
                    n_before = session.nav.steps
                    moved = session.tick()
                    if moved:
                        step_s.append(time.perf_counter() - t1 - (update_s[-1] if update_s else 0.0))
                        increments += session.nav.steps - n_before
                        redraws += 1
                    if pace is not None:
                        time.sleep(max(0.0, 1.0 / pace - (time.perf_counter() - t1)))
            finally:
                viewer.update = real_update
            elapsed = time.perf_counter() - t0 - excluded
            row = {"requested_per_s": pace, "redraws_per_s": redraws / elapsed, "increments": increments,
                   "restart_s_excluded": excluded,
                   "update_ms_median": 1e3 * float(np.median(update_s)) if update_s else float("nan"),
                   "increment_ms_median": 1e3 * float(np.median(step_s)) if step_s else float("nan"),
                   "kept": pace is None or redraws / elapsed >= 0.9 * pace}
            if stats is not None:
                row["browser_ws_messages_per_s"] = (stats["ws_messages"] - ws0) / elapsed
            rows.append(row)
    finally:
        viewer.close()
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nodes", type=int, default=200)
    p.add_argument("--sides", type=int, default=36, help="vessel ring vertices (36: ~31k triangles)")
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--browser", action="store_true")
    p.add_argument("--navigate", action="store_true",
                   help="the live navigation loop's redraw rate at 10/s, 60/s and unpaced (default phantom)")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    if args.navigate:
        return main_navigate(args)

    from tests._viewer_scene import along, bent_centerline, bent_tube, place_rod, rod_model

    import warp_rods as wr
    from warp_rods.viewer import ViewerViser

    center = bent_centerline(bend_radius=60e-3, straight=60e-3, ds=0.5e-3)
    vertices, faces, caps = bent_tube(center, 3e-3, sides=args.sides)
    length = 0.5 * float(np.linalg.norm(np.diff(center, axis=0), axis=1).sum())
    model, pos = rod_model(center, length=length, segments=args.nodes - 1, magnetic_edges=10)
    state = model.state()
    control = model.control(wr.UniformField([0.0, 0.02, 0.0], 1, "cpu"))
    viewer = ViewerViser(model, port=0, scale=1e3)
    viewer.set_vessel(vertices, faces, cap_faces=caps)
    viewer.set_route(center)
    viewer.set_target(center[-10], name="target")
    viewer.add_controls(targets=["target"])
    s_nodes = np.linspace(0.0, length, args.nodes)
    result = {"nodes": args.nodes, "vessel_triangles": int((~caps).sum()), "machine": machine_info()}

    stats = {"ws_messages": 0, "raf": 0.0}
    stop = threading.Event()
    ready = threading.Event()
    if args.browser:
        thread = threading.Thread(target=browse, args=(viewer.url, stats, ready, stop), daemon=True)
        thread.start()
        if not ready.wait(180):
            raise SystemExit("error: the browser did not load the viewer in 180 s")

    frames, t0 = 0, time.perf_counter()
    ws0 = stats["ws_messages"]
    times = []
    while time.perf_counter() - t0 < args.seconds:
        advance = (frames % 200) * 0.25e-3  # 0.25 mm per frame, then back: the rod always moves
        place_rod(model, state, along(center, s_nodes + advance))
        t1 = time.perf_counter()
        viewer.update(state, control, text=f"frame {frames}")
        times.append(time.perf_counter() - t1)
        frames += 1
    elapsed = time.perf_counter() - t0
    result.update(update_hz=len(times) / float(np.sum(times)), update_ms_median=1e3 * float(np.median(times)),
                  loop_hz=frames / elapsed, browser=args.browser)
    if args.browser:
        stop.set()
        thread.join(30)
        result.update(browser_ws_messages_per_s=(stats["ws_messages"] - ws0) / elapsed,
                      browser_raf_per_s=stats["raf"] / elapsed)
    viewer.close()
    for k, v in result.items():
        if k != "machine":
            print(f"{k:>28}: {v:.4g}" if isinstance(v, float) else f"{k:>28}: {v}")
    if args.json:
        from scenes.common import write_json

        write_json(args.json, result)
    return 0


def main_navigate(args) -> int:
    from scenes.common import print_table
    from warp_rods.viewer import ViewerViser

    stats = {"ws_messages": 0, "raf": 0.0}
    stop, ready = threading.Event(), threading.Event()
    threads = []

    def connect(url):
        thread = threading.Thread(target=browse, args=(url, stats, ready, stop), daemon=True)
        thread.start()
        threads.append(thread)
        if not ready.wait(180):
            raise SystemExit("error: the browser did not load the viewer in 180 s")

    try:
        rows = navigate_rates(args.seconds, stats if args.browser else None,
                              lambda model: ViewerViser(model, port=0, scale=1e3),
                              connect=connect if args.browser else None)
    finally:
        stop.set()
        for t in threads:
            t.join(30)
    print_table(["requested [1/s]", "redraws [1/s]", "kept", "viewer.update [ms]", "increment [ms]"]
                + (["ws messages [1/s]"] if args.browser else []),
                [[("unpaced" if r["requested_per_s"] is None else f"{r['requested_per_s']:g}"),
                  f"{r['redraws_per_s']:.1f}", "yes" if r["kept"] else "NO", f"{r['update_ms_median']:.2f}",
                  f"{r['increment_ms_median']:.2f}"]
                 + ([f"{r['browser_ws_messages_per_s']:.1f}"] if args.browser else []) for r in rows])
    if args.json:
        from bench.common import machine_info
        from scenes.common import write_json

        write_json(args.json, {"navigate": rows, "browser": args.browser, "seconds": args.seconds,
                               "scene": "scenes.navigate default phantom, automatic navigation (LiveSession.tick)",
                               "machine": machine_info()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The live loop of ``scenes.navigate`` in the browser (viser): the scene polls the viewer's
controls every increment (the viewer never writes the State).

* Insert / Retract / Pause: the motion; with Auto-steer on, "Insert" runs the automatic
  navigation (controller, retraction and retry) and pauses at the target.
* Auto-steer off: the field comes from the sliders (uniform source) or from the magnet's gizmo
  (magnet source, moment along the magnet's local z), and Insert / Retract move the clamp by the
  increment.
* Increment and increments per second set the insertion speed; Target re-plans the route to the
  chosen target and restarts; Friction and Reset restart from the sheath (the contact term's
  coefficient is part of the recorded solver graph).
"""

from __future__ import annotations

import time

import numpy as np


def _status(nav) -> str:
    c, r = nav.last_command, nav.last_report
    lines = [f"**{nav.outcome if nav.done else nav.mode}** — tip {nav.tip_distance * 1e3:.1f} mm from the target",
             f"inserted {nav.insertion.inserted * 1e3:.1f} mm, {nav.steps} increments, {nav.retractions} retractions"]
    if c is not None:
        lines.append(f"field {c.strength * 1e3:.1f} mT, tip bend wanted {np.degrees(c.bend_angle):.0f}°, "
                     f"route progress {c.s_tip * 1e3:.1f} / {nav.route.length * 1e3:.1f} mm")
    if r is not None:
        lines.append(f"last increment: {r.iterations} iterations, {r.solve_time_s * 1e3:.0f} ms, "
                     f"min clearance {r.min_clearance * 1e6:.0f} µm")
    if nav.message:
        lines.append(nav.message)
    return "  \n".join(lines)


class LiveSession:
    """The live loop's state and one pass of it (:meth:`tick`), so that a test can drive it without
    a browser: ``rebuild(args, case, route)`` makes a new Navigator (``scenes.navigate``'s
    ``build_navigator``, passed in: this module does not import ``scenes.navigate``, which imports it)."""

    def __init__(self, args, case, route, nav, rebuild, viewer=None):
        from warp_rods.viewer import ViewerViser

        self.args, self.case, self.route, self.nav, self.rebuild = args, case, route, nav, rebuild
        # The user's --length (None: from the route); a new target's route sets a new default length.
        self.length_arg = args.length
        self.pick_message = ""
        self.viewer = viewer if viewer is not None else ViewerViser(nav.insertion.model, port=args.port, scale=1e3)
        lumen = case.lumen
        self.viewer.set_vessel(lumen.vertices, lumen.faces, cap_faces=lumen.cap_faces)
        rate = max(1.0, min(60.0, args.speed_mm_s / args.increment_mm))
        self.controls = self.viewer.add_controls(targets=list(case.targets), target=case.target_name,
                                                 source=args.source, motion="insert", increment_mm=args.increment_mm,
                                                 increments_per_s=rate, auto_steer=True, friction=args.friction)
        self.show_plan()
        nav._t0 = time.perf_counter()
        self.viewer.update(nav.insertion.state, nav.insertion.control, text=_status(nav))

    def show_plan(self) -> None:
        self.viewer.set_route(self.route.points)
        self.viewer.set_target(self.case.target, radius_m=self.nav.reach_tolerance, name=self.case.target_name)

    def pick_target(self, origin, direction) -> bool:
        """A click on the vessel (the ray ``origin`` [m] + t·``direction``): the lumen point on it
        farthest from the wall becomes the target ("picked"), the route is planned to it; True when
        it could (else the reason is shown and the run goes on)."""
        from warp_rods.navigation.cases import plan
        from warp_rods.vessels.pick import target_on_ray

        case = self.case
        try:
            point = target_on_ray(case.lumen, origin, direction, min_clearance=self.nav.spec.radius)
            old = (case.target, case.target_name)
            case.target, case.target_name = point, "picked"
            try:
                self.route = plan(case, self.nav.spec.radius, device=self.args.device)
            except ValueError:
                case.target, case.target_name = old
                raise
        except ValueError as exc:
            self.pick_message = f"no target there: {exc}"
            return False
        case.targets["picked"] = point
        self.pick_message = (f"target picked at ({', '.join(f'{v * 1e3:.1f}' for v in point)}) mm, route "
                             f"{self.route.length * 1e3:.0f} mm")
        return True

    def tick(self) -> bool:
        """Apply the GUI's changes and advance by at most one increment; returns whether the rod moved."""
        from warp_rods.navigation.cases import plan
        from warp_rods.navigation.steering import MAGNET_MOMENT

        args, case, controls, viewer = self.args, self.case, self.controls, self.viewer
        changes = controls.take_changes()
        restart = controls.take_reset() or "friction" in changes
        if "target" in changes and controls.target in case.targets:
            case.target, case.target_name = np.asarray(case.targets[controls.target], float), controls.target
            self.route = plan(case, self.nav.spec.radius, device=args.device)
            restart = True
        ray = controls.take_pick() if "pick" in changes else None
        if ray is not None:
            restart = self.pick_target(*ray) or restart
        if restart:
            args.friction = float(controls.friction)
            args.length = self.length_arg  # the new route's default length unless the user gave one
            self.nav = self.rebuild(args, case, self.route)
            # the rebuilt guidewire has its own edge count and magnetised run: redraw its topology
            viewer.set_model(self.nav.insertion.model)
            viewer.clear_trail()
            self.show_plan()
            viewer.set_controls(motion="insert" if controls.auto_steer else "pause")
            self.nav._t0 = time.perf_counter()
        nav = self.nav
        nav.increment = max(float(controls.increment_m), 1e-5)
        moved = False
        if controls.auto_steer and controls.insert_requested and not nav.done:
            nav.step()
            moved = True
            if nav.done:
                viewer.set_controls(motion="pause")
                if not args.quiet:
                    print(f"{nav.outcome}: {nav.message}", flush=True)
        elif not controls.auto_steer and not controls.paused:
            if args.source == "magnet" and controls.magnet_position is not None:
                axis = controls.magnet_rotation[:, 2]
                nav.field.set(moment=MAGNET_MOMENT * axis, position=controls.magnet_position)
            elif args.source == "uniform":
                nav.field.set(controls.field_vector())
            delta = nav.increment if controls.insert_requested else -nav.increment
            nav.step(auto=False, delta=delta)
            moved = True
        text = _status(nav) + (f"  \n{self.pick_message}" if self.pick_message else "")
        viewer.update(nav.insertion.state, nav.insertion.control, text=text)
        return moved


def run_live(args, case, route, nav, rebuild, viewer=None):
    """Serve the viewer and run until Ctrl-C (or ``args.seconds``); returns the last navigation's
    result. ``rebuild(args, case, route)`` makes the Navigator for a new target or a reset."""
    session = LiveSession(args, case, route, nav, rebuild, viewer)
    if not args.quiet:
        print(f"viewer: {getattr(session.viewer, 'url', '(no viewer)')}  (Ctrl-C to stop)", flush=True)
    t_end = time.perf_counter() + args.seconds if args.seconds > 0 else None
    try:
        while t_end is None or time.perf_counter() < t_end:
            t0 = time.perf_counter()
            moved = session.tick()
            period = 1.0 / max(float(session.controls.increments_per_s), 1e-3) if moved else 0.05
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))
    except KeyboardInterrupt:
        pass
    finally:
        session.viewer.close()
    return session.nav.result()


__all__ = ["LiveSession", "run_live"]

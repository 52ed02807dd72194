"""Viewers: rods drawn as tubes in a browser (viser), and a null viewer for tests and headless runs.

The viewer only reads a State (and the Control for the field); physics never imports this module,
and viser is imported when a :class:`ViewerViser` is created, not before. The scene owns the
physics loop: it polls :attr:`ViewerViser.controls` (a :class:`NavigationControls`, the GUI's
current values) and the viewer never writes a State.

    viewer = ViewerViser(model, port=8080, scale=1e3)    # display in mm; prints the URL to open
    viewer.set_vessel(lumen.vertices, lumen.faces, cap_faces=lumen.cap_faces)  # static; frames the camera
    controls = viewer.add_controls(targets=["aneurysm", "branch_1"], target="aneurysm")
    viewer.set_route(route.points); viewer.set_target(target_point)
    while ...:
        if controls.take_reset(): ...
        if controls.insert_requested: ...                # advance by controls.increment_mm
        viewer.update(state, control, text="...")        # rod, tip trail, field arrow / magnet
"""

from __future__ import annotations

import math
import threading

import numpy as np

from .controls import NavigationControls
from .null import ViewerNull, _check_topology
from .geometry import (camera_pose, magnet_halves, nice_step, node_frames, quaternion_wxyz, rod_geometry,
                              section_offsets, tube_faces, tube_mesh, tube_vertices)

ROD_COLOR = (60, 100, 175)  # passive rod: steel blue
MAGNETIC_COLOR = (255, 140, 0)  # magnetised segment: orange
VESSEL_COLOR = (215, 75, 75)
VESSEL_OPACITY = 0.22
TARGET_COLOR = (240, 190, 0)
ROUTE_COLOR = (30, 150, 70)
TRAIL_COLOR = (160, 40, 190)
FIELD_COLOR = (20, 70, 235)


class ViewerViser:
    """Rods as shaded tubes (the magnetised segments in another colour), the vessel as a
    semi-transparent mesh, the field as an arrow at the tip (uniform) or the magnet as a body with
    a gizmo the user drags, the target, the planned route and the tip trail, in a viser scene
    served at :attr:`url` (``port=0``: any free port).

    Args:
        model: the model whose rods are drawn.
        scale: display units per metre, e.g. 1e3 for millimetres (default: 1/L of the longest rod,
            so a rod is one unit long).
        thickness: radius magnification for visibility (a 0.3 mm rod in a 400 mm vessel is under a
            pixel): the tube is drawn ``thickness`` × its true radius, as the GUI says.
        sides: vertices per tube ring (8 keeps a 200-node rod cheap to redraw).
        trail_points: capacity of each rod's tip-trail ring buffer; trail_spacing: minimum tip
            travel [m] between trail points (default: the rod radius).
    """

    def __init__(self, model, *, host: str = "127.0.0.1", port: int = 8080, scale: float | None = None,
                 thickness: float = 3.0, color=ROD_COLOR, magnetic_color=MAGNETIC_COLOR, sides: int = 8,
                 trail_points: int = 2000, trail_spacing: float | None = None):
        import viser  # imported here: the physics never needs it

        if scale is not None and not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number of display units per metre, got {scale!r}")
        if not (math.isfinite(thickness) and thickness > 0):
            raise ValueError(f"thickness must be a positive radius factor, got {thickness!r}")
        if int(sides) < 3 or int(trail_points) < 2:
            raise ValueError(f"sides must be >= 3 and trail_points >= 2, got {sides!r}, {trail_points!r}")
        self.model = model
        self.host = host
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.scale = float(scale) if scale is not None else 1.0 / float(np.max(model.rod_length_np))
        self.thickness = float(thickness)
        self.color, self.magnetic_color = tuple(color), tuple(magnetic_color)
        self.frames = 0
        self.controls = NavigationControls()
        self._widgets: dict = {}
        self._section = section_offsets(int(sides), False)
        self._sides, self._trail_points, self._trail_spacing_arg = int(sides), int(trail_points), trail_spacing
        self.handles: dict = {}  # the viser handles by name, for scenes that restyle
        self._trails: list = []
        self._rod_layer(model)
        self._hidden: set[str] = set()
        self._scale_note = None  # the GUI line stating the drawn radius and the grid cell
        self._draw_lock = threading.RLock()
        self._last = None  # (state, control) of the last update, redrawn when the drawn radius changes
        self._magnet_dragging = False
        self.server.scene.set_up_direction("+z")
        # Plain lights, no image-based lighting: the environment map costs a browser without a GPU
        # ~15 s before the first shaded frame, and shadow maps ~6x per frame; nothing here casts one.
        self.server.scene.configure_environment_map(hdri=None)
        self.server.scene.configure_default_lights(cast_shadow=False)
        self.server.scene.add_light_hemisphere("/lights/sky", sky_color=(255, 255, 255), ground_color=(150, 150, 160),
                                               intensity=2.2, position=(0.0, 0.0, 1.0))
        self.server.scene.add_light_ambient("/lights/ambient", intensity=0.6)
        reach = float(np.max(model.rod_length_np))
        base = model.base_position_np
        self.frame(np.array([base.min(0) - reach, base.max(0) + reach]), grid_z=float(base[:, 2].min()))
        self._base_frames()
        self._label = self.server.gui.add_markdown("")

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    @property
    def gui(self):
        """viser's GUI API, for scenes that add sliders and buttons."""
        return self.server.gui

    # -- the rod layer (rebuilt with the model) ---------------------------------------------------
    def _rod_layer(self, model) -> None:
        """Tube topology, colour groups and trails of ``model``'s rods; drops the old rods' meshes
        and trails (their node counts and magnetised runs belong to the old model)."""
        for key in [k for k in self.handles if isinstance(k, tuple) and k[0] in ("passive", "magnetic")]:
            self.handles.pop(key).remove()
        for t in self._trails:
            if t["handle"] is not None:
                t["handle"].remove()
        self.model = model
        self._rods = [rod_geometry(model, r, self._sides) for r in range(model.rod_count)]
        radius = max(float(np.max(g["a"])) for g in self._rods)
        self._trail_spacing = float(self._trail_spacing_arg) if self._trail_spacing_arg is not None else radius
        self._trails = [{"buf": np.zeros((self._trail_points, 3)), "n": 0, "head": 0, "handle": None}
                        for _ in range(model.rod_count)]
        self._last = None

    def _base_frames(self) -> None:
        for key in [k for k in self.handles if isinstance(k, tuple) and k[0] == "base"]:
            self.handles.pop(key).remove()
        base = self.model.base_position_np
        for r in range(self.model.rod_count):
            self.handles[("base", r)] = self.server.scene.add_frame(
                f"/base/{r}", axes_length=0.015 * self._extent, axes_radius=0.001 * self._extent,
                position=tuple(base[r] * self.scale), wxyz=quaternion_wxyz(self.model.base_frame_np[r]))

    def set_model(self, model) -> None:
        """Draw ``model``'s rods from now on (a rebuilt rod: other node count, other magnetised
        segment): the tubes, colour groups, trails and base frames are rebuilt on the next
        :meth:`update`; the vessel, route, target, camera and GUI stay."""
        with self._draw_lock:
            self._rod_layer(model)
            self._base_frames()

    # -- static geometry -------------------------------------------------------------------------
    def frame(self, bounds_m, *, points=None, also=None, grid_z: float | None = None) -> None:
        """Point the initial camera at the box ``bounds_m`` ((2, 3) [m]: min, max corners), seen
        across the smallest principal axis of ``points`` (M, 3) [m] if given (the view showing the
        most of a vessel) and fitting them (and the points ``also`` [m], e.g. a magnet) left of the
        GUI panel; lay a grid under it. Clients that connect later start there; connected ones get
        it on "reset view" (viser moves no camera a user holds)."""
        self._framing = (np.asarray(bounds_m, float), points, grid_z)
        box = np.asarray(bounds_m, float).reshape(2, 3) * self.scale
        if not np.all(np.isfinite(box)) or np.any(box[1] < box[0]):
            raise ValueError(f"bounds_m must be finite (min, max) corners, got {np.asarray(bounds_m).tolist()}")
        center = 0.5 * (box[0] + box[1])
        radius = max(0.5 * float(np.linalg.norm(box[1] - box[0])), 1e-9)
        corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        pts = corners if points is None or len(points) < 3 else np.asarray(points, float).reshape(-1, 3) * self.scale
        fit = pts if also is None else np.vstack([pts, np.asarray(also, float).reshape(-1, 3) * self.scale])
        fov = math.radians(45.0)
        look, view, d = camera_pose(pts if points is not None else None, fit, center, fov)
        d = max(d, 1e-6 * radius)
        cam = self.server.initial_camera
        cam.fov = fov
        cam.look_at = tuple(look)
        cam.position = tuple(look + view * d)
        cam.near, cam.far = 1e-3 * d, 20.0 * (d + radius)
        self._extent = 2.0 * radius
        cell = nice_step(self._extent / 12.0)  # display units
        size = nice_step(self._extent) * 2.0
        z = float(box[0, 2]) if grid_z is None else grid_z * self.scale
        self.handles["grid"] = self.server.scene.add_grid(
            "/grid", width=size, height=size, cell_size=cell, section_size=5 * cell, plane="xy",
            cell_color=(228, 228, 228), section_color=(200, 200, 200), section_thickness=1.2,
            position=(float(center[0]), float(center[1]), z), fade_distance=20.0 * radius)
        self._grid_cell_m = cell / self.scale
        if self._scale_note is not None:
            self._scale_note.content = self._scale_text()

    def set_vessel(self, vertices, faces, *, cap_faces=None, color=VESSEL_COLOR, opacity: float = VESSEL_OPACITY,
                   side: str = "double", frame: bool = True):
        """Draw a vessel lumen once (static): ``vertices`` (V, 3) [m], ``faces`` (F, 3); faces where
        ``cap_faces`` (F,) is true (openings closed for the contact) are left out. ``frame``: point
        the camera at it (:meth:`frame`). Returns the viser mesh handle."""
        v = np.asarray(vertices, float)
        f = np.asarray(faces)
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"vertices must be a finite (V, 3) array in m, got shape {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"faces must be a (F, 3) array of vertex indices in [0, {len(v)}), got shape {f.shape}")
        if cap_faces is not None:
            keep = ~np.asarray(cap_faces, bool).reshape(-1)
            if len(keep) != len(f):
                raise ValueError(f"cap_faces must have one flag per face ({len(f)}), got {len(keep)}")
            f = f[keep]
        used, inverse = np.unique(f, return_inverse=True)
        self.handles["vessel"] = self.server.scene.add_mesh_simple(
            "/vessel", v[used] * self.scale, inverse.reshape(-1, 3).astype(np.uint32), color=tuple(color),
            opacity=float(opacity), side=side, cast_shadow=False, receive_shadow=False)
        if frame:
            self.frame(np.array([v[used].min(0), v[used].max(0)]), points=v[used])
        return self.handles["vessel"]

    def set_route(self, points, *, color=ROUTE_COLOR, width_px: float = 2.5):
        """Draw (or replace) the planned route, a polyline through ``points`` (M, 3) [m]."""
        p = np.asarray(points, float).reshape(-1, 3) * self.scale
        if len(p) < 2:
            raise ValueError(f"a route needs at least 2 points, got {len(p)}")
        self.handles["route"] = self.server.scene.add_line_segments(
            "/route", np.stack([p[:-1], p[1:]], axis=1), tuple(color), thickness=width_px,
            thickness_units="screen", visible="route" not in self._hidden)
        return self.handles["route"]

    def set_target(self, point, *, radius_m: float | None = None, name: str | None = None,
                   color=TARGET_COLOR):
        """Mark the target ``point`` (3,) [m] with a sphere (``radius_m``, default 1 % of the view) and its name."""
        p = np.asarray(point, float).reshape(3) * self.scale
        r = radius_m * self.scale if radius_m is not None else 0.012 * self._extent
        sc = self.server.scene
        self.handles["target"] = sc.add_icosphere("/target", radius=r, color=tuple(color), position=tuple(p),
                                                   cast_shadow=False, visible="target" not in self._hidden)
        if name:
            sc.add_label("/target/label", name, position=(r, 0.0, r), anchor="bottom-left")
        return self.handles["target"]

    def clear_trail(self) -> None:
        for t in self._trails:
            t["n"] = t["head"] = 0
            if t["handle"] is not None:
                t["handle"].visible = False

    def trail(self, rod: int = 0) -> np.ndarray:
        """The tip positions kept in ``rod``'s trail [m], oldest first, (M, 3) with M <= trail_points."""
        t = self._trails[rod]
        cap = len(t["buf"])
        return np.roll(t["buf"], -t["head"], axis=0)[cap - t["n"]:].copy()

    def show(self, what: str, visible: bool) -> None:
        """Show or hide ``what``: "vessel", "route", "target", "trail", "rods" (the Display checkboxes)."""
        if what == "trail":
            handles = [t["handle"] for t in self._trails]
        elif what == "rods":
            handles = [h for key, h in self.handles.items() if isinstance(key, tuple) and key[0] in ("passive", "magnetic")]
        elif what in ("vessel", "route", "target"):
            handles = [self.handles.get(what)]
        else:
            raise ValueError(f"what must be one of vessel, route, target, trail, rods; got {what!r}")
        if visible:
            self._hidden.discard(what)
        else:
            self._hidden.add(what)
        for h in handles:
            if h is not None:
                h.visible = bool(visible)

    # -- per frame -------------------------------------------------------------------------------
    def rod_meshes(self, state, rod: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The tube meshes drawn for ``rod``: {"passive" | "magnetic": (vertices (V, 3) in display
        units, faces (F, 3) uint32)}; the radius is ``thickness`` × the section's."""
        geo, k = self._rods[rod], self.thickness * self.scale
        x, n1, n2 = node_frames(self.model, state, rod)
        xs = x * self.scale
        cu, sv = (geo["cu"], geo["sv"]) if geo["box"] else self._section
        return {kind: (np.concatenate([tube_vertices(xs[i:j], n1[i:j], n2[i:j], geo["a"][i:j] * k, geo["b"][i:j] * k,
                                                     cu, sv) for i, j in ranges]), faces)
                for kind, (ranges, faces) in geo["groups"].items()}

    def update(self, state, control=None, text: str | None = None) -> None:
        """Redraw the rods from ``state`` (tube vertices only: the topology is the model's), the tip
        trails, the base frames and the field or magnet from ``control``; ``text`` in the panel.
        Thread-safe: the Display slider redraws the last state from viser's thread. A state of
        another model raises ValueError: call :meth:`set_model` first."""
        _check_topology(self.model, state)
        self._draw(state, control, text)
        self.frames += 1

    def _draw(self, state, control, text) -> None:
        sc = self.server.scene
        self._last = (state, control)
        with self._draw_lock, self.server.atomic():
            for r in range(self.model.rod_count):
                for kind, (v, faces) in self.rod_meshes(state, r).items():
                    handle = self.handles.get((kind, r))
                    if handle is None:  # first frame: create; later frames send only the vertices
                        color = self.magnetic_color if kind == "magnetic" else self.color
                        self.handles[(kind, r)] = sc.add_mesh_simple(
                            f"/rods/{r}/{kind}", v, faces, color=color, cast_shadow=False, receive_shadow=False,
                            visible="rods" not in self._hidden)
                    else:
                        handle.vertices = v
                self._extend_trail(r, state.x.numpy()[self.model.rod_slice(r)][-1])
            if control is not None:
                pos = control.base_position.numpy()
                for r in range(self.model.rod_count):
                    self.handles[("base", r)].position = tuple(pos[r] * self.scale)
                if control.field is not None:
                    self._draw_field(control.field, state.x.numpy()[self.model.rod_slice(0)][-1])
            if text is not None:
                self._label.content = text

    def _extend_trail(self, r: int, tip: np.ndarray) -> None:
        t = self._trails[r]
        buf, cap = t["buf"], len(t["buf"])
        last = buf[(t["head"] - 1) % cap]
        if t["n"] and np.linalg.norm(tip - last) < self._trail_spacing:
            return
        buf[t["head"]] = tip
        t["head"] = (t["head"] + 1) % cap
        t["n"] = min(t["n"] + 1, cap)
        if t["n"] < 2:
            return
        pts = self.trail(r) * self.scale
        # a fixed count of segments (the unused ones collapsed on the oldest point), so that each
        # frame only replaces the points of one node
        seg = np.repeat(pts[:1], 2 * (cap - 1), axis=0).reshape(cap - 1, 2, 3)
        seg[cap - len(pts):] = np.stack([pts[:-1], pts[1:]], axis=1)
        if t["handle"] is None:
            t["handle"] = self.server.scene.add_line_segments(f"/trail/{r}", seg, TRAIL_COLOR, thickness=2.0,
                                                              thickness_units="screen",
                                                              visible="trail" not in self._hidden)
        else:
            t["handle"].points = seg
            t["handle"].visible = "trail" not in self._hidden

    def _draw_field(self, field, tip: np.ndarray) -> None:
        sc = self.server.scene
        if getattr(field, "magnet", None) is not None:
            self._draw_magnet(field)
            return
        position = getattr(field, "position", None)
        if position is not None:  # a dipole: a sphere where it is
            p = np.asarray(position() if callable(position) else position, float).reshape(-1, 3)[0] * self.scale
            sc.add_icosphere("/field/dipole", radius=0.02 * self._extent, color=FIELD_COLOR, position=tuple(p))
            return
        values = getattr(field, "values", None)
        if values is None:
            return
        b = np.asarray(values, float).reshape(-1, 3)[0]
        norm = float(np.linalg.norm(b))
        if norm == 0.0:
            if "arrow" in self.handles:
                self.handles["arrow"].visible = self.handles["arrow_label"].visible = False
            return
        start = tip * self.scale
        end = start + 0.12 * self._extent * b / norm
        seg = np.stack([start, end])[None, :, :]
        if "arrow" not in self.handles:
            e = self._extent
            self.handles["arrow"] = sc.add_arrows("/field/B", seg, colors=FIELD_COLOR, shaft_radius=0.004 * e,
                                                   head_radius=0.01 * e, head_length=0.03 * e)
            self.handles["arrow_label"] = sc.add_label("/field/label", "", position=tuple(end))
        arrow, label = self.handles["arrow"], self.handles["arrow_label"]
        arrow.points, arrow.visible, label.visible = seg, True, True
        label.position = tuple(end)
        label.text = f"B = {norm * 1e3:.3g} mT"
        if self.controls.auto_steer and "field_mt" in self._widgets:  # show what the controller applies
            az, el = math.degrees(math.atan2(b[1], b[0])), math.degrees(math.asin(max(-1.0, min(1.0, b[2] / norm))))
            self.set_controls(field_mt=round(norm * 1e3, 1), field_azimuth_deg=round(az), field_elevation_deg=round(el))

    def _draw_magnet(self, field) -> None:
        sc, s = self.server.scene, self.scale
        p = np.asarray(field.position, float).reshape(-1, 3)[0] * s
        q = quaternion_wxyz(np.asarray(field.rotation, float).reshape(-1, 3, 3)[0])
        gizmo = self.handles.get("magnet")
        if gizmo is None:
            m = field.magnet
            half = np.asarray(m.half_extent, float) * s
            gizmo = sc.add_transform_controls("/magnet", scale=2.5 * float(half.max()), position=tuple(p), wxyz=q,
                                              line_width=3.0)
            for name, (v, f) in magnet_halves(half, box=not hasattr(m, "diameter")).items():
                sc.add_mesh_simple(f"/magnet/{name}", v, f, color=(200, 40, 40) if name == "north" else (70, 80, 170),
                                   flat_shading=not hasattr(m, "diameter"))
            sc.add_label("/magnet/label", "magnet (N red): drag the gizmo", position=(0.0, 0.0, 1.3 * half[2]))
            bounds, points, grid_z = self._framing  # keep the magnet in the initial view
            rot = np.asarray(field.rotation, float).reshape(-1, 3, 3)[0]
            body = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * half / s
            self.frame(bounds, points=points, also=p / s + body @ rot.T, grid_z=grid_z)

            def on_drag(event) -> None:
                self._magnet_dragging = event.phase != "end"
                if event.client is None:
                    return
                from scipy.spatial.transform import Rotation

                w, x, y, z = (float(c) for c in event.target.wxyz)
                self.controls.set_magnet_pose(np.asarray(event.target.position, float) / s,
                                              Rotation.from_quat([x, y, z, w]).as_matrix())

            gizmo.on_update(on_drag)
            self.handles["magnet"] = gizmo
        elif not self._magnet_dragging:  # the scene moved it (auto-steer): follow
            gizmo.position, gizmo.wxyz = tuple(p), q

    # -- GUI ---------------------------------------------------------------------------------------
    def add_controls(self, **values) -> NavigationControls:
        """Build the navigation GUI (once) from :class:`NavigationControls` ``values`` and return
        the controls object the scene polls (also :attr:`controls`): Insert / Retract / Pause,
        increment [mm] and increments per second, auto-steer, the field's azimuth, elevation and
        strength [mT] (``source="uniform"``; greyed while auto-steer is on, showing the applied
        field) or the magnet's gizmo (``source="magnet"``), the target dropdown, the friction
        coefficient, Reset (also clears the trail), and a Display folder (drawn radius, visibility)."""
        c = self.controls = NavigationControls(**values)
        gui, w = self.server.gui, self._widgets
        with gui.add_folder("Insertion"):
            motion = gui.add_button_group(f"Motion ({c.motion})", ("Insert", "Retract", "Pause"))
            motion.on_click(lambda e: (c.press(e.target.value.lower()), setattr(motion, "label", f"Motion ({c.motion})")))
            w["motion"] = motion
            w["increment_mm"] = gui.add_slider("Increment [mm]", 0.05, max(2.0, c.increment_mm), 0.05, c.increment_mm)
            w["increments_per_s"] = gui.add_slider("Increments per second", 1.0, max(60.0, c.increments_per_s), 1.0,
                                                   c.increments_per_s)
        with gui.add_folder("Field"):
            w["auto_steer"] = gui.add_checkbox("Auto-steer", c.auto_steer)
            if c.source == "uniform":
                w["field_azimuth_deg"] = gui.add_slider("Azimuth [deg]", -180.0, 180.0, 1.0, c.field_azimuth_deg)
                w["field_elevation_deg"] = gui.add_slider("Elevation [deg]", -90.0, 90.0, 1.0, c.field_elevation_deg)
                w["field_mt"] = gui.add_slider("Strength [mT]", 0.0, max(50.0, c.field_mt), 0.5, c.field_mt)
            else:
                gui.add_markdown("Drag the magnet's gizmo to move it (with auto-steer off).")
        with gui.add_folder("Target and contact"):
            if c.targets:
                w["target"] = gui.add_dropdown("Target", tuple(c.targets), initial_value=c.target)
            w["friction"] = gui.add_slider("Friction μ", 0.0, 1.0, 0.01, c.friction)
            pick = w["pick_armed"] = gui.add_checkbox("Pick the target by a click", False)
            pick.on_update(lambda e: setattr(c, "pick_armed", bool(e.target.value)))

        @self.server.scene.on_click()
        def _clicked(event) -> None:  # the ray through the clicked pixel, in drawing units
            if c.pick_armed and event.ray_origin is not None and event.ray_direction is not None:
                c.pick(np.asarray(event.ray_origin, float) / self.scale, event.ray_direction)
                self._widgets["pick_armed"].value = False

        reset = gui.add_button("Reset")
        reset.on_click(lambda _e: (self.clear_trail(), c.request_reset()))
        self._scale_note = gui.add_markdown(self._scale_text())
        for name, handle in list(w.items()):
            if name not in ("motion", "pick_armed"):
                handle.on_update(lambda e, name=name: self._on_widget(name, e))
        with gui.add_folder("Display", expand_by_default=False):
            r_mm = 1e3 * float(np.max(self._rods[0]["a"]))
            w["thickness"] = gui.add_slider(f"Rod radius drawn × (true {r_mm:.2g} mm)", 1.0, 10.0, 0.5, self.thickness)
            w["thickness"].on_update(lambda e: self._set_thickness(float(e.target.value)))
            for what in ("vessel", "route", "trail"):
                box = w[f"show_{what}"] = gui.add_checkbox(f"Show {what}", True)
                box.on_update(lambda e, what=what: self.show(what, bool(e.target.value)))
        self._enable_field_sliders()
        return c

    def _scale_text(self) -> str:
        r_mm = 1e3 * float(np.max(self._rods[0]["a"]))
        return (f"<small>Rod drawn at {self.thickness:g}× its radius ({r_mm:.2g} mm); "
                f"grid cells {self._grid_cell_m * 1e3:.3g} mm.</small>")

    def _set_thickness(self, factor: float) -> None:
        self.thickness = factor
        if self._scale_note is not None:
            self._scale_note.content = self._scale_text()
        if self._last is not None:
            self._draw(*self._last, None)

    def _on_widget(self, name: str, event) -> None:
        if event.client is None:  # set by the program (set_controls), not by the user
            return
        self.controls.set_value(name, type(getattr(self.controls, name))(event.target.value))
        if name == "auto_steer":
            self._enable_field_sliders()

    def _enable_field_sliders(self) -> None:
        for name in ("field_azimuth_deg", "field_elevation_deg", "field_mt"):
            if name in self._widgets:
                self._widgets[name].disabled = self.controls.auto_steer

    def set_controls(self, **values) -> None:
        """Set control values from the program (e.g. ``motion="pause"`` at the target, or the field
        the controller chose); the widgets follow, nothing is recorded as a user change."""
        for name, value in values.items():
            self.controls.set_value(name, value, user=False)
            handle = self._widgets.get(name)
            if name == "motion" and handle is not None:
                handle.label = f"Motion ({value})"
            elif handle is not None:
                handle.value = value
        if "auto_steer" in values:
            self._enable_field_sliders()

    def close(self) -> None:
        self.server.stop()


__all__ = ["NavigationControls", "ViewerNull", "ViewerViser", "node_frames", "tube_faces", "tube_mesh", "tube_vertices"]

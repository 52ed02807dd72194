"""The viewer: tube geometry, a real viser server on a free port, and the live steering scene
run headless. The physics package must not import viser."""

import json
import subprocess
import sys

import numpy as np

from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field
from warp_rods.viewer import ViewerNull, ViewerViser, tube_mesh


def test_tube_mesh_is_a_closed_tube_of_the_right_radius():
    """A straight tube of radius r: every ring vertex at distance r from the axis, faces index
    valid vertices, and every edge is shared by exactly two faces (closed, capped surface)."""
    m, r = 5, 0.2
    pts = np.column_stack([np.linspace(0, 1, m), np.zeros(m), np.zeros(m)])
    d1 = np.tile([0.0, 1.0, 0.0], (m, 1))
    d2 = np.tile([0.0, 0.0, 1.0], (m, 1))
    v, f = tube_mesh(pts, d1, d2, r, r, sides=10)
    radial = np.linalg.norm(v[: m * 10, 1:], axis=1)
    np.testing.assert_allclose(radial, r, rtol=1e-12)
    assert f.min() >= 0 and f.max() < len(v)
    edges = {}
    for tri in f:
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            key = (min(a, b), max(a, b))
            edges[key] = edges.get(key, 0) + 1
    assert set(edges.values()) == {2}


def test_viser_viewer_serves_the_rod():
    spec = CantileverSpec(segments=20)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, 2.0, 5.0))
    viewer = ViewerViser(model, port=0)
    try:
        assert viewer.port > 0
        viewer.update(model.state(), control, text="hello")
        viewer.update(model.state(), control)
        assert viewer.frames == 2
    finally:
        viewer.close()


def test_steer_scene_runs_headless(tmp_path):
    from scenes import steer

    out = tmp_path / "steer.json"
    code = steer.main(["--viewer", "null", "--rotate", "--rate-deg-s", "500", "--seconds", "2.0", "--segments", "20",
                       "--json", str(out), "--quiet"])
    assert code == 0
    d = json.loads(out.read_text())
    assert d["updates"] >= 3 and d["converged"] and d["frames"] == d["updates"]
    phis = [h["phi_deg"] for h in d["history"]]
    assert len(set(np.round(phis, 6))) >= 3  # the field turned


def test_physics_does_not_import_viser():
    code = "import sys, warp_rods, warp_rods.solvers, warp_rods.fields; print('viser' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- navigation viewer (no browser: the drawing data and the control surface) --------------------
import pytest  # noqa: E402
from _viewer_scene import LUMEN_RADIUS, ROD_RADIUS, bent_centerline, bent_tube, place_rod, project, rod_model  # noqa: E402

import warp_rods as wr  # noqa: E402
from warp_rods.viewer import NavigationControls  # noqa: E402


@pytest.fixture
def nav_viewer():
    center = bent_centerline()
    model, pos = rod_model(center, segments=50, magnetic_edges=8)
    state = model.state()
    place_rod(model, state, pos)
    viewer = ViewerViser(model, port=0, scale=1e3, thickness=3.0, trail_points=10)
    yield viewer, model, state, center, pos
    viewer.close()


def test_rod_tube_splits_at_the_magnetised_segment_with_the_drawn_radius(nav_viewer):
    """Passive and magnetised edges are separate tubes: 43 + 9 nodes (the shared node in both), 8
    ring vertices per node plus 2 cap centres; every ring vertex at thickness × r (display mm) from
    its node — exactly, since the ring axes are made perpendicular to the drawn node tangent."""
    viewer, model, state, _, pos = nav_viewer
    meshes = viewer.rod_meshes(state)
    assert set(meshes) == {"passive", "magnetic"}
    for kind, nodes in (("passive", pos[:43]), ("magnetic", pos[42:])):
        v, f = meshes[kind]
        assert v.shape == (len(nodes) * 8 + 2, 3) and f.max() < len(v)
        ring = v[: len(nodes) * 8].reshape(len(nodes), 8, 3) - nodes[:, None, :] * 1e3
        np.testing.assert_allclose(np.linalg.norm(ring, axis=2), 3.0 * ROD_RADIUS * 1e3, rtol=1e-9)


def test_vessel_hides_caps_and_the_camera_frames_it(nav_viewer):
    """Cap triangles are not drawn; after set_vessel every wall vertex projects inside a 16:10
    view, left of the GUI panel, and the vessel spans a good part of it (the framing rule fits
    the points, with an 8 % margin, in the left 75 % of a 3:2 view)."""
    viewer, *_ , center, _ = nav_viewer
    v, f, caps = bent_tube(center, LUMEN_RADIUS)
    handle = viewer.set_vessel(v, f, cap_faces=caps)
    assert len(handle.faces) == int((~caps).sum())
    px, _ = project(viewer, v, 1280, 800)
    assert px[:, 0].min() > 0 and px[:, 0].max() < 1280 - 250 and px[:, 1].min() > 0 and px[:, 1].max() < 800
    assert np.ptp(px[:, 0]) > 0.4 * 1280 or np.ptp(px[:, 1]) > 0.4 * 800
    with pytest.raises(ValueError, match="cap_faces"):
        viewer.set_vessel(v, f, cap_faces=caps[:-1])
    with pytest.raises(ValueError, match="faces"):
        viewer.set_vessel(v, f + len(v))


def test_trail_is_a_bounded_ring_buffer_and_the_field_arrow_follows_the_tip(nav_viewer):
    viewer, model, state, center, pos = nav_viewer
    field = wr.UniformField([0.0, 0.03, 0.0], 1, "cpu")
    control = model.control(field)
    viewer.add_controls(auto_steer=True)
    tips = []
    for k in range(15):
        shifted = pos + np.array([0.0, 0.0, 1e-3 * k])  # 1 mm per frame: above the trail spacing
        place_rod(model, state, shifted)
        viewer.update(state, control)
        tips.append(shifted[-1])
    np.testing.assert_allclose(viewer.trail(), np.array(tips[-10:]), atol=1e-15)  # the newest 10, in order
    arrow = viewer.handles["arrow"].points[0]
    np.testing.assert_allclose(arrow[0], tips[-1] * 1e3, rtol=1e-6)  # float32 on the wire
    direction = (arrow[1] - arrow[0]) / np.linalg.norm(arrow[1] - arrow[0])
    np.testing.assert_allclose(direction, [0.0, 1.0, 0.0], atol=1e-6)
    # auto-steer on: the field sliders show what the controller applies (30 mT along +y)
    c = viewer.controls
    assert (c.field_mt, c.field_azimuth_deg, c.field_elevation_deg) == (30.0, 90.0, 0.0)
    assert c.take_changes() == set()  # shown, not a user change
    viewer.clear_trail()
    assert len(viewer.trail()) == 0


def test_navigation_controls_semantics():
    c = NavigationControls(targets=["aneurysm", "branch_1"], field_mt=20.0, field_azimuth_deg=90.0)
    assert c.target == "aneurysm" and c.paused
    np.testing.assert_allclose(c.field_vector(), [0.0, 0.02, 0.0], atol=1e-15)
    seen = []
    c.on_target(lambda name: seen.append(("target", name)))
    c.on_reset(lambda: seen.append(("reset",)))
    c.on_magnet_pose(lambda p, r: seen.append(("pose", tuple(p))))
    c.press("insert")
    c.set_value("target", "branch_1")
    c.request_reset()
    c.set_magnet_pose([0.1, 0.0, 0.0], np.eye(3))
    assert c.insert_requested and c.target == "branch_1"
    assert seen == [("target", "branch_1"), ("reset",), ("pose", (0.1, 0.0, 0.0))]
    assert c.take_changes() == {"motion", "target", "reset", "magnet_pose"} and c.take_changes() == set()
    assert c.take_reset() and not c.take_reset()
    c.set_value("increment_mm", 0.8)
    c.set_value("increments_per_s", 25.0)
    assert abs(c.insertion_speed_m_s - 0.02) < 1e-15
    for name, value in (("motion", "forward"), ("target", "nowhere"), ("speed", 1.0)):
        with pytest.raises(ValueError, match=name if name != "speed" else "unknown control"):
            c.set_value(name, value)


def test_null_viewer_offers_the_scene_surface_of_the_viser_viewer():
    surface = {"add_controls", "set_controls", "update", "set_vessel", "set_route", "set_target", "frame", "show",
               "clear_trail", "trail", "close"}
    assert surface <= {n for n in dir(ViewerViser) if not n.startswith("_")}
    assert surface <= {n for n in dir(ViewerNull) if not n.startswith("_")}
    null = ViewerNull()
    controls = null.add_controls(targets=["a", "b"], motion="insert", auto_steer=False)
    assert controls is null.controls and controls.insert_requested and not controls.auto_steer
    null.set_controls(motion="pause")
    assert controls.paused and controls.take_changes() == set()


def test_magnet_drawn_as_a_body_that_follows_the_field_pose():
    """A finite magnet: a gizmo (the user drags it; its pose is reported through the controls)
    at the magnet's pose, moved when the scene moves the magnet."""
    spec = CantileverSpec(segments=10)
    model = cantilever_model(spec)
    from warp_rods.fields import Cylinder, MagnetField

    field = MagnetField(Cylinder(diameter=0.02, height=0.02), position=[0.01, -0.06, 0.0], axis=[0.0, 1.0, 0.0],
                        bounds=((-0.03, 0.03), (-0.03, 0.03), (0.05, 0.12)), spacing=0.01)
    viewer = ViewerViser(model, port=0, scale=1e3)
    try:
        control = model.control(field)
        viewer.update(model.state(), control)
        gizmo = viewer.handles["magnet"]
        np.testing.assert_allclose(gizmo.position, [10.0, -60.0, 0.0], atol=1e-9)
        field.set(position=[0.0, -0.08, 0.01])
        viewer.update(model.state(), control)
        np.testing.assert_allclose(gizmo.position, [0.0, -80.0, 10.0], atol=1e-9)
        # local z (the magnetisation) along world +y: the gizmo's rotation maps z to y
        from scipy.spatial.transform import Rotation

        w, x, y, z = gizmo.wxyz
        np.testing.assert_allclose(Rotation.from_quat([x, y, z, w]).apply([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0], atol=1e-9)
    finally:
        viewer.close()


# -- a rebuilt rod (another target: another edge count and magnetised run) -------------------------
def _drawn(viewer, kind):
    return np.asarray(viewer.handles[(kind, 0)].vertices)


def test_set_model_redraws_a_rod_of_another_topology(nav_viewer):
    """After a rebuild (70 edges, 12 magnetised, instead of 50 and 8) the drawn tubes are the new
    rod's: the passive tube over nodes 0..58, the magnetised one over 58..70, each ring at thickness
    × r from its own node (so the orange segment is at the tip, not mid-wire). Before the fix the
    viewer kept the first model's tube topology; a state of the new model must not be drawn on it
    (ValueError), and set_model must rebuild it."""
    viewer, model, state, center, _ = nav_viewer
    viewer.update(state)
    assert _drawn(viewer, "magnetic").shape == (9 * 8 + 2, 3)
    model2, pos2 = rod_model(center, length=60e-3, segments=70, magnetic_edges=12)
    state2 = model2.state()
    place_rod(model2, state2, pos2)
    with pytest.raises(ValueError, match="set_model"):
        viewer.update(state2)
    viewer.set_model(model2)
    viewer.update(state2)
    for kind, nodes in (("passive", pos2[:59]), ("magnetic", pos2[58:])):
        v = _drawn(viewer, kind)
        assert v.shape == (len(nodes) * 8 + 2, 3), kind
        ring = v[: len(nodes) * 8].reshape(len(nodes), 8, 3) - nodes[:, None, :] * 1e3
        # viser holds the vertices in float32: ~1e-7 of coordinates up to ~60 mm is < 1e-4 mm; a ring
        # on the old topology would sit on another node, ~1 mm (an edge) away
        np.testing.assert_allclose(np.linalg.norm(ring, axis=2), 3.0 * ROD_RADIUS * 1e3, atol=1e-4)
    assert len(viewer.trail()) == 1  # the old rod's trail is gone: only the new tip so far


def test_live_navigation_target_switch_rebuilds_the_wire_and_reaches_the_new_target():
    """The live loop of ``scenes.navigate`` driven headless (a viser server, no browser): the user
    picks branch_3 in the Target dropdown of the default phantom. The navigator is rebuilt for the
    new route, with the length the new route asks for (1.2 × route + 20 mm: before the fix it kept
    the aneurysm route's length and ran out of wire 13 mm short, "exhausted"), the viewer draws the
    new rod (its edge count, the magnetised run at the tip), and the run reaches branch_3 with no
    sample outside the wall."""
    from scenes.navigate import build_case, build_navigator, build_parser
    from scenes.navigate_live import LiveSession
    from warp_rods.navigation.cases import plan

    args = build_parser().parse_args(["--quiet", "--port", "0"])
    case = build_case(args)
    route = plan(case, 0.5 * args.diameter, device=args.device)
    nav = build_navigator(args, case, route)
    first_edges = nav.insertion.guidewire.segments
    viewer = ViewerViser(nav.insertion.model, port=0, scale=1e3)
    try:
        session = LiveSession(args, case, route, nav, build_navigator, viewer=viewer)
        session.controls.set_value("target", "branch_3")  # what the dropdown does
        session.tick()
        nav = session.nav
        assert nav is not None and case.target_name == "branch_3"
        assert abs(nav.spec.length - (1.2 * session.route.length + 0.02)) < 1e-12
        assert nav.insertion.guidewire.segments != first_edges  # the situation of the bug
        assert viewer.model is nav.insertion.model
        tip = nav.insertion.guidewire.tip_edges
        n_nodes = nav.insertion.guidewire.segments + 1
        v = _drawn(viewer, "magnetic")
        magnetic_nodes = (len(v) - 2) // 8
        assert magnetic_nodes == n_nodes - tip[0] and tip[-1] == n_nodes - 2  # the run ends at the tip
        for _ in range(2000):
            if nav.done:
                break
            session.tick()
        assert nav.done and nav.outcome == "reached", (nav.outcome, nav.message)
        assert nav.result().max_penetration == 0.0
    finally:
        viewer.close()

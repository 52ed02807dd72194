"""Navigation: the guidewire, the steering law, insertion without tunnelling, and the scene end to end.

References and tolerances:
* discretisation: exact sums (the edge lengths add up to L to round-off) and the stated grading;
* steering law: the command's geometry (field in the plane of the bend, magnet on its field line);
  what the commands do to the simulated tip is tests/test_steering_simulated.py;
* physics: every node and edge sample of the rod stays inside the lumen (a float64 point query of
  the lumen, independent of the contact term and of the navigation's own check) after every
  increment, and the target is reached within the stated tolerance.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from scenes import navigate as scene
from warp_rods.navigation.insertion import slide_along
from warp_rods.navigation.robot import GuidewireSpec, build_guidewire, edge_lengths
from warp_rods.navigation.steering import RoutePath, SteeringController


# -- robot ----------------------------------------------------------------------------------------
def test_edge_lengths_graded_and_exact():
    spec = GuidewireSpec(length=0.15, max_edge=3e-3)
    e = edge_lengths(spec)
    assert abs(e.sum() - spec.length) < 1e-12
    n_tip = math.ceil(spec.tip_length / spec.tip_edge)
    np.testing.assert_allclose(e[-n_tip:], spec.tip_length / n_tip, rtol=1e-12)
    assert np.max(e) <= spec.max_edge * (1 + 1e-9)
    ratio = np.maximum(e[1:] / e[:-1], e[:-1] / e[1:])
    assert np.max(ratio) <= spec.growth * (1 + 1e-9)
    # the fine region: edges within fine_length of the tip are at most fine_edge
    from_tip = np.cumsum(e[::-1])
    assert np.all(e[::-1][from_tip <= spec.fine_length] <= spec.fine_edge * (1 + 1e-9))


def test_guidewire_magnetised_tip_and_stiffer_body():
    spec = GuidewireSpec(length=0.08)
    gw = build_guidewire(spec, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    m = gw.model
    mag = m.magnetization.numpy()
    tip = np.zeros(m.edge_count, bool)
    tip[gw.tip_edges] = True
    assert np.all(mag[~tip] == 0.0)
    np.testing.assert_allclose(mag[tip], [[0.0, 0.0, spec.magnetization]] * int(tip.sum()))
    np.testing.assert_allclose(gw.edge_lengths[tip].sum(), spec.tip_length, rtol=1e-12)
    ea = m.stretch_stiffness.numpy() / spec.section.area
    np.testing.assert_allclose(ea[tip], spec.tip_modulus, rtol=1e-12)
    s = np.concatenate([[0.0], np.cumsum(gw.edge_lengths)])
    behind = spec.length - 0.5 * (s[:-1] + s[1:]) - spec.tip_length
    np.testing.assert_allclose(ea[~tip & (behind < spec.distal_length)], spec.distal_modulus, rtol=1e-12)
    far = behind > spec.distal_length + spec.taper_length
    assert far.any()
    np.testing.assert_allclose(ea[far], spec.body_modulus, rtol=1e-12)
    assert np.all(np.diff(ea[~tip]) <= 1e-6 * spec.body_modulus)  # stiffest proximally, never stiffening distally
    x = m.state().x.numpy()
    np.testing.assert_allclose(x[-1], [0.0, 0.0, spec.length], atol=1e-12)


def test_bad_guidewire_spec():
    with pytest.raises(ValueError, match="tip_length"):
        GuidewireSpec(length=0.004, tip_length=0.005)
    with pytest.raises(ValueError, match="radius"):
        GuidewireSpec(length=0.1, radius=-1.0)


# -- steering law ---------------------------------------------------------------------------------
def _controller(route_points, **kw):
    spec = GuidewireSpec(length=0.1)
    sec = spec.section
    return spec, SteeringController(RoutePath(route_points, np.full(len(route_points), 2e-3)),
                                    tip_length=spec.tip_length, tip_stiffness=spec.tip_modulus * sec.second_moments[0],
                                    tip_moment_per_field=spec.magnetization * sec.area, rod_radius=spec.radius, **kw)


def test_command_turns_the_field_toward_the_route():
    # a route that turns 90° into +y at x = 10 mm; a straight rod along +x ending at x = 8 mm
    pts = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.01, 0.02, 0.0]])
    _, ctl = _controller(pts)
    x = np.stack([np.linspace(-0.02, 0.008, 40), np.zeros(40), np.zeros(40)], axis=1)
    cmd = ctl.command(x, junction_node=30)
    aim = cmd.aim_point - x[30]
    assert aim[1] > 0.0 and cmd.direction[1] > 0.0  # toward +y: the tip is bent into the branch
    np.testing.assert_allclose(cmd.bend_angle, math.atan2(aim[1], aim[0]), atol=1e-9)
    assert cmd.field_angle >= cmd.bend_angle + math.radians(10.0) - 1e-12
    assert abs(cmd.direction[2]) < 1e-12  # in the plane of the bend
    assert cmd.strength <= ctl.max_field
    cmd_m = SteeringController(ctl.route, tip_length=ctl.tip_length, tip_stiffness=ctl.tip_stiffness,
                               tip_moment_per_field=ctl.tip_moment_per_field, rod_radius=ctl.rod_radius,
                               source="magnet").command(x, junction_node=30)
    # the magnet sits on the field line through the junction, moment along it (on-axis B ∥ m)
    off = cmd_m.magnet_position - x[30]
    np.testing.assert_allclose(off / np.linalg.norm(off), cmd_m.direction, atol=1e-12)
    np.testing.assert_allclose(cmd_m.magnet_moment / np.linalg.norm(cmd_m.magnet_moment), cmd_m.direction, atol=1e-12)
    from warp_rods.navigation.steering import MU0

    m = np.linalg.norm(cmd_m.magnet_moment)
    np.testing.assert_allclose(MU0 * 2 * m / (4 * math.pi * np.linalg.norm(off) ** 3), cmd_m.strength, rtol=1e-12)


def test_route_projection_stays_in_its_window():
    # a hairpin: the far leg passes 1 mm from the near one; the windowed projection keeps the near leg
    pts = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.03, 0.001, 0.0], [0.0, 0.001, 0.0]])
    path = RoutePath(pts)
    s_global, _ = path.project([0.01, 0.0009, 0.0])
    s_local, _ = path.project([0.01, 0.0009, 0.0], s_hint=0.01, window=0.005)
    assert s_global > 0.03  # nearest point is on the far leg
    assert abs(s_local - 0.01) < 1e-12


def test_slide_along_a_polyline():
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    new = slide_along(x, 0.5, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(new, [[0.5, 0.0, 0.0], [1.0, 0.5, 0.0], [1.0, 1.5, 0.0]], atol=1e-12)
    back = slide_along(x, -0.5, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(back, [[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.5, 0.0]], atol=1e-12)


# -- the scene ------------------------------------------------------------------------------------
def _inside_everywhere(lumen, centerline, radius):
    """Independent check: float64 lumen query at the nodes and 4 points per edge."""
    x = np.asarray(centerline)
    t = np.linspace(0.0, 1.0, 5)[:-1]
    pts = np.concatenate([x[:-1] + s * (x[1:] - x[:-1]) for s in t] + [x[-1:]])
    q = lumen.query(pts)
    return bool(np.all(q.inside)), float(np.min(q.clearance) - radius)


def _brute_inside(lumen, centerline, radius):
    """Independent check (tests/_brute_inside.py: numpy point–triangle distances at points ≤ r/2
    apart, winding number of node 0; not the package's clearance routine)."""
    from _brute_inside import BruteWall

    return BruteWall(lumen.vertices, lumen.faces).rod_inside(np.asarray(centerline), radius)


def test_default_phantom_reaches_the_aneurysm(tmp_path):
    out = tmp_path / "nav.json"
    code = scene.main(["--test", "--viewer", "null", "--quiet", "--json", str(out), "--plot", str(tmp_path / "nav.png")])
    data = json.loads(out.read_text())
    assert code == 0, data["message"]
    # reached is an arc-length criterion along the route (navigation/reach.py), not a Euclidean ball
    assert data["reached"] and data["tip_arc_error_m"] <= data["reach_tolerance_m"]
    assert data["max_penetration_m"] == 0.0
    assert (tmp_path / "nav.png").stat().st_size > 10_000
    from warp_rods.navigation.cases import phantom_case

    case = phantom_case(0, "aneurysm")
    ext = case.lumen.extend_opening(case.inlet.index, data["rod_length_m"] + 0.02)
    inside, clear = _brute_inside(ext, data["final_centerline_m"], data["rod_radius_m"])
    assert inside and clear > -0.01 * data["rod_radius_m"], clear  # δ = 1 % r: the sampling rule's dip


def test_open_aortic_arch_in_mm_from_the_iliac_to_a_carotid(tmp_path):
    """A user-style mesh (coarse, open at every end, normals inward, millimetres): a ~440 mm route
    from the right iliac opening into the brachiocephalic/right carotid, at the largest increment."""
    from warp_rods.vessels import load_lumen
    from warp_rods.vessels.anatomy import make_aortic_arch

    path = tmp_path / "arch.stl"
    _, _, info = make_aortic_arch(path, return_info=True)
    out = tmp_path / "arch.json"
    inlet = [f"{v:.6g}" for v in info["iliac_center"]]
    target = [f"{v:.6g}" for v in info["carotid_target"]]
    code = scene.main(["--test", "--viewer", "null", "--quiet", "--vessel", str(path), "--units", "mm",
                       "--inlet", *inlet, "--inlet-dir", *[f"{v:.6g}" for v in info["iliac_normal"]],
                       "--target-point", *target, "--increment-mm", f"{scene.MAX_INCREMENT_MM:g}", "--json", str(out)])
    data = json.loads(out.read_text())
    assert code == 0, data["message"]
    assert data["route_length_m"] > 0.4
    assert data["reached"] and data["max_penetration_m"] == 0.0
    lumen = load_lumen(path, units="mm")
    k = int(np.argmin([np.linalg.norm(o.center - np.asarray(info["iliac_center"]) * 1e-3) for o in lumen.openings]))
    ext = lumen.extend_opening(k, data["rod_length_m"] + 0.02)
    inside, clear = _brute_inside(ext, data["final_centerline_m"], data["rod_radius_m"])
    assert inside and clear > -0.01 * data["rod_radius_m"], clear


def test_brute_force_inside_check_sees_an_edge_through_a_thin_septum():
    """The independent check of the navigation tests (tests/_brute_inside.py) against a known
    answer: a U-shaped lumen (a box with a 0.2 mm slot cut in from one end: two legs behind a thin
    septum, y = 1.0–1.2 mm) and a 4 mm edge (r = 0.3 mm) across the slot from one leg into the
    other. The old check (4 points per edge, 1 mm apart here) has no point within 0.4 mm of the slot
    and passes it (clearance +0.1 mm: what it could not see); the brute-force check (points ≤ r/2
    apart) has one in the slot (clearance ≤ 0.1 mm − r). On a rod clear of the slot its distances
    equal ``lumen.query``'s to 1e-12 m (both float64 point–triangle distances)."""
    import manifold3d as m3
    from _brute_inside import BruteWall, check_points
    from warp_rods.vessels import Lumen

    def cube(lo, hi):
        return m3.Manifold.cube(np.subtract(hi, lo).tolist()).translate(list(lo))

    r = 0.3e-3
    u = (cube([-0.015, -0.008, -0.008], [0.035, 0.015, 0.008]) - cube([5e-3, 1e-3, -0.009], [0.04, 1.2e-3, 0.009]))
    mesh = u.to_mesh()
    lumen = Lumen.from_arrays(np.asarray(mesh.vert_properties[:, :3], float), np.asarray(mesh.tri_verts, np.int32))
    wall = BruteWall(lumen.vertices, lumen.faces)
    through = np.array([[0.010, -4.4e-3, 0.0], [0.010, -1.4e-3, 0.0], [0.010, 2.6e-3, 0.0], [0.010, 5.6e-3, 0.0]])
    inside_old, clear_old = _inside_everywhere(lumen, through, r)
    assert inside_old and clear_old > 0.09e-3  # blind
    inside, clear = wall.rod_inside(through, r)
    assert not inside and clear <= 0.1e-3 - r  # a point in the slot is within 0.1 mm of a face
    clear_rod = np.array([[0.0, -2e-3, 1e-3], [0.004, -1.5e-3, 2e-3], [0.012, -0.5e-3, 3e-3], [0.02, 0.4e-3, 1e-3]])
    pts = check_points(clear_rod, r)
    np.testing.assert_allclose(wall.distance(pts, 1.0), np.abs(lumen.query(pts).clearance), rtol=0, atol=1e-12)
    assert wall.rod_inside(clear_rod, r)[0]


def test_largest_increment_does_not_tunnel():
    """20 increments of the largest offered size (5 mm) into the phantom: up to 70 mm inserted,
    through its bends to the aneurysm, with the navigator's retract-and-retry near the target (steps
    of −5 mm), in contact most of the way (≥ 10 increments end with a check point inside ĝ;
    measured 16).
    Would catch: a sample of the rod ending across the wall (tunnelled) after any increment, which
    the old check (4 points per 3 mm edge, 0.75 mm > 2r apart, 6 increments: 25 mm, barely touching)
    could not see. Independent check (tests/_brute_inside.py): ``lumen.query``, the navigator's
    ``WallCheck`` and the contact term share one clearance routine (``_query.wall_clearance``), so the
    reference is a numpy brute-force point–triangle distance at points ≤ r/2 apart along every edge
    plus the winding number of node 0: a centreline crossing a wall anywhere would put a check point
    within r/2 of it (clearance ≤ −r/2). Tolerance: the contact term keeps g > 0 only at its own
    samples (19 per edge); between them the sampling rule lets the surface dip by δ = 1 % r at a
    convex wall of radius ≥ 1 mm, so the check points must clear −δ (measured: ≥ +5e-5 m)."""
    from _brute_inside import BruteWall
    from warp_rods.navigation.cases import phantom_case, plan
    from warp_rods.navigation.navigator import Navigator

    case = phantom_case(0, "aneurysm")
    route = plan(case, 0.3e-3)
    spec = GuidewireSpec(length=1.2 * route.length + 0.02, max_edge=3e-3)
    nav = Navigator(spec, case.lumen, case.inlet, route, case.target, increment=scene.MAX_INCREMENT_MM * 1e-3)
    ins = nav.insertion
    wall = BruteWall(ins.lumen.vertices, ins.lumen.faces)  # the sheathed, closed surface (caps included)
    dhat = float(ins.contact.dhat_np[0])
    delta = ins.contact.depth_fraction * spec.radius
    in_contact, deepest, retracted = 0, 0.0, False
    for _ in range(20):
        before = ins.inserted
        rep = nav.step()
        if rep is None:
            break
        assert rep.converged, rep.message
        assert rep.max_penetration == 0.0
        retracted |= ins.inserted < before - 1e-9
        deepest = max(deepest, ins.inserted)
        inside, clear = wall.rod_inside(ins.positions, spec.radius)
        assert inside and clear > -delta, (nav.steps, ins.inserted, clear)
        in_contact += clear < dhat
    assert deepest >= 0.06 - 1e-9 and in_contact >= 10, (deepest, in_contact)  # 12 x 5 mm: through the bends
    assert retracted  # the -5 mm increments of the retract-and-retry were checked too


def test_magnet_source_steers_with_the_dipole_on_its_axis():
    """--source magnet: the dipole sits on the wanted field line through the junction, so the field
    there is the wanted one (on-axis B ∥ m, |B| = μ0·2|m|/(4π D³)); the wire advances along the route."""
    from warp_rods.fields import field_at
    from warp_rods.navigation.cases import phantom_case, plan
    from warp_rods.navigation.navigator import Navigator

    case = phantom_case(0, "aneurysm")
    route = plan(case, 0.3e-3)
    spec = GuidewireSpec(length=1.2 * route.length + 0.02, max_edge=3e-3)
    nav = Navigator(spec, case.lumen, case.inlet, route, case.target, source="magnet")
    for _ in range(25):
        rep = nav.step()
        assert rep.converged and rep.max_penetration == 0.0
    assert nav.last_command.s_tip > 0.015
    x = nav.insertion.state.x.numpy()
    cmd = nav.controller.command(x, nav.junction)
    nav._apply_field(cmd)
    b = np.asarray(field_at(nav.field, x[nav.junction][None], gradient=False)[0]).reshape(-1, 3)[0]
    np.testing.assert_allclose(b, cmd.field, rtol=1e-9)  # exact dipole field on its axis


@pytest.mark.parametrize("argv, message", [
    (["--vessel", "/nonexistent/arch.stl", "--units", "mm", "--inlet", "0", "0", "0", "--target-point", "0", "0", "1"],
     "no such file"),
    (["--vessel", "ARCH", "--units", "m", "--inlet", "-42", "6", "0", "--target-point", "-25", "-2.3", "410"],
     "units"),
    (["--vessel", "ARCH", "--units", "mm", "--inlet", "-42", "6", "0", "--target-point", "300", "0", "0"],
     "outside the lumen"),
    (["--vessel", "ARCH", "--units", "mm", "--inlet", "500", "500", "0", "--target-point", "-25", "-2.3", "410"],
     "nearest opening"),
    (["--increment-mm", "50"], "increment_mm"),
    (["--target", "nowhere"], "not a target"),
])
def test_bad_input_is_one_error_line(argv, message, tmp_path, capsys):
    from scenes.common import run_scene
    from warp_rods.vessels.anatomy import make_aortic_arch

    if "ARCH" in argv:
        path = tmp_path / "arch.stl"
        make_aortic_arch(path)
        argv = [str(path) if a == "ARCH" else a for a in argv]
    with pytest.raises(SystemExit) as exc:
        run_scene(scene.main, argv + ["--viewer", "null", "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0], err
    if message == "outside the lumen":
        assert "mm" in err[0] and "beyond the wall" in err[0]


def test_wall_check_side_with_known_clearances_matches_the_full_query():
    """The increment check's node sides (``WallCheck.clearance(..., known=)``: the unsigned
    clearances of the same points from the sample check, only the side decided) against the full
    signed query without hints, at points near the phantom's wall on both sides (≤ 0.4 mm in and
    out along the face normals) and far inside. Tolerance: the same side everywhere; inside
    bitwise equal (the same float64 distance); outside to 4 ulp (−(g + r) − r instead of −d − r
    rounds differently); asked twice (the second call's side balls and hints)."""
    from warp_rods.navigation.cases import phantom_case
    from warp_rods.navigation.wallcheck import WallCheck

    lumen = phantom_case(0, "aneurysm").lumen
    rng = np.random.default_rng(3)
    f = lumen.faces[~lumen.cap_faces][rng.choice(int((~lumen.cap_faces).sum()), 300, replace=False)]
    v = lumen.vertices
    c = v[f].mean(axis=1)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    pts = np.concatenate([c + rng.uniform(-4e-4, 4e-4, (len(c), 1)) * n, c - 2e-3 * n])
    radius, reach = 1e-4, 6e-4
    wc = WallCheck(lumen, len(pts), radius)
    ref = WallCheck(lumen, len(pts), radius).clearance(pts, signed=True, reach=reach)
    assert np.any(ref < -radius) and np.any(ref > 0.0)  # both sides present
    for _ in range(2):
        known = wc.clearance(pts, signed=False, reach=reach, balls="samples")
        got = wc.clearance(pts, signed=True, reach=reach, balls="nodes", known=known)
        out = ref < -radius
        np.testing.assert_array_equal(got < -radius, out)
        np.testing.assert_array_equal(got[~out], ref[~out])
        np.testing.assert_allclose(got[out], ref[out], rtol=4 * np.finfo(float).eps, atol=0.0)


def test_wall_check_lower_bounds_above_a_floor_keep_the_minimum_test_exact():
    """The warm start's check (``WallCheck.clearance(..., above=floor)``): points certified above the
    floor by the last exact call's points (1-Lipschitz distance) get a lower bound instead of a
    query. Against exact clearances of the same moved points (≤ 0.15 mm from the recorded ones, near
    the phantom's wall inside, floor 20 µm): every value is ≤ the exact one (a lower bound, up to the
    recorded rounding allowance), every value ≤ the floor is bitwise the exact one, and the minimum's
    test against the floor agrees, for a set that passes it and one with a point pushed below it."""
    from warp_rods.navigation.cases import phantom_case
    from warp_rods.navigation.wallcheck import WallCheck

    lumen = phantom_case(0, "aneurysm").lumen
    rng = np.random.default_rng(5)
    f = lumen.faces[~lumen.cap_faces][rng.choice(int((~lumen.cap_faces).sum()), 400, replace=False)]
    v = lumen.vertices
    c = v[f].mean(axis=1)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    radius, reach, floor = 1e-4, 6e-4, 2e-5
    pts = c - rng.uniform(radius + 2.5e-4, 1.5e-3, (len(c), 1)) * n  # inside, 0.25 to 1.4 mm clear
    exact = WallCheck(lumen, len(pts), radius)
    for push in (False, True):
        wc = WallCheck(lumen, len(pts), radius)
        wc.clearance(pts, signed=False, reach=reach, balls="samples")  # the exact call records
        moved = pts + rng.uniform(-1.5e-4, 1.5e-4, pts.shape) / np.sqrt(3.0)
        if push:
            moved[7] = c[7] - (radius + 0.5 * floor) * n[7]  # 10 µm clear: below the floor
        ref = exact.clearance(moved, signed=False, reach=reach)
        got = wc.clearance(moved, signed=False, reach=reach, balls="samples", above=floor)
        assert np.all(got <= ref + 1e-12)
        low = got <= floor
        np.testing.assert_array_equal(got[low], ref[low])
        assert (np.min(got) > floor) == (np.min(ref) > floor) == (not push)
        assert np.count_nonzero(got < ref - 1e-12) > 0  # some points were certified, not queried

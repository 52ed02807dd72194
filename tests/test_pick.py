"""A target picked by a click: the ray through the clicked pixel, the lumen point on it farthest
from the wall (``warp_rods.vessels.pick``), and the live navigation re-planned to it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from _route_meshes import make_lumen, swept_tube
from warp_rods.vessels.pick import CHORD_SAMPLES, ray_hits, target_on_ray

R = 2e-3


@pytest.fixture(scope="module")
def tube():
    c = np.stack([np.linspace(0.0, 0.04, 21), np.zeros(21), np.zeros(21)], 1)
    v, f, cap = swept_tube(c, R, 64)
    return make_lumen(v, f, cap)


def test_click_across_a_tube_picks_the_centre_of_its_chord(tube):
    """A ray across a straight tube (radius 2 mm, 64-gon) at 0.5 mm from its axis: the point of the
    chord farthest from the wall is its midpoint, the foot of the axis (clearance R − 0.5 mm). Tolerance: the chord's sample spacing (chord / (CHORD_SAMPLES − 1)) plus the polygon's
    sagitta R(1 − cos(π/64)). Would catch a target on the wall (the first hit) or beyond the tube."""
    y0 = 0.5e-3
    p = target_on_ray(tube, [0.01, y0, 0.05], [0.0, 0.0, -1.0], min_clearance=0.3e-3)
    chord = 2.0 * math.sqrt(R**2 - y0**2)
    tol = chord / (CHORD_SAMPLES - 1) + R * (1.0 - math.cos(math.pi / 64))
    np.testing.assert_allclose(p, [0.01, y0, 0.0], atol=tol)
    assert abs(float(tube.query(p[None]).clearance[0]) - (R - y0)) < tol


def test_ray_hits_are_the_two_wall_crossings(tube):
    """Möller–Trumbore against the tube: a ray along −z through the axis crosses the wall twice, at
    t = 50 mm ∓ R (to the polygon's sagitta), whichever face or edge it passes."""
    walls = tube.faces[~tube.cap_faces]
    t = ray_hits(tube.vertices, walls, [0.0101, 0.0, 0.05], [0.0, 0.0, -1.0])
    t = t[np.concatenate([[True], np.diff(t) > 1e-12])]
    assert len(t) == 2
    np.testing.assert_allclose(t, [0.05 - R, 0.05 + R], atol=R * (1 - math.cos(math.pi / 64)) + 1e-12)


def test_clicks_that_cannot_be_a_target_say_why(tube):
    with pytest.raises(ValueError, match="not on the vessel"):
        target_on_ray(tube, [0.01, 0.01, 0.05], [0.0, 0.0, -1.0])  # passes beside the tube
    with pytest.raises(ValueError, match="too narrow"):
        target_on_ray(tube, [0.01, 1.9e-3, 0.05], [0.0, 0.0, -1.0], min_clearance=0.3e-3)  # grazes the wall
    with pytest.raises(ValueError, match="nonzero direction"):
        target_on_ray(tube, [0.01, 0.0, 0.05], [0.0, 0.0, 0.0])


def test_live_navigation_replans_to_a_clicked_target():
    """The live loop of ``scenes.navigate`` driven headless: the user arms picking and clicks the
    default phantom from above, on branch_3 (the ray down −z through it). The target becomes the
    picked lumen point (within the vessel there: closer to branch_3's point than its lumen
    radius), the route is planned to it and the guidewire rebuilt for that route's length; the
    run then inserts with no sample outside. A click beside the vessel leaves the target as it was
    and says why."""
    from scenes.navigate import build_case, build_navigator, build_parser
    from scenes.navigate_live import LiveSession
    from warp_rods.navigation.cases import plan
    from warp_rods.viewer import ViewerViser

    args = build_parser().parse_args(["--quiet", "--port", "0"])
    case = build_case(args)
    route = plan(case, 0.5 * args.diameter, device=args.device)
    nav = build_navigator(args, case, route)
    viewer = ViewerViser(nav.insertion.model, port=0, scale=1e3)
    try:
        session = LiveSession(args, case, route, nav, build_navigator, viewer=viewer)
        c = session.controls
        branch = np.asarray(case.targets["branch_3"], float)
        c.pick_armed = True
        c.pick(branch + [0.0, 0.0, 0.2], [0.0, 0.0, -1.0])  # what the click does
        assert not c.pick_armed
        session.tick()
        assert case.target_name == "picked", session.pick_message
        clearance = float(case.lumen.query(branch[None]).clearance[0])
        assert np.linalg.norm(case.target - branch) < clearance
        assert np.linalg.norm(session.route.points[-1] - case.target) < 1e-9
        assert abs(session.nav.spec.length - (1.2 * session.route.length + 0.02)) < 1e-12
        for _ in range(10):
            session.tick()
        assert session.nav.insertion.inserted > 0.0 and session.nav.result().max_penetration == 0.0
        before = case.target.copy()
        c.pick(branch + [0.05, 0.05, 0.2], [0.0, 0.0, -1.0])  # beside the phantom
        session.tick()
        assert np.array_equal(case.target, before) and session.pick_message.startswith("no target there")
    finally:
        viewer.close()

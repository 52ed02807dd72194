"""Recovery: a wrong branch and a jammed tip are retracted and retried until the target is reached;
a run that cannot recover ends with the reason and the furthest point reached.

The disturbances are forced through :class:`Navigator`'s ``command_hook`` (an operator's or a
disturbance's override of the controller's command) during the first attempt only, on small
closed meshes cut open at the inlet (:func:`warp_rods.navigation.cases.user_case`):

* a Y bifurcation (35° branches, r = 2 mm): the field mirrored across the fork's plane sends
  the tip into the other branch;
* a 90° side branch with the stem continuing 4 mm beyond the fork as a blind pouch: a field
  held along the stem pushes the tip straight into the pouch's end, where it sticks while the
  body behind it buckles.

Independent checks: the tip positions are compared with the mesh's own geometry (which branch,
which pouch: coordinates of the generator, not the navigator's read-outs), every rod sample is
inside the lumen by a float64 point query of the lumen (not the contact term, not the
navigator's wall check), and the failure's furthest point is compared with the fork's arc
length on the route (a tip in the wrong branch is not progress along the route).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from _route_meshes import make_lumen, side_branch, y_bifurcation

RADIUS = 2e-3  # vessel radius [m]


def _case(vertices, faces, target):
    from warp_rods.navigation.cases import plan, user_case

    case = user_case("test mesh", units="m", inlet=(0.003, 0.0, 0.0), inlet_dir=(1.0, 0.0, 0.0),
                     lumen=make_lumen(vertices, faces), targets={"target": target})
    return case, plan(case, 0.3e-3)


def _navigator(case, route, hook, **kw):
    from warp_rods.navigation.navigator import Navigator
    from warp_rods.navigation.robot import GuidewireSpec

    spec = GuidewireSpec(length=1.2 * route.length + 0.02, max_edge=3e-3)
    return Navigator(spec, case.lumen, case.inlet, route, case.target, command_hook=hook, **kw)


def _mirror_y(cmd):
    """The command reflected across the plane y = 0 (the fork's plane of symmetry)."""
    flip = np.array([1.0, -1.0, 1.0])
    cmd.field, cmd.direction = cmd.field * flip, cmd.direction * flip
    return cmd


def _events(nav, name):
    return [e for e in nav.events if e["event"] == name]


def _inside(nav):
    """Float64 lumen query (sheath included) at the nodes and 4 points per edge: all inside, and
    the smallest clearance minus the rod radius [m]."""
    x = nav.insertion.positions
    t = np.linspace(0.0, 1.0, 5)[:-1]
    pts = np.concatenate([x[:-1] + s * (x[1:] - x[:-1]) for s in t] + [x[-1:]])
    q = nav.insertion.lumen.query(pts)
    return bool(np.all(q.inside)), float(np.min(q.clearance) - nav.spec.radius)


def _tip_at_step(nav, step):
    return np.asarray(nav.history[step - 1]["tip"], float)


@pytest.fixture(scope="module")
def y_case():
    v, f, tips = y_bifurcation(radius=RADIUS, stem=0.025, branch=0.025, angle_deg=35.0, sections=32)
    return _case(v, f, tips[0])  # target in the +y branch


def test_wrong_branch_is_retracted_and_retried(y_case):
    """Would catch: a wrong branch not detected (the tip pushed on to the -y branch's blind end
    and the run ending "exhausted"), a retraction that does not bring the tip back behind the fork,
    or a retry that repeats the wrong turn."""
    case, route = y_case
    nav = _navigator(case, route, lambda n, c: _mirror_y(c) if n.retractions == 0 else c)
    res = nav.run(300)
    off = _events(nav, "off route")
    assert len(off) >= 1, nav.events
    # at detection the tip was in the -y branch (beyond the fork, on the far side of its plane)
    tip = _tip_at_step(nav, off[0]["step"])
    assert tip[0] > 0.025 and tip[1] < -0.5 * RADIUS, tip
    retry = _events(nav, "retry")
    assert retry and retry[0]["step"] > off[0]["step"]
    # the retraction brought the tip back behind the fork (x < 25 mm on the stem's axis)
    assert _tip_at_step(nav, retry[0]["step"])[0] < 0.025
    assert res.reached, res.message
    assert res.retractions == 1
    assert res.tip_position[1] > RADIUS  # in the +y branch, the target's
    assert res.tip_arc_error <= nav.reach_tolerance
    assert res.max_penetration == 0.0
    inside, clear = _inside(nav)
    assert inside and clear > -1e-9, clear


def test_jammed_tip_in_a_blind_pouch_is_retracted_and_retried():
    """Would catch: a jammed tip (stuck in a dead end, the body buckling behind it) that is
    never detected as a stall, a stall mistaken for a wrong branch though the tip is still in the
    fork's lumen, a retraction that pulls back only the nominal length and not the buckled slack
    (the tip would stay in the pouch), or a retry that jams again."""
    stem, pouch = 0.025, 0.004
    v, f, target = side_branch(radius=RADIUS, stem=stem, pouch=pouch, branch=0.025, angle_deg=90.0)
    case, route = _case(v, f, target)

    def along_stem(nav, cmd):  # attempt 0: a 20 mT field along the stem keeps the tip straight
        if nav.retractions == 0:
            cmd.direction = np.array([1.0, 0.0, 0.0])
            cmd.field, cmd.strength = 0.02 * cmd.direction, 0.02
        return cmd

    nav = _navigator(case, route, along_stem, steering={"stall_window": 0.006})
    res = nav.run(300)
    stalls = _events(nav, "stalled")
    assert stalls and not _events(nav, "off route"), nav.events
    # stuck in the pouch: beyond the fork along the stem, not in the branch
    tip = _tip_at_step(nav, stalls[0]["step"])
    assert stem + RADIUS < tip[0] < stem + pouch + RADIUS and tip[1] < RADIUS, tip
    retract = _events(nav, "retract")[0]
    assert retract["slack"] > 3e-3  # the body pushed in beyond the tip's progress: a jam
    assert retract["length"] >= nav.retract_length + retract["slack"] - 1e-12
    assert res.reached, res.message
    assert res.retractions == 1 and res.tip_position[1] > stem * 0.5
    assert res.max_penetration == 0.0
    inside, clear = _inside(nav)
    assert inside and clear > -1e-9, clear


def test_unrecovered_run_ends_with_the_reason_and_the_furthest_point(y_case, tmp_path):
    """The wrong turn forced on every attempt, one retraction allowed: the run gives up. Would
    catch: a failure without its reason, a furthest point that counts the wrong branch as progress
    along the route (it must lie at the fork, within 5 mm), or a JSON that lacks either."""
    from scenes.common import write_json
    from scenes.navigate import summary
    from warp_rods.navigation.steering import RoutePath

    case, route = y_case
    nav = _navigator(case, route, lambda n, c: _mirror_y(c), max_retractions=1)
    res = nav.run(300)
    assert not res.reached and res.outcome == "gave up"
    assert res.message.startswith("off route again after 1 retractions"), res.message
    m = re.search(r"furthest point reached: ([0-9.]+) mm of the ([0-9.]+) mm route", res.message)
    assert m, res.message
    assert abs(float(m.group(1)) - res.furthest_s * 1e3) < 0.06
    assert abs(float(m.group(2)) - route.length * 1e3) < 0.06
    s_fork, _ = RoutePath(route.points).project([0.025, 0.0, 0.0])
    assert abs(res.furthest_s - s_fork) < 5e-3, (res.furthest_s, s_fork)
    assert res.furthest_s < route.length - 10e-3
    np.testing.assert_allclose(RoutePath(route.points).project(res.furthest_position)[0], res.furthest_s, atol=3e-3)
    out = tmp_path / "fail.json"
    write_json(str(out), summary(nav, res, route, 0.0))
    data = json.loads(out.read_text())
    assert data["reached"] is False and data["outcome"] == "gave up"
    assert data["failure_reason"] == res.message
    assert math.isclose(data["furthest_arc_length_m"], res.furthest_s, rel_tol=1e-12)
    assert data["retractions"] == 1
    assert [e["event"] for e in data["retraction_events"]].count("retract") == 1


def _bend_centerline(bend_radius=0.008):
    """12 mm straight along +x, a 90° arc of ``bend_radius`` towards +y, 30 mm straight along +y [m]."""
    s1 = np.linspace(0.0, 0.012, 13)[:-1]
    phi = np.linspace(0.0, np.pi / 2, 40)
    s2 = np.linspace(0.0, 0.03, 31)[1:]
    return np.concatenate([np.column_stack([s1, 0 * s1, 0 * s1]),
                           np.column_stack([0.012 + bend_radius * np.sin(phi), bend_radius * (1 - np.cos(phi)), 0 * phi]),
                           np.column_stack([0.012 + bend_radius + 0 * s2, bend_radius + s2, 0 * s2])])


def _arc_length(polyline, p):
    """Arc length along ``polyline`` of the point of it nearest to p [m]."""
    seg = np.diff(polyline, axis=0)
    ln = np.linalg.norm(seg, axis=1)
    t = np.clip(np.einsum("ij,ij->i", p - polyline[:-1], seg) / ln**2, 0.0, 1.0)
    k = int(np.argmin(np.linalg.norm(polyline[:-1] + t[:, None] * seg - p, axis=1)))
    return float(np.concatenate([[0.0], np.cumsum(ln)])[k] + t[k] * ln[k])


def test_insertion_retracts_by_a_negative_increment_and_reinserts_to_the_same_state():
    """``Insertion.advance(-d)`` at the insertion level (no navigator): a wire (r = 0.3 mm, μ = 0.05)
    pushed 45 mm in 5 mm increments through a 90° bend (tube radius 2 mm, bend radius 8 mm, no
    field: it rides the bend's outer wall), then pulled back d = 25 mm in ONE increment (its tip from
    past the bend back to the bend's start) and pushed in again, 5 × 5 mm.
    Would catch: a retraction that does not move the clamp back by exactly d (inserted length and
    node 0 to 1e-14 m: the same float arithmetic, a few ulps), that leaves the tip in place or moves
    it by the wrong amount (its arc length along the tube drops by d plus at most the bend's path
    difference between outer and inner wall, π(R − r) = 5.3 mm: the pulled wire cuts the inside of
    the bend; measured d + 1.3 mm), a retracted rod outside the wall (the numpy brute-force check
    of tests/_brute_inside.py, points ≤ r/2 apart; −δ = −1 % r for the surface between contact
    samples, measured +2.2e-5 m), an unconverged state, a retraction past the start position (it
    stops at 0), or a re-insertion that does not return. Tolerance of the return, 1 µm on every
    node: friction makes the equilibrium path dependent only through samples that stick (slip
    below ε = 1e-3 r = 0.3 µm, the smoothed Coulomb law's creep); re-inserted, every sample slides
    forward again by millimetres, so the friction force is again the saturated μλ in the same
    direction as on the way in and the rod returns to the same sliding equilibrium (measured
    1e-16 m); 1 µm = 3ε still admits a stuck sample's creep."""
    from _brute_inside import BruteWall
    from _route_meshes import swept_tube
    from warp_rods.navigation.cases import user_case
    from warp_rods.navigation.insertion import Insertion
    from warp_rods.navigation.robot import GuidewireSpec

    c = _bend_centerline()
    v, f, cap = swept_tube(c, RADIUS, sections=32)
    case = user_case("bend", units="m", inlet=(0.0, 0.0, 0.0), lumen=make_lumen(v, f, cap), target=(0.02, 0.03, 0.0))
    spec = GuidewireSpec(length=0.08, max_edge=3e-3)
    ins = Insertion(spec, case.lumen, case.inlet, field=None)
    wall = BruteWall(ins.lumen.vertices, ins.lumen.faces)  # the sheathed, closed surface
    delta = ins.contact.depth_fraction * spec.radius
    for _ in range(9):
        assert ins.advance(5e-3).converged
    x_in, inserted = ins.positions, ins.inserted
    s_in = _arc_length(c, x_in[-1])
    assert s_in > 0.012 + 0.5 * np.pi * 0.008 + 0.01  # the tip 10 mm past the bend

    d = 0.025
    rep = ins.advance(-d)
    x = ins.positions
    assert rep.converged and rep.status == "converged", rep.message
    assert rep.delta == -d and abs(rep.applied + d) <= 1e-14 and abs(rep.inserted - (inserted - d)) <= 1e-14
    np.testing.assert_allclose(x[0] - x_in[0], -d * ins.axis, rtol=0, atol=1e-14)  # the clamp moved back d
    np.testing.assert_allclose(x[0], ins.base_start + ins.inserted * ins.axis, rtol=0, atol=1e-14)
    pulled = s_in - _arc_length(c, x[-1])
    assert d - 1e-4 <= pulled <= d + np.pi * (RADIUS - spec.radius), pulled
    assert rep.max_penetration == 0.0
    inside, clear = wall.rod_inside(x, spec.radius)
    assert inside and clear > -delta, clear

    for _ in range(5):
        rep = ins.advance(5e-3)
        assert rep.converged, rep.message
    assert abs(ins.inserted - inserted) <= 1e-14
    np.testing.assert_allclose(ins.positions, x_in, rtol=0, atol=1e-6)  # back to the same equilibrium
    assert wall.rod_inside(ins.positions, spec.radius)[0]

    # pulled back further than it is in: the clamp stops at its start position
    before = ins.inserted
    rep = ins.advance(-(before + 5e-3))
    assert rep.converged and rep.inserted == 0.0 and abs(rep.applied + before) <= 1e-14
    np.testing.assert_allclose(ins.positions[0], ins.base_start, rtol=0, atol=1e-14)
    inside, clear = wall.rod_inside(ins.positions, spec.radius)
    assert inside and clear > -delta, clear

"""Lumen surfaces: point queries against closed forms, loading open/flipped STL, openings, caps, refusals.

Reference geometry is a regular n-gon prism (a faceted cylinder). For a point inside a convex polytope
the distance to the surface is exactly min over face planes of the plane distance, so the prism gives an
exact reference (tolerance 1e-12 m relative: float64 round-off); the round cylinder it approximates
differs from it by at most the facet sagitta R·(1 − cos(π/n)), the tolerance against R − ρ.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from warp_rods.vessels import Lumen, load_lumen

R, L, NT, NZ = 2.0e-3, 20.0e-3, 24, 20  # tube radius / length [m], facets around / rings along


def tube(radius=R, length=L, nt=NT, nz=NZ, z_of_end=None):
    """Open tube: vertices (rings of nt on radius `radius`, z in 0..length), faces with normals OUT."""
    t = np.linspace(0.0, 2 * np.pi, nt, endpoint=False)
    z = np.linspace(0.0, length, nz + 1)
    v = np.array([[radius * math.cos(a), radius * math.sin(a), zz] for zz in z for a in t])
    if z_of_end is not None:
        v[-nt:, 2] = length + z_of_end(t)
    f = []
    for j in range(nz):
        for i in range(nt):
            a, b = j * nt + i, j * nt + (i + 1) % nt
            f += [[a, b, b + nt], [a, b + nt, a + nt]]
    return v, np.array(f, dtype=np.int64)


def capped_tube(**kw):
    """Closed tube (flat fan caps at both ends), normals out; returns (v, f, is_cap)."""
    v, f = tube(**kw)
    nt = kw.get("nt", NT)
    n = len(v)
    v = np.vstack([v, [[0, 0, 0]], [[0, 0, kw.get("length", L)]]])
    i = np.arange(nt)
    c0 = np.stack([np.full(nt, n), (i + 1) % nt, i], 1)
    top = n - nt + i
    c1 = np.stack([np.full(nt, n + 1), top, n - nt + (i + 1) % nt], 1)
    f2 = np.vstack([f, c0, c1])
    return v, f2, np.r_[np.zeros(len(f), bool), np.ones(2 * nt, bool)]


def prism_distance(p, radius=R, length=L, nt=NT):
    """Exact distance from interior points to the closed n-gon prism (min over its face planes)."""
    apothem = radius * math.cos(math.pi / nt)
    mids = (np.arange(nt) + 0.5) * 2 * math.pi / nt
    dirs = np.stack([np.cos(mids), np.sin(mids)], 1)
    side = apothem - p[:, :2] @ dirs.T
    return np.minimum(side.min(1), np.minimum(p[:, 2], length - p[:, 2]))


def random_inside(n, rng, margin=0.0):
    rho = (R * math.cos(math.pi / NT) - margin) * np.sqrt(rng.random(n))
    phi = rng.random(n) * 2 * math.pi
    z = margin + (L - 2 * margin) * rng.random(n)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], 1)


def test_closed_prism_clearance_matches_exact_distance():
    v, f, _ = capped_tube()
    lumen = Lumen.from_arrays(v, f)  # no cap flags: the end discs are walls
    assert not lumen.normals_flipped and lumen.openings == []
    p = random_inside(2000, np.random.default_rng(1))
    q = lumen.query(p)
    assert q.inside.all()
    np.testing.assert_allclose(q.clearance, prism_distance(p), rtol=0, atol=1e-12 * L)
    # closest point is on the wall at the reported distance, the normal is a unit vector towards it
    np.testing.assert_allclose(np.linalg.norm(q.closest - p, axis=1), q.clearance, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q.normal, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(q.closest, p + q.normal * q.clearance[:, None], atol=1e-15)
    # the round cylinder it approximates: within the facet sagitta (points away from the end discs)
    mid = (p[:, 2] > R) & (p[:, 2] < L - R)
    sag = R * (1 - math.cos(math.pi / NT))
    err = q.clearance[mid] - (R - np.linalg.norm(p[mid, :2], axis=1))
    assert np.all(err <= 1e-15) and np.all(err >= -sag - 1e-15)


def test_outside_points_have_negative_clearance_and_outward_normal():
    v, f, _ = capped_tube()
    lumen = Lumen.from_arrays(v, f)
    rng = np.random.default_rng(2)
    phi = rng.random(500) * 2 * math.pi
    rho = R + 1e-4 + 3e-3 * rng.random(500)  # beyond the circumscribed circle: outside the prism
    z = 1e-3 + (L - 2e-3) * rng.random(500)
    p = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], 1)
    q = lumen.query(p)
    assert not q.inside.any() and (q.clearance < 0).all()
    radial = np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)
    assert (np.einsum("ij,ij->i", q.normal, radial) > 0.9).all()  # out of the lumen, roughly radial
    # outside the side wall, the distance to the prism is at least to its circumscribed cylinder
    assert np.all(-q.clearance >= rho - R - 1e-15)
    assert np.all(-q.clearance <= rho - R * math.cos(math.pi / NT) + 1e-15)


def torus(major=10e-3, minor=2e-3, nu=96, nv=24):
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    w = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    uu, ww = np.meshgrid(u, w, indexing="ij")
    rr = major + minor * np.cos(ww)
    v = np.stack([rr * np.cos(uu), rr * np.sin(uu), minor * np.sin(ww)], -1).reshape(-1, 3)
    f = []
    for i in range(nu):
        for j in range(nv):
            a, b = i * nv + j, i * nv + (j + 1) % nv
            c, d = ((i + 1) % nu) * nv + j, ((i + 1) % nu) * nv + (j + 1) % nv
            f += [[a, c, d], [a, d, b]]
    return v, np.array(f)


def test_torus_side_and_distance_within_faceting():
    major, minor, nu, nv = 10e-3, 2e-3, 96, 24
    v, f = torus(major, minor, nu, nv)
    lumen = Lumen.from_arrays(v[:, [1, 0, 2]], f)  # swapping x, y mirrors: faces now point inward
    assert lumen.normals_flipped and lumen.volume > 0
    rng = np.random.default_rng(3)
    p = rng.uniform([-14e-3, -14e-3, -3e-3], [14e-3, 14e-3, 3e-3], (4000, 3))
    exact = minor - np.hypot(np.hypot(p[:, 0], p[:, 1]) - major, p[:, 2])  # > 0 inside the round torus
    q = lumen.query(p)
    # faceting: the polyhedron lies between the round torus and one shrunk by the two sagittas
    tol = minor * (1 - math.cos(math.pi / nv)) + (major + minor) * (1 - math.cos(math.pi / nu))
    sure = np.abs(exact) > tol
    assert sure.sum() > 2000
    np.testing.assert_array_equal(q.inside[sure], exact[sure] > 0)
    assert np.all(np.abs(q.clearance - exact) <= tol + 1e-12)


def _write(tmp_path, v, f, name="tube.stl", flip=False):
    path = tmp_path / name
    trimesh.Trimesh(v, f[:, ::-1] if flip else f, process=False).export(path)
    return path


def test_open_flipped_tube_from_stl_in_mm(tmp_path):
    v, f = tube()
    path = _write(tmp_path, v * 1e3, f, flip=True)  # millimetres, normals into the lumen
    lumen = load_lumen(path, units="mm")
    assert lumen.normals_flipped
    assert len(lumen.openings) == 2
    ops = sorted(lumen.openings, key=lambda o: o.center[2])
    # loop vertices lie on the circle of radius R in the planes z = 0 and z = L (STL float32: 1e-7 rel.)
    np.testing.assert_allclose(ops[0].center, [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(ops[1].center, [0, 0, L], atol=1e-9)
    for o in ops:
        np.testing.assert_allclose(o.radius, R, rtol=1e-6)
        assert len(o.loop) == NT
        np.testing.assert_allclose(np.linalg.norm(lumen.vertices[o.loop] - o.center, axis=1), R, rtol=1e-6)
    np.testing.assert_allclose(ops[0].normal, [0, 0, 1], atol=1e-9)  # inward: into the tube
    np.testing.assert_allclose(ops[1].normal, [0, 0, -1], atol=1e-9)
    # capped and closed: every edge used by exactly two faces, consistently wound, outward
    tm = trimesh.Trimesh(lumen.vertices, lumen.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    assert lumen.cap_faces.sum() == 2 * NT
    poly_area = 0.5 * NT * R ** 2 * math.sin(2 * math.pi / NT)
    np.testing.assert_allclose(lumen.volume, poly_area * L, rtol=1e-5)
    np.testing.assert_allclose(lumen.diameter_estimate, 4 * poly_area / (NT * 2 * R * math.sin(math.pi / NT)),
                               rtol=1e-5)
    # a point 0.2 mm from a cap and 1 mm from the side wall: the wall's clearance, not the cap's
    rho, phi = R * math.cos(math.pi / NT) - 1e-3, math.pi / NT  # towards a facet's middle
    p = np.array([[rho * math.cos(phi), rho * math.sin(phi), 0.2e-3], [0.0, 0.0, L - 0.1e-3]])
    q = lumen.query(p)
    assert q.inside.all() and not lumen.cap_faces[q.face].any()
    np.testing.assert_allclose(q.clearance, [1e-3, R * math.cos(math.pi / NT)], rtol=1e-6)
    # just beyond the open end: outside (the cap closes the inside/outside test)
    assert not lumen.query([[0, 0, L + 0.1e-3]]).inside[0]


def test_ply_and_obj_with_outward_normals(tmp_path):
    v, f = tube()
    for ext in ("ply", "obj"):
        lumen = load_lumen(_write(tmp_path, v, f, name=f"t.{ext}"), units="m")
        assert not lumen.normals_flipped and len(lumen.openings) == 2 and lumen.volume > 0


def test_flagged_caps_become_openings():
    v, f, cap = capped_tube()
    lumen = Lumen.from_arrays(v * 1e3, f[:, ::-1], units="mm", cap_faces=cap)
    assert lumen.normals_flipped and len(lumen.openings) == 2
    np.testing.assert_array_equal(lumen.cap_faces, cap)
    for o in lumen.openings:
        inward = np.array([0, 0, 1.0]) if o.center[2] < L / 2 else np.array([0, 0, -1.0])
        np.testing.assert_allclose(o.normal, inward, atol=1e-12)
        np.testing.assert_allclose(o.radius, R, rtol=1e-12)
    # one end capped and flagged, the other open: both are openings (flagged patches listed first)
    keep = np.r_[np.ones(len(f) - NT, bool), np.zeros(NT, bool)]
    half = Lumen.from_arrays(v, f[keep], cap_faces=cap[keep])
    assert [round(o.center[2] / L) for o in half.openings] == [0, 1] and half.cap_faces.sum() == 2 * NT
    np.testing.assert_allclose(half.volume, lumen.volume, rtol=1e-12)
    # a sheath on a flagged-cap opening (the phantom's case) replaces that cap
    ext = lumen.extend_opening(0, 5e-3)
    assert ext.cap_faces.sum() == 2 * NT and len(ext.openings) == 2
    o0 = lumen.openings[0]
    np.testing.assert_allclose(ext.openings[0].center, o0.center - 5e-3 * o0.normal, atol=1e-15)
    np.testing.assert_allclose(ext.volume, lumen.volume * (L + 5e-3) / L, rtol=1e-12)


def test_extend_opening_adds_a_capped_sheath():
    v, f = tube()
    lumen = Lumen.from_arrays(v, f)
    k = int(np.argmin([o.center[2] for o in lumen.openings]))  # the z = 0 end, inward normal +z
    ext = lumen.extend_opening(k, 10e-3)
    assert len(ext.openings) == 2
    np.testing.assert_allclose(ext.openings[k].center, [0, 0, -10e-3], atol=1e-15)
    np.testing.assert_allclose(ext.openings[k].normal, [0, 0, 1], atol=1e-12)
    other = 1 - k
    np.testing.assert_allclose(ext.openings[other].center, lumen.openings[other].center, atol=0)
    np.testing.assert_allclose(ext.vertices[ext.openings[other].loop], lumen.vertices[lumen.openings[other].loop])
    poly_area = 0.5 * NT * R ** 2 * math.sin(2 * math.pi / NT)
    np.testing.assert_allclose(ext.volume, poly_area * 30e-3, rtol=1e-12)
    tm = trimesh.Trimesh(ext.vertices, ext.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent
    q = ext.query([[0, 0, -5e-3], [0, 0, -10.5e-3]])
    np.testing.assert_allclose(q.clearance[0], R * math.cos(math.pi / NT), rtol=1e-12)
    assert q.inside[0] and not q.inside[1]
    with pytest.raises(ValueError, match="length"):
        lumen.extend_opening(k, -1.0)
    with pytest.raises(ValueError, match="index"):
        lumen.extend_opening(5, 1e-3)


# ----------------------------------------------------------------------------------------- refusals
def _two_bodies():
    v, f = tube()
    return np.vstack([v, v + [10e-3, 0, 0]]), np.vstack([f, f + len(v)])


def _nan():
    v, f = tube()
    v = v.copy()
    v[5, 1] = np.nan
    return v, f


def _zero_area():
    v, f = tube()
    v = np.vstack([v, 0.5 * (v[0] + v[1])])
    return v, np.vstack([f, [[0, 1, len(v) - 1]]])


def _duplicate():
    v, f = tube()
    return v, np.vstack([f, f[7:8, ::-1]])


def _non_manifold():
    v, f = tube()
    v = np.vstack([v, [[0.0, 0.0, 5e-3]]])
    return v, np.vstack([f, [[f[100, 0], f[100, 1], len(v) - 1]]])  # a fin on an existing edge


def _touching_bodies():
    v, f = tube()
    return np.vstack([v, 2 * v[0] - v]), np.vstack([f, f + len(v)])  # tangent at vertex 0 only


def _saddle_hole():
    return tube(z_of_end=lambda t: 0.3 * R * np.sin(2 * t))  # end loop off its plane by 0.3 R


def test_saddle_hole_is_a_non_planar_outlet():
    """A tube end off its plane by 0.3 R (was refused as "a hole in the wall") is now an opening flagged
    planar=False with its deviation (0.3 R within the 24-gon's sampling of sin 2t: >= 0.29), fan-capped so
    the surface is closed (volume of the straight tube to 5 %: the saddle's lobes cancel). Catches the
    refusal coming back, or the flag/deviation being lost."""
    v, f = _saddle_hole()
    lumen = Lumen.from_arrays(v, f, name="saddle")
    flat = [o for o in lumen.openings if o.planar]
    bent = [o for o in lumen.openings if not o.planar]
    assert len(flat) == 1 and len(bent) == 1
    assert 0.29 <= bent[0].deviation <= 0.31 * R / bent[0].radius + 1e-9
    assert lumen.volume == pytest.approx(math.pi * R**2 * L, rel=0.05)


def _touching_holes():
    v, f = tube()
    j, i = 5, 3  # remove two triangles that share one vertex only: a bow-tie hole
    t0, t1 = 2 * (j * NT + i), 2 * ((j + 1) * NT + i + 1)
    assert len(set(f[t0]) & set(f[t1])) == 1
    return v, np.delete(f, [t0, t1], axis=0)


def _crossing_holes():
    """A short tube (1 mm) cut by two planes z = x and z = 1 mm − x that meet inside it: the end caps cross."""
    v, f = tube(length=1e-3, nz=1)
    v = v.copy()
    t = np.arange(NT) * 2 * np.pi / NT + np.pi / NT  # top ring turned by half a facet (spokes not aligned)
    v[NT:, 0], v[NT:, 1] = R * np.cos(t), R * np.sin(t)
    v[:NT, 2] = v[:NT, 0]
    v[NT:, 2] = 1e-3 - v[NT:, 0]
    return v, f


def _mobius():
    n = 40
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    v = []
    for a in t:
        for s in (-1.0, 1.0):
            rr = 10e-3 + s * 2e-3 * math.cos(a / 2)
            v.append([rr * math.cos(a), rr * math.sin(a), s * 2e-3 * math.sin(a / 2)])
    v = np.array(v)
    f = []
    for k in range(n):
        a, b = 2 * k, 2 * k + 1
        c, d = (2 * (k + 1), 2 * (k + 1) + 1) if k < n - 1 else (1, 0)  # half twist closes it
        f += [[a, b, d], [a, d, c]]
    return v, np.array(f)


BAD = [
    ("two bodies", _two_bodies, "2 disjoint bodies"),
    ("nan", _nan, "NaN"),
    ("zero area", _zero_area, "zero-area"),
    ("non-manifold", _non_manifold, "non-manifold"),
    ("duplicate", _duplicate, "more than once"),
    ("touching at a vertex", _touching_bodies, "non-manifold vertex"),
    ("touching holes", _touching_holes, "self-intersecting hole"),
    ("crossing holes", _crossing_holes, "cross each other"),
    ("mobius", _mobius, "not orientable"),
]


@pytest.mark.parametrize("make,msg", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_mesh_refused_from_file_and_arrays(tmp_path, make, msg):
    v, f = make()
    with pytest.raises(ValueError, match=msg) as e:
        Lumen.from_arrays(v, f, name="bad")
    assert "'bad'" in str(e.value)
    if np.isfinite(v).all():  # STL cannot carry the NaN case through trimesh reliably: arrays only
        path = _write(tmp_path, v * 1e3, f, name="bad.stl")
        with pytest.raises(ValueError, match=msg) as e:
            load_lumen(path, units="mm")
        assert "bad.stl" in str(e.value)


def test_bad_files_and_units(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_lumen(tmp_path / "missing.stl", units="mm")
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01garbage" * 3)
    with pytest.raises(ValueError, match="junk.stl"):
        load_lumen(junk, units="mm")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(ValueError, match="empty.obj"):
        load_lumen(empty, units="mm")
    v, f = tube()
    good_mm = _write(tmp_path, v * 1e3, f, name="mm.stl")
    with pytest.raises(ValueError, match="units is required"):
        load_lumen(good_mm)
    with pytest.raises(ValueError, match="units must be 'mm', 'cm' or 'm'.*'km'"):
        load_lumen(good_mm, units="km")
    with pytest.raises(ValueError, match=r"mm\.stl.*units='m'.*looks like mm read as m: pass units='mm'"):
        load_lumen(good_mm, units="m")
    good_m = _write(tmp_path, v, f, name="m.stl")
    with pytest.raises(ValueError, match="looks like m read as mm: pass units='m'"):
        load_lumen(good_m, units="mm")
    tiny = _write(tmp_path, v * 1e-6, f, name="tiny.stl")
    with pytest.raises(ValueError, match="implausible scale for units='m'"):
        load_lumen(tiny, units="m")
    with pytest.raises(ValueError, match="points"):
        load_lumen(good_mm, units="mm").query([[np.nan, 0, 0]])


def test_oblique_opening_and_scrambled_orientation():
    """A tube cut obliquely at its far end (plane z = L + 0.3 x), with a random half of its triangles
    reversed: orientation is made consistent and outward, the oblique loop's inward normal is the
    plane's normal (−0.3, 0, 1)/|·| reversed."""
    v, f = tube(z_of_end=lambda t: 0.3 * R * np.cos(t))
    rng = np.random.default_rng(4)
    rev = rng.random(len(f)) < 0.5
    f = np.where(rev[:, None], f[:, ::-1], f)
    lumen = Lumen.from_arrays(v, f)
    assert lumen.volume > 0
    tm = trimesh.Trimesh(lumen.vertices, lumen.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent
    top = max(lumen.openings, key=lambda o: o.center[2])
    expect = -np.array([-0.3, 0.0, 1.0]) / math.hypot(0.3, 1.0)
    np.testing.assert_allclose(top.normal, expect, atol=1e-12)
    np.testing.assert_allclose(top.center, [0, 0, L], atol=1e-15)


def test_coarse_open_bifurcation_from_manifold_union(tmp_path):
    """A coarse Y (edges ~3 mm, like a segmented vessel): three cylinders unioned by manifold3d, their
    end discs removed, normals reversed, written to STL in mm. The loader finds the three openings at
    the cylinders' ends (centre, radius = the polygon's circumradius, inward normal = −axis), and the
    capped volume equals the union's (a fan on a planar convex loop covers the same polygon)."""
    m3 = pytest.importorskip("manifold3d")
    ang = math.radians(35.0)
    specs = [  # (radius, length, rotation about y [deg], far-end axis direction)
        (6.0, 60.0, None, np.array([0.0, 0.0, -1.0])),
        (4.0, 50.0, 35.0, np.array([math.sin(ang), 0.0, math.cos(ang)])),
        (4.0, 50.0, -35.0, np.array([-math.sin(ang), 0.0, math.cos(ang)])),
    ]
    u = m3.Manifold.cylinder(60.0, 6.0, 6.0, 12).translate((0, 0, -60))
    for r, h, rot, _ in specs[1:]:
        u = u + m3.Manifold.cylinder(h, r, r, 12).rotate((0, rot, 0))
    mesh = u.to_mesh()
    v = np.asarray(mesh.vert_properties)[:, :3].astype(np.float64)
    f = np.asarray(mesh.tri_verts).astype(np.int64)
    ends = [(r, h * axis, axis) for r, h, _, axis in specs]
    on_end = np.zeros(len(f), bool)
    for _, c, axis in ends:
        on_end |= (np.abs((v[f] - c) @ axis) < 1e-4).all(axis=1)
    assert on_end.sum() == 3 * 10  # a 12-gon disc is 10 triangles
    path = _write(tmp_path, v, f[~on_end], name="y.stl", flip=True)
    lumen = load_lumen(path, units="mm")
    assert lumen.normals_flipped and len(lumen.openings) == 3
    np.testing.assert_allclose(lumen.volume, u.volume() * 1e-9, rtol=1e-6)  # STL float32 coordinates
    for r, c, axis in ends:
        o = min(lumen.openings, key=lambda o: np.linalg.norm(o.center - c * 1e-3))
        np.testing.assert_allclose(o.center, c * 1e-3, atol=1e-8)
        np.testing.assert_allclose(o.radius, r * 1e-3, rtol=1e-6)
        np.testing.assert_allclose(o.normal, -axis, atol=1e-6)
        # a sheath on it: the query inside it is at the polygon's apothem from the wall
        ext = lumen.extend_opening(o.index, 20e-3)
        q = ext.query([(c + 10.0 * axis) * 1e-3])
        assert q.inside[0]
        np.testing.assert_allclose(q.clearance[0], r * 1e-3 * math.cos(math.pi / 12), rtol=1e-6)

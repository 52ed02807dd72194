"""The wall barrier of one sample measures its distance, not the mesh
(:mod:`warp_rods.terms.contact_barrier`): the inclusion–exclusion sum over faces, edges and
vertices against the barrier of the distance on a finely triangulated floor (sitting and sliding),
a tube refined from 32 to 256 sides, ipc-toolkit's improved max approximator as an oracle, and the
gradient / PSD-projected Hessian against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from _contact_meshes import floor, tube
from warp_rods._types import f64, mat33, vec3
from warp_rods.terms.contact_barrier import wall_barrier
from warp_rods.vessels._query import WallMesh, mesh_adjacency, wall_mesh

R_ROD = 0.4e-3
DHAT = 0.1 * R_ROD
KAPPA = 1.0


@wp.kernel
def _eval(w: WallMesh, pts: wp.array(dtype=vec3), r: f64, gh: f64, kappa: f64, e: wp.array(dtype=f64),
          g: wp.array(dtype=vec3), h: wp.array(dtype=mat33), bad: wp.array(dtype=wp.int32)):
    i = wp.tid()
    invalid, b, gb, hb, dmin = wall_barrier(w, pts[i], r, gh, kappa)
    e[i] = b
    g[i] = gb
    h[i] = hb
    bad[i] = invalid


def evaluate(w, pts, r=R_ROD, gh=DHAT, kappa=KAPPA):
    """(B, ∂B/∂p, PSD Hessian, invalid) of samples at ``pts`` (M, 3) [m]."""
    m = len(pts)
    e, g = wp.zeros(m, dtype=f64), wp.zeros(m, dtype=vec3)
    h, bad = wp.zeros(m, dtype=mat33), wp.zeros(m, dtype=wp.int32)
    wp.launch(_eval, dim=m, inputs=[w, wp.array(np.asarray(pts, float), dtype=vec3), f64(r), f64(gh), f64(kappa),
                                    e, g, h, bad])
    return e.numpy().copy(), g.numpy().copy(), h.numpy().copy(), bad.numpy().copy()


def b_closed(gap, gh=DHAT, kappa=KAPPA):
    """Closed-form barrier b(g) = −κ (g − ĝ)² ln(g/ĝ), b' and b''."""
    g = np.asarray(gap, float)
    lg, dg = np.log(g / gh), g - gh
    return (-kappa * dg * dg * lg, -kappa * (2 * dg * lg + dg * dg / g),
            -kappa * (2 * lg + 4 * dg / g - dg * dg / (g * g)))


@pytest.fixture(scope="module")
def grid_floor():
    """The floor z = 0 of a 10 mm square in 64 × 64 cells, diagonals alternating (vertex valences
    4 and 8, rim valences 2–5), normals −z (the lumen is above)."""
    f = floor(0.0, 0.01, 0.0, 0.01, 64, 64)
    w, bvh, adj = wall_mesh(f.vertices, f.faces, "cpu")
    return f, w, bvh


def test_flat_floor_barrier_is_the_barrier_of_the_distance(grid_floor):
    """On a flat patch the sum is exact (module docstring): B(p) = b(d(p, mesh) − r) to 1e-12
    relative (float64 round-off of the ≤ 17 terms that cancel around a vertex: ~1e-15) at random
    points, exactly over vertices, over edge midpoints, and beyond the open rim (where the rim's
    own weights make it exact: ipc-toolkit's interior weights give 2 b(d) over a rim vertex). The
    old face sum was 2–8 b(d) over a vertex: any per-mesh counting fails by O(1)."""
    f, w, _ = grid_floor
    rng = np.random.default_rng(3)
    h = 0.01 / 64
    xy = [rng.uniform(0.0005, 0.0095, (300, 2)),
          h * rng.integers(4, 60, (60, 2)).astype(float),  # vertices
          h * (rng.integers(4, 60, (60, 2)) + np.array([0.5, 0.0])),  # axis-parallel edge midpoints
          h * (rng.integers(4, 60, (60, 2)) + 0.5),  # diagonal midpoints / cell centres
          np.array([[-2e-5, 0.005], [0.01 + 1e-5, 0.003], [0.004, -3e-5], [-1e-5, -1e-5], [0.01 + 1e-5, 0.01 + 2e-5],
                    [0.0, 0.005], [0.0, 0.0]])]  # beyond the rim, on it, at a corner
    xy = np.concatenate(xy)
    z = R_ROD + DHAT * rng.uniform(0.02, 0.98, len(xy))
    p = np.column_stack([xy, z])
    outside = np.clip(xy, 0.0, 0.01) - xy
    d = np.sqrt(z**2 + np.sum(outside**2, axis=1))
    e, g, hess, bad = evaluate(w, p)
    b0, b1, b2 = b_closed(d - R_ROD)
    np.testing.assert_array_equal(bad, 0)
    np.testing.assert_allclose(e, b0, rtol=1e-12, atol=0)
    on = np.all(outside == 0.0, axis=1)
    # over the patch: force along the normal only, Hessian b'' n nᵀ (the curvature terms cancel)
    np.testing.assert_allclose(g[on, 2], b1[on], rtol=1e-12)
    assert np.max(np.abs(g[on, :2])) <= 1e-9 * np.min(np.abs(b1[on]))
    np.testing.assert_allclose(hess[on, 2, 2], b2[on], rtol=1e-9)
    assert np.max(np.abs(hess[on][:, :2, :])) <= 1e-9 * np.min(b2[on])


def test_sample_sliding_across_a_fine_floor_feels_no_tangential_force(grid_floor):
    """A sample slid across 20 cells of the 64 × 64 floor at a fixed height, along an axis, along
    the diagonals and at an oblique angle (crossing vertices, edges and faces): the tangential force
    is < 1e-9 of the normal force and the normal force constant to 1e-12. The old face sum gave a
    periodic axial force of 6–7 % of the normal force (the size of the friction coefficient): a
    sliding rod would have stuck in a mesh-made washboard."""
    f, w, _ = grid_floor
    t = np.linspace(0.0, 20 * 0.01 / 64, 2001)
    z = R_ROD + 0.5 * DHAT
    start = np.array([0.003, 0.003])
    for ang in (0.0, np.pi / 4, -np.pi / 4, 0.3):
        xy = start + t[:, None] * np.array([np.cos(ang), np.sin(ang)])
        p = np.column_stack([xy, np.full(len(t), z)])
        e, g, _, bad = evaluate(w, p)
        assert not bad.any()
        normal = -g[:, 2]
        assert np.max(np.linalg.norm(g[:, :2], axis=1)) < 1e-9 * np.min(normal)
        np.testing.assert_allclose(normal, -b_closed(z - R_ROD)[1], rtol=1e-12)


def test_tube_normal_force_does_not_depend_on_its_refinement():
    """A sample at a fixed gap g = ĝ/2 to the mesh of a 2 mm tube (r = 0.4 mm), swept over one face
    period (64 angles × 5 axial positions): the mean normal force (per unit sample length) changes by
    ≤ 2 % from 32 to 256 sides (the old face sum: 1.2–5.8× the barrier, growing with refinement).
    What remains is geometry: at a concave crease of turning angle θ = 2π/n the sample lies in the
    normal prisms of both faces and feels b(d₀) + b(d₁) − b(d_e) (d_e − d₀ = d₀(1 − cos(θ/2))), an
    over-count ∝ θ²: measured mean +1.6 %, +0.50 %, +0.13 %, +0.033 % and peak (at the crease)
    +20 %, +5.5 %, +1.4 %, +0.36 % at 32, 64, 128, 256 sides; asserted: the mean within 2 % of
    b'(g) at 32 sides, within 0.1 % at 256, and the excess falling by ≥ 3× per doubling (θ²: 4×)."""
    big_r, gap = 2e-3, 0.5 * DHAT
    d = R_ROD + gap
    b1 = b_closed(gap)[1]
    excess = []
    for n in (32, 64, 128, 256):
        t = tube(big_r, -0.01, 0.01, sections=n, rings=max(4, int(0.02 / (2 * np.pi * big_r / n))))
        w, bvh, _ = wall_mesh(t.vertices, t.faces[~t.cap_faces], "cpu")
        phi = (np.arange(64) + 0.5) / 64 * 2 * np.pi / n  # vertices at 2πj/n: one face period
        rho = (big_r * np.cos(np.pi / n) - d) / np.cos(phi - np.pi / n)  # distance d to the nearest face plane
        p = np.array([[x, rr * np.cos(a), rr * np.sin(a)] for x in np.linspace(-2e-3, 2e-3, 5)
                      for rr, a in zip(rho, phi)])
        e, g, _, bad = evaluate(w, p)
        assert not bad.any()
        radial = p * np.array([0.0, 1.0, 1.0])
        radial /= np.linalg.norm(radial, axis=1, keepdims=True)
        assert np.all(np.einsum("ij,ij->i", g, radial) > 0.0)  # the wall pushes the sample towards the axis
        fn = np.linalg.norm(g, axis=1) / -b1
        excess.append(fn.mean() - 1.0)
        # the energy is never below the distance's own barrier (the crease terms b(d₁) − b(d_e) ≥ 0),
        # the force magnitude at most 1e-4 below it (where the crease terms' gradients tilt it)
        assert e.min() >= b_closed(gap)[0] * (1.0 - 1e-12)
        assert fn.min() > 1.0 - 1e-3
    print("mean normal-force excess over b'(g) at 32/64/128/256 sides:", np.round(excess, 5))
    assert abs((1 + excess[0]) / (1 + excess[-1]) - 1.0) <= 0.02
    assert abs(excess[-1]) <= 1e-3
    assert all(excess[k + 1] <= excess[k] / 3.0 for k in range(3))


def test_inclusion_exclusion_matches_ipctk_improved_max_approximator():
    """Oracle: ipc-toolkit 1.6.1 (``NormalCollisions``, ``IMPROVED_MAX_APPROX``, no area weighting)
    with this module's barrier plugged in (ipctk passes d² and ĝ²) on a closed icosphere
    (radius 2 mm, 1280 faces: no rim, where the two differ by design): points near the wall inside
    (concave side, prisms overlap) and outside (convex side, closest points collapse onto edges and
    vertices). Same barrier, same pairs and weights: equal to 1e-12 relative (round-off); a wrong
    edge or vertex weight changes B by O(b)."""
    ipctk = pytest.importorskip("ipctk")
    import trimesh

    class Barrier(ipctk.Barrier):
        def __init__(self):
            super().__init__()

        def __call__(self, x, xh):
            dd = np.sqrt(x)
            return 0.0 if dd >= DHAT else float(b_closed(dd)[0])

        def first_derivative(self, x, xh):
            return 0.0

        def second_derivative(self, x, xh):
            return 0.0

        def units(self, xh):
            return 1.0

    m = trimesh.creation.icosphere(subdivisions=3, radius=2e-3)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    w, bvh, _ = wall_mesh(v, f, "cpu")
    rng = np.random.default_rng(5)
    dirs = rng.normal(size=(40, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    radii = 2e-3 + np.where(np.arange(40) % 2 == 0, -1.0, 1.0) * DHAT * rng.uniform(0.05, 0.9, 40)
    p = dirs * radii[:, None]
    e, _, _, _ = evaluate(w, p, r=0.0)
    barrier = Barrier()
    edges = ipctk.edges(f)
    ref = []
    for q in p:
        vall = np.vstack([v, q])
        mesh = ipctk.CollisionMesh(vall, edges, f)
        c = ipctk.NormalCollisions()
        c.collision_set_type = ipctk.NormalCollisions.IMPROVED_MAX_APPROX
        c.build(mesh, vall, DHAT)
        ref.append(ipctk.BarrierPotential(barrier, DHAT, 1.0, False)(c, mesh, vall))
    ref = np.array(ref)
    assert np.all(ref > 0.0)
    np.testing.assert_allclose(e, ref, rtol=1e-12, atol=0)
    # the weights themselves: an interior edge −1, an interior vertex 1 − n_e + n_f = 1
    adj = mesh_adjacency(v, f)
    assert set(np.unique(adj["edge_coef"])) == {-1.0, 0.0}
    assert set(np.unique(adj["vertex_coef"])) == {0.0, 1.0}


def _fd(w, p, r, step=1e-10):
    """Central differences of B (gradient) and of ∂B/∂p (Hessian) at p."""
    gfd, hfd = np.zeros(3), np.zeros((3, 3))
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = step
        ep, gp, _, _ = evaluate(w, [p + dp], r)
        em, gm, _, _ = evaluate(w, [p - dp], r)
        gfd[k] = (ep[0] - em[0]) / (2 * step)
        hfd[:, k] = (gp[0] - gm[0]) / (2 * step)
    return gfd, 0.5 * (hfd + hfd.T)


def _psd(a):
    lam, vec = np.linalg.eigh(a)
    return (vec * np.maximum(lam, 0.0)) @ vec.T


def test_gradient_and_projected_hessian_against_finite_differences():
    """At points near a concave crease of a 32-sided tube (prisms overlap: faces and edge terms of
    different distances) and near convex edges and vertices of an icosphere seen from outside
    (negative curvature terms): ∂B/∂p equals central differences of B (0.1 nm step; truncation
    ~(h/g)² ≈ 1e-10, round-off ~1e-16 B/h: 1e-6 of |∂B/∂p|) and the Hessian is the PSD projection
    of central differences of ∂B/∂p (1e-5 of its largest entry); the Hessian is PSD (eigenvalues
    ≥ −1e-12 of its norm) at 500 random points. A missing curvature term, a wrong sign of an edge
    or vertex term, or a projection that keeps a negative eigenvalue fails this."""
    import trimesh

    t = tube(2e-3, -0.01, 0.01, sections=32, rings=32)
    tw, tb, _ = wall_mesh(t.vertices, t.faces[~t.cap_faces], "cpu")
    m = trimesh.creation.icosphere(subdivisions=2, radius=2e-3)
    sv = np.asarray(m.vertices)
    sw, sb, _ = wall_mesh(sv, np.asarray(m.faces)[:, ::-1], "cpu")  # an obstacle: normals into the sphere
    rng = np.random.default_rng(11)
    d = R_ROD + 0.5 * DHAT
    a = 2 * np.pi / 32 * rng.uniform(0.85, 1.15, 6)  # around the crease at the vertex angle 2π/32
    rho = 2e-3 * np.cos(np.pi / 32) - d
    pts_tube = np.column_stack([rng.uniform(-1e-3, 1e-3, 6), rho * np.cos(a), rho * np.sin(a)])
    # 3 points off vertices, 3 off edge midpoints, at distance ≈ d from the feature (10 µm jitter)
    feat = np.vstack([sv[rng.integers(0, len(sv), 3)], sv[m.edges_unique[rng.integers(0, len(m.edges_unique), 3)]].mean(axis=1)])
    out = feat / np.linalg.norm(feat, axis=1, keepdims=True)
    pts_sphere = feat + d * out + 1e-5 * rng.normal(size=(6, 3))
    checked_negative = 0
    for w, pts in ((tw, pts_tube), (sw, pts_sphere)):
        e, g, h, bad = evaluate(w, pts)
        for k, q in enumerate(pts):
            gfd, hfd = _fd(w, q, R_ROD)
            assert np.linalg.norm(g[k]) > 0.0 and bad[k] == 0
            np.testing.assert_allclose(g[k], gfd, rtol=0, atol=1e-6 * np.linalg.norm(g[k]))
            np.testing.assert_allclose(h[k], _psd(hfd), rtol=0, atol=1e-5 * np.max(np.abs(hfd)))
            checked_negative += int(np.min(np.linalg.eigvalsh(hfd)) < -1e-3 * np.max(np.abs(hfd)))
    assert checked_negative >= 3  # the projection was exercised (convex features)
    ang = rng.uniform(0, 2 * np.pi, 250)
    rad = 2e-3 * np.cos(np.pi / 32) - R_ROD - DHAT * rng.uniform(0.05, 1.0, 250)
    _, _, h, _ = evaluate(tw, np.column_stack([rng.uniform(-5e-3, 5e-3, 250), rad * np.cos(ang), rad * np.sin(ang)]))
    u = rng.normal(size=(250, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    _, _, h2, _ = evaluate(sw, u * (2e-3 + R_ROD + DHAT * rng.uniform(0.05, 1.0, 250))[:, None])
    for hh in (h, h2):
        scale = np.max(np.abs(hh), axis=(1, 2)) + 1e-300
        assert np.all(np.linalg.eigvalsh(hh).min(axis=1) >= -1e-12 * scale)

"""Regression tests of the contact term's review (issue 10 follow-up): each one failed before its
fix. Friction reference at the start of the increment, each wall feature counted once, the step
filter's μ update, jumps of node 0 / pinned nodes across a wall, a ray for a sample that does not
move, float32 search margins far from the origin."""

import numpy as np
import pytest
import warp as wp

import warp_rods as wr
from _contact_meshes import MeshLumen, box
from warp_rods.terms import default_terms
from warp_rods.terms.contact import ContactTerm

L, R, N = 0.02, 0.4e-3, 20
# rod along x lying on the floor z = 0 (d1 = z, t = x)
FRAME = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def floor_rod(gap):
    b = wr.RodBuilder()
    b.set_gravity((0.0, 0.0, -9.81))
    b.add_rod(length=L, segments=N, section=wr.CircularSection(R), youngs_modulus=1e6, density=2270.0,
              base_position=(0.0, 0.0, R + gap), base_frame=FRAME, clamped=True)
    return b.finalize("cpu")


def test_base_motion_slides_against_friction():
    """Clamped rod resting on a floor (μ = 1) and its base moved 2 mm sideways in one increment.
    The friction reference is the configuration before the move, so the carry is slip that
    friction resists: the result equals the run with the reference set explicitly to the
    pre-move state (to 1e-9 m: both are the same solve, tolerance 1e-8), the rod bends (its tip
    lags the base by more than 1 mm) and the wall's friction is of the size of μ·weight.
    Before the fix the reference was taken after the carry: the rod slid rigidly 2 mm with a
    friction force of 2e-13 N."""
    dh = 1e-2 * R
    lumen = box([-L, -L, 0.0], [2 * L, L, L])
    tips = []
    for fixed in (False, True):
        model = floor_rod(0.5 * dh)
        control = model.control()
        term = ContactTerm(lumen, friction=1.0, activation_distance=dh)
        solver = wr.SolverImplicit(model, [*default_terms(model, control), term], max_iterations=300)
        state = model.state()
        assert solver.relax(state, control).converged
        x0 = state.x.numpy().copy()
        control.set_base_pose(np.array([0.0, 2e-3, R + 0.5 * dh]), FRAME)
        if fixed:
            control.set_contact_reference(x0)
        result = solver.relax(state, control)
        assert result.converged, result.summary()
        x1 = state.x.numpy().copy()
        tips.append(x1)
        if not fixed:
            _, ff = term.contact_forces(model, state, control)
            weight = float(model.node_mass.numpy().sum()) * 9.81
            assert abs(ff[:, 1].sum()) > 0.3 * weight, ff[:, 1].sum()
            assert x1[-1, 1] - x0[-1, 1] < 1e-3
    np.testing.assert_allclose(tips[0], tips[1], atol=1e-9)


def accept(a, e1, mu0=1e-2):
    """accept_kernel for one damped-Newton (STEP) rod: E0 = 1, g·δ = −1, δᵀDδ = 1, step scale a."""
    from warp_rods._types import f64
    from warp_rods.rod.linalg import MODE_STEP
    from warp_rods.solvers.implicit import INDEFINITE_RESIDUAL, MU_SHRINK, accept_kernel

    def arr(v, dtype=f64):
        return wp.array(np.array([v]), dtype=dtype, device="cpu")

    mu, nu, acc, st = arr(mu0), arr(2.0), arr(0, wp.int32), arr(0, wp.int32)
    wp.launch(accept_kernel, dim=1, device="cpu",
              inputs=[arr(int(MODE_STEP), wp.int32), arr(1.0), arr(1.0), arr(e1), arr(-1.0), arr(1.0),
                      arr(0, wp.int32), arr(a), f64(1e16), f64(1e-12), arr(1.0), f64(INDEFINITE_RESIDUAL),
                      f64(MU_SHRINK), arr(1e-8), arr(1.0), f64(1.0)],
              outputs=[arr(1.0), mu, nu, arr(1.0), acc, st, arr(0, wp.int32), arr(0, wp.int32),
                       arr(0, wp.int32), arr(0, wp.int32)])
    return int(acc.numpy()[0]), float(mu.numpy()[0])


def test_step_cut_to_nothing_is_rejected_and_a_cut_step_is_judged_by_its_gain_ratio():
    """μ after a step the collision check cut to a fraction a (accept_kernel, μ = 1e-2):

    * a = 0: no progress, a rejected step (μ·ν = 2μ). Catches the old bug where the predicted
      decrease was ≤ round-off, ρ was set to 1, the step accepted and μ divided by 3.
    * a = 1e-9 with ρ ≈ 1: accepted and μ shrinks by Nielsen's rule like any good step (MU_SHRINK).
      Catches both earlier rules: μ kept on every cut (a rod pressed onto a wall with the
      mass-like metric and μ0 = 100 crawled at cuts of ~0.3 %) and μ ← μ/a on every cut (μ
      ratcheted up ~20× per cut step: the 10 mm increment onto a thin plate stalled at 300
      iterations).
    * a = 0.1 with ρ = 0.1 (≤ TRUST_SHRINK_RHO: the model poor even on the part taken): the
      trust-region shrink μ/a = 10μ, where an uncut step of that ρ gets Nielsen's 1 − (2ρ − 1)³.
    * an uncut step with ρ ≈ 1 shrinks μ by the largest factor (MU_SHRINK: 1/10)."""
    from warp_rods.solvers.implicit import MU_SHRINK
    from warp_rods.solvers.implicit_kernels import TRUST_SHRINK_RHO

    mu0 = 1e-2
    assert accept(0.0, 1.0) == (0, pytest.approx(2 * mu0, rel=1e-15))
    assert accept(1e-9, 1.0 - 1e-9 * 0.9999) == (1, pytest.approx(mu0 * MU_SHRINK, rel=1e-12))

    def with_rho(a, rho):  # E1 for gain ratio rho at step fraction a (E0 = 1, g·δ = −1, δᵀDδ = 1)
        pred = (a - 0.5 * a * a) + 0.5 * a * a * mu0
        return 1.0 - rho * pred

    assert 0.1 <= TRUST_SHRINK_RHO
    assert accept(0.1, with_rho(0.1, 0.1)) == (1, pytest.approx(mu0 / 0.1, rel=1e-12))
    assert accept(1.0, with_rho(1.0, 0.1)) == (1, pytest.approx(mu0 * (1.0 - (2 * 0.1 - 1.0) ** 3), rel=1e-9))
    assert accept(0.1, with_rho(0.1, 0.9)) == (1, pytest.approx(mu0 * max(MU_SHRINK, 1.0 - 0.8**3), rel=1e-9))
    assert accept(1.0, 0.5) == (1, pytest.approx(mu0 * MU_SHRINK, rel=1e-15))


def test_path_check_of_a_sample_that_does_not_move():
    """contact_path_kernel for samples that do not move (x = x0) with no known safe distance: no
    ray is cast (its direction would be 0/0 = NaN, whose BVH answer is undefined) and the energy
    stays 0. (On the CPU BVH a NaN ray happened to report no hit, so this guards the early return
    rather than reproducing a failure.)"""
    from warp_rods._types import f64, vec3
    from warp_rods.terms.contact_ccd import contact_path_kernel

    from warp_rods.vessels._query import wall_mesh

    lumen = box([-0.01, -0.01, 0.0], [0.01, 0.01, 0.01])
    mesh, bvh, _ = wall_mesh(lumen.vertices, lumen.faces, "cpu")
    x = wp.array(np.array([[0.0, 0.0, 1e-6], [1e-3, 0.0, 2e-6]]), dtype=vec3, device="cpu")
    ints = lambda v: wp.array(np.array(v, dtype=np.int32), dtype=wp.int32, device="cpu")  # noqa: E731
    energy = wp.zeros(1, dtype=f64, device="cpu")
    energy_abs = wp.zeros(1, dtype=f64, device="cpu")
    wp.launch(contact_path_kernel, dim=2, device="cpu",
              inputs=[mesh, x, x, ints([0, 1]), wp.zeros(2, dtype=f64, device="cpu"), ints([0, 0]), ints([0]),
                      wp.full(1, 0.0, dtype=f64, device="cpu"), wp.zeros(2, dtype=f64, device="cpu"), ints([1])],
              outputs=[energy, energy_abs])
    assert energy.numpy()[0] == 0.0 and energy_abs.numpy()[0] == 0.0


def two_channels():
    """Two parallel closed boxes (channels) separated by a 1 mm septum: y ∈ [−3, −0.5] mm and [0.5, 3] mm."""
    a, b = box([-0.005, -0.003, -0.003], [0.03, -0.0005, 0.003]), box([-0.005, 0.0005, -0.003], [0.03, 0.003, 0.003])
    return MeshLumen(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]))


def test_prescribed_node_jumping_across_a_wall_is_an_error():
    """A clamped rod in one channel whose tip node is prescribed in the other channel: the carry is
    skipped (it crosses the septum) and the prescribed tip still jumps across it. Two samples per
    edge (0.5 mm apart: the swept-sphere check needs ≤ 2r). Before the fix the
    first energy saw the carry's path check (the ``_trial_x`` identity) and the relax ended
    DIVERGED at iteration 0 without a word; now a ValueError names the rod, the node and its
    clearance."""
    b = wr.RodBuilder()
    b.add_rod(length=L, segments=N, section=wr.CircularSection(R), youngs_modulus=1e6,
              base_position=(0.0, -0.00175, 0.0), base_frame=FRAME, clamped=True)
    model = b.finalize("cpu")
    control = model.control()
    term = ContactTerm(two_channels(), samples_per_edge=2)
    state = model.state()
    x = state.x.numpy()
    assert np.all(term.sample_clearance(model, state) > 0.0), "the rod must start inside channel A"
    control.set_pinned(0, [N], [x[N] + np.array([0.0, 0.0035, 0.0])])
    solver = wr.SolverImplicit(model, [*default_terms(model, control), term], max_iterations=50)
    with pytest.raises(ValueError, match=rf"rod 0: .*node {N} moved 0.0035 m to clearance [0-9.e-]+ m"):
        solver.relax(state, control)


def test_float32_search_finds_faces_far_from_the_origin():
    """A wall 1.5 m from the origin (CT scanner coordinates): one ulp of float32 there is 1.2e-7 m.
    The wall plane z_w and the point's z are chosen so that float32 rounding moves them apart by
    0.98 ulp (each by 0.49 ulp, in opposite directions): the float64 distance d = 0.44 mm is below
    the search radius max_d = d + 1e-12 m, the float32 distance exceeds it by 1.2e-7 m. The face
    must be found, and its float64 distance returned (to 1e-15 m: float64 round-off at 1.5 m is
    2e-16·1.5). Before the fix the margin was 1e-4·max_d + 1e-9 = 4.5e-8 m < 1.2e-7 m: not found."""
    from warp_rods._types import f64, vec3
    from warp_rods.vessels._query import WallMesh, wall_clearance, wall_mesh

    u = 2.0**-23
    k = round(0.44e-3 / u)
    z_w, z_p = 1.5 + 0.49 * u, 1.5 + k * u + 0.51 * u
    d = z_p - z_w
    assert np.float32(z_p) - np.float32(z_w) > d + 1.1e-7  # the float32 picture is as intended
    verts = np.array([[1.4, 1.4, z_w], [1.7, 1.4, z_w], [1.4, 1.7, z_w]])
    w, bvh, _ = wall_mesh(verts, np.array([[0, 1, 2]]), "cpu")
    out = wp.zeros(2, dtype=f64, device="cpu")

    @wp.kernel
    def query(w: WallMesh, p: vec3, max_d: f64, out: wp.array(dtype=f64)):
        found, dist, q, outside, rim, face, region, k0, k1 = wall_clearance(w, p, max_d)
        out[0] = f64(found)
        out[1] = dist

    wp.launch(query, dim=1, device="cpu", inputs=[w, vec3(1.45, 1.45, z_p), f64(d + 1e-12), out])
    found, dist = out.numpy()
    assert found == 1.0
    np.testing.assert_allclose(dist, d, rtol=0, atol=1e-15)

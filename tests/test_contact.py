"""Rod–wall contact (issue 10): derivatives of the barrier + friction energy against finite
differences, a rod lying in a tube under gravity (validation 1), and no tunnelling under fuzzed
fields and large base increments, through a thin-shell wall and into a corner (validation 5)."""

import math

import numpy as np
import pytest
import warp as wp

import warp_rods as wr
from _contact_meshes import MeshLumen, box, floor, tube
from warp_rods.rod.builder import DEFAULT_BASE_FRAME
from warp_rods.terms import Assembly, default_terms
from warp_rods.terms.contact import ContactTerm
from warp_rods.vessels import Lumen

L = 0.0246
R = 0.4e-3
E = 909e3


def rod_model(segments, *, base=(0.0, 0.0, 0.0), clamped=True, gravity=None, magnetization=(0.0, 0.0, 0.0),
              rest_positions=None, base_frame=None):
    b = wr.RodBuilder()
    if gravity is not None:
        b.set_gravity(gravity)
    b.add_rod(length=L, segments=segments, section=wr.CircularSection(R), youngs_modulus=E, clamped=clamped,
              base_position=None if rest_positions is not None else base, magnetization=magnetization,
              rest_positions=rest_positions, base_frame=base_frame)
    return b.finalize()


def dense_hessian(model, band):
    n = model.dof_count
    bnd = band.numpy()
    h = np.zeros((n, n))
    for r in range(n):
        for k in range(bnd.shape[1]):
            c = r - k
            if c >= 0:
                h[r, c] = h[c, r] = bnd[r, k]
    return h


def fd_check(model, term, state, control, pos_dofs, step=1e-9, hstep=1e-10):
    """Analytic gradient and Hessian of the contact term against central differences of its
    energy (lagged friction data frozen at ``state``). Returns (grad, fd grad, hess, fd hess)."""
    term.begin_step(model, state, control, wp.ones(model.rod_count, dtype=wp.int32))
    a = Assembly(model)
    active = wp.ones(model.rod_count, dtype=wp.int32)
    x0 = state.x.numpy().copy()

    def eval_at(x):
        state.x.assign(x)
        a.zero()
        term.evaluate(model, state, control, a, active, True)
        return a.grad.numpy().copy(), dense_hessian(model, a.band), float(a.energy.numpy()[0])

    def energy_at(x):
        state.x.assign(x)
        e = wp.zeros(1, dtype=wp.float64)
        e2 = wp.zeros(1, dtype=wp.float64)
        term.energy(model, state, control, e, e2, active)
        return float(e.numpy()[0])

    g, h, _ = eval_at(x0)
    gfd = np.zeros(len(pos_dofs))
    hfd = np.zeros((len(pos_dofs), len(pos_dofs)))
    for k, d in enumerate(pos_dofs):
        i, c = divmod(d, 4)
        xp, xm = x0.copy(), x0.copy()
        xp[i, c] += step
        xm[i, c] -= step
        gfd[k] = (energy_at(xp) - energy_at(xm)) / (2 * step)
        xp[i, c] += hstep - step
        xm[i, c] -= hstep - step
        gp = eval_at(xp)[0]
        gm = eval_at(xm)[0]
        hfd[:, k] = (gp[pos_dofs] - gm[pos_dofs]) / (2 * hstep)
    state.x.assign(x0)
    return g[pos_dofs], gfd, h[np.ix_(pos_dofs, pos_dofs)], hfd


def position_dofs(model):
    nd = model.node_dof.numpy()
    return np.concatenate([nd + c for c in range(3)]).reshape(3, -1).T.reshape(-1)


def test_barrier_friction_derivatives_match_finite_differences():
    """Face regions: gradient and Hessian exact. A rod 1.5–3.5 µm above the floor of a box
    (ĝ = 40 µm), half its samples sticking (|u| = 0.3ε), half sliding (|u| = 3ε). Central
    differences of the energy (1 nm step) and of the analytic gradient (0.1 nm): truncation
    ~(h/min(g, |u|))² ≲ 1e-6 of the entry, round-off ~1e-9: 1e-6 of the largest entry."""
    n = 6
    model = rod_model(n, clamped=False)
    # the floor's two triangles meet on a diagonal > 3 mm from the rod: all samples in face regions
    lumen = box([-0.005, -0.003, -0.002], [0.03, 0.04, 0.004])
    term = ContactTerm(lumen, friction=0.3, samples_per_edge=6)  # 0.68 mm apart: ≤ 2r
    state = model.state()
    control = model.control()
    rng = np.random.default_rng(1)
    x = state.x.numpy().copy()
    x[:, 2] = -0.002 + R + rng.uniform(1.5e-6, 3.5e-6, n + 1)
    x[:, 1] += rng.uniform(-1e-5, 1e-5, n + 1)
    state.x.assign(x)
    eps = R * 1e-3
    ref = x.copy()
    slip = np.where(np.arange(n + 1) % 2 == 0, 0.3 * eps, 3.0 * eps)
    ang = rng.uniform(0, 2 * np.pi) + rng.uniform(-0.2, 0.2, n + 1)  # edge midpoints: |u| ≈ 1.65ε, off the kink at ε
    ref[:, 0] -= slip * np.cos(ang)
    ref[:, 1] -= slip * np.sin(ang)
    control.set_contact_reference(ref)
    dofs = position_dofs(model)
    g, gfd, h, hfd = fd_check(model, term, state, control, dofs)
    assert np.max(np.abs(g)) > 0.0
    np.testing.assert_allclose(g, gfd, rtol=0, atol=1e-6 * np.max(np.abs(g)))
    np.testing.assert_allclose(h, hfd, rtol=0, atol=1e-6 * np.max(np.abs(h)))


def test_hessian_at_a_convex_edge_drops_only_a_negative_semidefinite_curvature_term():
    """Edge/vertex regions: the exact Hessian is the PSD part plus b'(g)·(I − nnᵀ − ttᵀ)/d, which is
    negative semidefinite (b' < 0); the term keeps the PSD part. So H_fd − H must be NSD (to FD
    accuracy) and the gradient exact."""
    n = 4
    # rod along y just above the top edge (x = 0, z = 0) of an obstacle box inside the lumen
    pos = np.stack([np.full(n + 1, 1e-5), np.linspace(-L / 2, L / 2, n + 1), np.full(n + 1, R + 4e-6)], axis=1)
    frame = np.column_stack([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
    model = rod_model(n, clamped=False, rest_positions=pos, base_frame=frame)
    lumen = box([-0.01, -0.02, -0.01], [0.01, 0.02, 0.01], holes=[([-0.005, -0.015, -0.005], [0.0, 0.015, 0.0])])
    term = ContactTerm(lumen, samples_per_edge=8)  # 0.77 mm apart: ≤ 2r
    state, control = model.state(), model.control()
    dofs = position_dofs(model)
    g, gfd, h, hfd = fd_check(model, term, state, control, dofs)
    np.testing.assert_allclose(g, gfd, rtol=0, atol=1e-6 * np.max(np.abs(g)))
    diff = 0.5 * (hfd - h + (hfd - h).T)
    assert np.max(np.linalg.eigvalsh(diff)) < 1e-6 * np.max(np.abs(h))
    assert np.min(np.linalg.eigvalsh(diff)) < -1e-3 * np.max(np.abs(h))  # the curvature term is there


def graded_tube(sections, rings, radius=2e-3, x0=-0.01, x1=L + 0.01):
    """Straight closed tube along x (the ends are openings) turned by half a side about its axis, so
    that the middle of a FACE strip is at the bottom (z = −radius·cos(π/n)), with its rings graded
    along it (x = x0 + (x1 − x0) u^1.6: ring spacing from ~0.1× to 1.6× the mean), so that a rod
    lying along the bottom crosses ring edges and diagonals at positions that vary along it."""
    t = tube(radius, x0, x1, sections=sections, rings=rings)
    v = t.vertices.copy()
    c, s = math.cos(math.pi / sections), math.sin(math.pi / sections)
    v[:, 1], v[:, 2] = c * v[:, 1] - s * v[:, 2], s * v[:, 1] + c * v[:, 2]
    v[:, 0] = x0 + (x1 - x0) * ((v[:, 0] - x0) / (x1 - x0)) ** 1.6
    return Lumen.from_arrays(v, t.faces, cap_faces=t.cap_faces)


def barrier_gap_for_load(load, dhat, kappa):
    """The gap g in (0, ĝ) with −b'(g) = load [N/m] (b the barrier of the contact term), by bisection."""
    lo, hi = 1e-12 * dhat, dhat
    for _ in range(200):
        g = 0.5 * (lo + hi)
        db = -kappa * (2.0 * (g - dhat) * math.log(g / dhat) + (g - dhat) ** 2 / g)
        lo, hi = (g, hi) if -db > load else (lo, g)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("sections, rings", [(32, 23), (96, 71)])
def test_rod_in_tube_under_gravity_normal_force_equals_weight(sections, rings):
    """Validation 1: a free rod lying in a straight horizontal closed tube (radius 2 mm; a coarse
    32-gon with 23 graded rings and a fine 96-gon with 71, a face strip at the bottom) under gravity.
    Equilibrium alone: Σ F_n = m g (1e-6 relative) for ANY barrier. What depends on the barrier
    being the barrier of the DISTANCE: the rod lies on the bottom strip (in its face region, the
    neighbouring strips' nearest points on the shared creases, whose edge terms cancel them), so
    every sample has the same gap g* with −b'(g*)·Σw_i = m g (Σw_i = L) and every node carries its
    own weight, F_n,i = m_i g, whatever triangle, ring edge or diagonal is under it, on both tubes.
    Would catch: a barrier that counts the mesh (the face sum, edge/vertex weights set to 0: gaps off
    by 2 % and 4 %, node forces by 35 % and 13 % on the 32- and 96-gon; measured) or a wrong edge
    weight. Tolerance 1e-6 relative on the gaps and node forces: solver round-off (tolerance 1e-10
    on the scaled residual; measured 3e-10 on the gaps, 4e-9 on the node forces); no sample outside
    (penetration 0 ≤ 1 % r)."""
    model = rod_model(50, base=(0.0, 0.0, -1.0e-3), clamped=False, gravity=(0.0, 0.0, -9.81))
    lumen = graded_tube(sections, rings)
    state, control = model.state(), model.control()
    terms = default_terms(model, control, lumen=lumen)
    contact = terms[-1]
    assert isinstance(contact, ContactTerm)
    result = wr.SolverImplicit(model, terms, tolerance=1e-10, max_iterations=300).relax(state, control)
    assert result.converged, result.summary()
    fn, ff = contact.contact_forces(model, state, control)
    node_weight = model.node_mass.numpy() * 9.81
    weight = float(node_weight.sum())
    total = fn.sum(axis=0)
    assert abs(total[2] / weight - 1.0) < 1e-6
    assert np.max(np.abs(total[:2])) < 1e-6 * weight
    assert np.all(ff == 0.0)
    # the barrier of the distance: the gap of the rod's own line load at every node, each node its own weight
    sum_w = float(contact.sample_w.numpy().sum())
    assert abs(sum_w / L - 1.0) < 1e-12
    g_star = barrier_gap_for_load(weight / sum_w, contact.dhat_np[0], contact.kappa_np[0])
    gap = state.x.numpy()[:, 2] + 2e-3 * math.cos(math.pi / sections) - R
    np.testing.assert_allclose(gap, g_star, rtol=1e-6)
    np.testing.assert_allclose(fn[:, 2], node_weight, rtol=1e-6)
    assert contact.max_penetration(model, state) <= 0.01 * R
    assert contact.min_clearance(model, state) > 0.0
    assert contact.active_contacts(model, state) >= 50


def relax_stepwise(solver, state, control, term, model, steps, check=None):
    """Relax one iteration at a time (each relax restarts at the small initial damping μ0, so
    these are the largest steps the solver takes), checking every iterate; returns the smallest
    sample clearance seen [m]."""
    worst = np.inf
    prev = term.sample_points(model, state)
    for _ in range(steps):
        res = solver.relax(state, control, max_iterations=1)
        assert not np.any(res.status_codes == wr.DIVERGED)
        worst = min(worst, float(np.min(term.sample_clearance(model, state))))
        pts = term.sample_points(model, state)
        if check is not None:
            check(prev, pts)
        prev = pts
        if res.converged:
            break
    return worst


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def field_for(lam):
    """|B| [T] for the load Λ = M B A L²/(E I) of the test rod."""
    return lam * E * math.pi * R**4 / 4 / (144e3 * math.pi * R**2 * L**2)


def test_fuzz_no_sample_ever_outside():
    """Validation 5 (fuzz): a clamped magnetic rod in a 10 mm square box lumen; random fields
    (Λ 10–100, random direction), random base increments (up to 10 mm back, 3 mm sideways, frame
    turned up to 45°). After every iterate (each taken with the smallest damping) every sample's
    surface is strictly inside (clearance > 0). Contacts must have occurred (clearance < ĝ seen).
    The largest penetration is printed (it is 0 by construction of the barrier + step filter)."""
    rng = np.random.default_rng(7)
    model = rod_model(20, base=(0.0, 0.0, 0.0), magnetization=(0.0, 0.0, 144e3))
    lumen = box([-0.015, -0.005, -0.005], [0.03, 0.005, 0.005])
    term = ContactTerm(lumen)
    state = model.state()
    worst = np.inf
    for trial in range(5):
        bdir = rng.normal(size=3)
        control = model.control(wr.UniformField(bdir / np.linalg.norm(bdir) * field_for(rng.uniform(10, 100)), 1))
        pos = np.array([[rng.uniform(-0.01, 0.0), rng.uniform(-3e-3, 3e-3), rng.uniform(-3e-3, 3e-3)]])
        frame = rotation(rng.normal(size=3), rng.uniform(0, math.pi / 4)) @ DEFAULT_BASE_FRAME
        control.set_base_pose(pos, frame[None])
        solver = wr.SolverImplicit(model, [*default_terms(model, control), term])
        worst = min(worst, relax_stepwise(solver, state, control, term, model, 20))
        solver.relax(state, control, max_iterations=300)
        worst = min(worst, term.min_clearance(model, state))
    print(f"fuzz: largest penetration {max(0.0, -worst):.3e} m, smallest clearance {worst:.3e} m")
    assert worst > 0.0
    assert worst < term.dhat_np[0]


def test_ten_mm_increment_into_a_thin_shell_wall_does_not_pass():
    """A 0.2 mm thin plate across the whole lumen at y = 1 mm for x > 5 mm; the rod lies below it
    and its base is moved 10 mm up (+y, past the plate's level, beside its edge): the Newton steps
    pull the rod into the plate. No sample ever crosses the plate (a sample under the plate stays
    under it from one iterate to the next), none ends outside, and the rod ends pressed on it.
    Also guards the solver's rigid carry of a moved base: carried rigidly, the rod would jump
    through the plate; the carry is checked like a step and not made (only node 0 jumps)."""
    model = rod_model(20, base=(0.0, 0.0, 0.0))
    plate_lo, plate_hi = np.array([5e-3, 1e-3, -0.008]), np.array([L + 0.01, 1.2e-3, 0.008])
    lumen = box([-0.015, -0.008, -0.008], [L + 0.01, 0.015, 0.008], holes=[(plate_lo, plate_hi)])
    term = ContactTerm(lumen)
    control = model.control()
    control.set_base_pose([[0.0, 0.01, 0.0]], DEFAULT_BASE_FRAME[None])
    solver = wr.SolverImplicit(model, [*default_terms(model, control), term])
    mid = 0.5 * (plate_lo[1] + plate_hi[1])

    def no_crossing(p0, p1):
        over = (p0[:, 0] > plate_lo[0]) & (p1[:, 0] > plate_lo[0])
        assert np.all(np.sign(p0[over, 1] - mid) == np.sign(p1[over, 1] - mid)), "a sample crossed the plate"

    state = model.state()
    worst = relax_stepwise(solver, state, control, term, model, 30, no_crossing)
    assert worst > 0.0
    state = model.state()
    p0 = term.sample_points(model, state)
    result = solver.relax(state, control, max_iterations=300)
    assert result.converged, result.summary()
    p1 = term.sample_points(model, state)
    no_crossing(p0, p1)
    assert np.all(p1[p1[:, 0] > plate_lo[0], 1] < plate_lo[1] - R)
    assert 0.0 < term.min_clearance(model, state) < term.dhat_np[0]


def test_rod_pushed_hard_into_a_corner_stays_inside():
    """A rod aimed along the diagonal into a box corner, 1.5 mm short of it, pushed in by ten base
    increments of 0.4 edge lengths (4.9 mm in all) while a Λ = 100 field along the diagonal holds it
    straight (aligned magnetisation: it stiffens the rod against buckling away): every iterate
    keeps every sample inside; the rod ends pressed into the corner's walls."""
    d = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    d1 = np.cross([0.0, 0.0, 1.0], d)
    d1 /= np.linalg.norm(d1)
    frame = np.column_stack([d1, np.cross(d, d1), d])
    corner = np.array([0.004, 0.004, 0.004])
    base = corner - d * (L + 1.5e-3)
    n = 20
    model = rod_model(n, base=base, base_frame=frame, magnetization=(0.0, 0.0, 144e3))
    lumen = box(corner - 0.035, corner)
    term = ContactTerm(lumen)
    control = model.control(wr.UniformField(d * field_for(100.0), 1))
    solver = wr.SolverImplicit(model, [*default_terms(model, control), term])
    state = model.state()
    worst = np.inf
    for k in range(1, 11):
        control.set_base_pose([base + k * 0.4 * (L / n) * d], frame[None])
        worst = min(worst, relax_stepwise(solver, state, control, term, model, 5))
        solver.relax(state, control, max_iterations=200)
        worst = min(worst, term.min_clearance(model, state))
    print(f"corner: smallest clearance {worst:.3e} m, active samples {term.active_contacts(model, state)}")
    assert worst > 0.0
    assert term.active_contacts(model, state) >= 2


def test_bad_input():
    lumen = tube(2e-3, -0.01, L + 0.01)
    for mu in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="friction"):
            ContactTerm(lumen, friction=mu)
    with pytest.raises(ValueError, match="lumen"):
        ContactTerm(None)
    # a rod starting through the wall (its base outside the 2 mm tube): named node and clearance
    model = rod_model(10, base=(0.0, 0.0, 0.0), base_frame=np.column_stack([[0, 1.0, 0], [-1.0, 0, 0], [0, 0, 1.0]]))
    term = ContactTerm(lumen)
    control = model.control()
    with pytest.raises(ValueError, match=r"node \d+.* has clearance -?[0-9.e+-]+ m"):
        wr.SolverImplicit(model, [*default_terms(model, control), term]).relax(model.state(), control)


def test_friction_sticks_with_the_smoothed_coulomb_creep():
    """A free rod on a flat floor under gravity tilted by α along its axis (an incline), μ = 0.3,
    tan α = 0.15 < μ: it sticks. Closed forms at equilibrium: the wall's friction balances the
    downhill weight, Σ F_t = −W sin α, Σ F_n = W cos α (to 1e-6 relative: solver tolerance), and a
    rigid slide y with μ λ f1(y) = W sin α, f1(y) = 2y/ε − y²/ε², i.e.
    y = ε (1 − √(1 − tan α/μ)) (to 1e-3 relative: the rod's axial strain under its own weight
    changes the slide by ~W sin α/(E A) · L ≈ 1e-9 m ≈ 1e-3 ε)."""
    mu, alpha = 0.3, math.atan(0.15)
    g = 9.81 * np.array([math.sin(alpha), 0.0, -math.cos(alpha)])
    floor = -0.002
    model = rod_model(30, base=(0.0, 0.0, floor + R + 2e-5), clamped=False, gravity=g)
    lumen = box([-0.005, -0.003, floor], [0.03, 0.04, 0.004])
    term = ContactTerm(lumen, friction=mu)
    state, control = model.state(), model.control()
    x0 = state.x.numpy().copy()
    control.set_contact_reference(x0)
    solver = wr.SolverImplicit(model, [*default_terms(model, control), term], tolerance=1e-10, max_iterations=300)
    result = solver.relax(state, control)
    assert result.converged, result.summary()
    fn, ff = term.contact_forces(model, state, control)
    weight = float(model.node_mass.numpy().sum()) * 9.81
    np.testing.assert_allclose(ff.sum(axis=0)[0], -weight * math.sin(alpha), rtol=1e-6)
    np.testing.assert_allclose(fn.sum(axis=0)[2], weight * math.cos(alpha), rtol=1e-6)
    eps = term.eps_np[0]
    slide = state.x.numpy()[:, 0] - x0[:, 0]
    np.testing.assert_allclose(slide, eps * (1.0 - math.sqrt(1.0 - math.tan(alpha) / mu)), rtol=1e-3)


def test_rod_through_an_opening_is_inside():
    """A rod leaving a tube through one of its openings (cap faces: not walls) is valid: the samples
    beyond the cap count as on the lumen side, feel no cap, and it relaxes under gravity, its
    outer part sagging past the rim without touching anything but the floor inside."""
    t = tube(2e-3, -0.01, 0.012, sections=32, rings=20)
    lumen = Lumen.from_arrays(t.vertices, t.faces, cap_faces=t.cap_faces)
    model = rod_model(20, gravity=(0.0, 0.0, -9.81))
    term = ContactTerm(lumen)
    state, control = model.state(), model.control()
    assert np.all(term.sample_clearance(model, state) > 1.5e-3)
    result = wr.SolverImplicit(model, [*default_terms(model, control), term]).relax(state, control)
    assert result.converged, result.summary()
    x = state.x.numpy()
    assert x[-1, 2] < -2e-3  # the tip hangs below the tube, outside it
    assert term.min_clearance(model, state) > 0.0


def test_line_load_sets_the_gap_of_that_load():
    """``line_load=q``: a uniform line load q on a rod lying on a flat floor is held at g = ĝ/2
    (κ = q/((ln 2 + ½) ĝ)). A free rod under gravity q = ρ A g stays straight on the floor, so every
    sample has the same gap g with −b'(g) Σ w_i = q L (Σ w_i = L): g = ĝ/2 at every node to 1e-6
    relative (solver round-off at tolerance 1e-10; measured 3e-10). The floor is a fine grid
    (0.3 mm cells, two triangles each, diagonals alternating: vertex valences 4 and 8) turned by 17°
    in its plane, so the rod's 141 samples lie over faces, edges and vertices at arbitrary places,
    and node 10 exactly over a valence-8 vertex. Would catch: any counting of the triangulation
    (the face sum gives up to 8 b(d) over a vertex, 2 b(d) near an edge: measured gaps 29–31 % too
    large at every node) or a missing or wrong edge or vertex weight; the old floor had one triangle under the rod."""
    z0 = -0.002
    n = 20
    model = rod_model(n, base=(0.0, 0.0, z0 + R + 3e-5), clamped=False, gravity=(0.0, 0.0, -9.81))
    q = float(model.node_mass.numpy().sum()) * 9.81 / L
    h, centre = 3e-4, np.array([10 * L / n, 0.0])  # node 10 at (12.3 mm, 0): the grid vertex (0, 0) below it
    f = floor(-60 * h, 60 * h, -40 * h, 40 * h, 120, 80, z=z0)  # vertex (60, 40): i + j even, valence 8
    c, s = math.cos(math.radians(17.0)), math.sin(math.radians(17.0))
    v = f.vertices.copy()
    v[:, :2] = v[:, :2] @ np.array([[c, s], [-s, c]]) + centre
    lumen = MeshLumen(v, f.faces)
    term = ContactTerm(lumen, line_load=q, friction=0.2)  # friction holds the free rod in place
    state, control = model.state(), model.control()
    result = wr.SolverImplicit(model, [*default_terms(model, control), term], tolerance=1e-10).relax(state, control)
    assert result.converged, result.summary()
    x = state.x.numpy()
    assert np.min(np.linalg.norm(v[:, :2] - x[10, :2], axis=1)) < 1e-9 * L  # node 10 over a vertex
    gap = x[:, 2] - z0 - R
    np.testing.assert_allclose(gap, 0.5 * term.dhat_np[0], rtol=1e-6)
    with pytest.raises(ValueError, match="not both"):
        ContactTerm(lumen, line_load=q, stiffness=1.0)

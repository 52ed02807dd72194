"""The magnetic body force (∇B)ᵀm (eq. 15) and torque m×B (eq. 13) on rods in non-uniform fields.

References, each stated at its test: the same midpoint sums evaluated on the host (the assembly
must reproduce them to round-off); an independent quadrature of the continuous straight rod
(2000 sub-segments, magpylib's dipole B and central differences of it); the closed-form
dipole–dipole force and torque for a short rod far from the magnet; central differences of the
total energy (warp_rods.analysis.checks) for energy–force consistency.
"""

import math

import numpy as np
import pytest

magpy = pytest.importorskip("magpylib")

import warp_rods as wr  # noqa: E402
from warp_rods import analysis  # noqa: E402
from warp_rods.analysis import checks
from warp_rods import fields as mg  # noqa: E402
from warp_rods.rod.presets import CantileverSpec, cantilever_model  # noqa: E402
from warp_rods.terms.bend_twist import BendTwistTerm  # noqa: E402
from warp_rods.terms import default_terms  # noqa: E402
from warp_rods.terms.magnetic import MagneticTerm, MagneticTorqueTerm  # noqa: E402
from warp_rods.terms.stretch import StretchTerm  # noqa: E402

M_ROD = 144e3  # A/m, axial
RADIUS = 0.4e-3  # m
LENGTH = 0.0246  # m
DENSITY = 2270.0  # kg/m³
MAGNET_MOMENT = np.array([0.0, -113.0, 40.0])  # A·m² (about a Ø50 × 50 mm N52 cylinder), tilted


def frame_along(t):
    """Columns (d1, d2, t) of a right-handed frame with tangent ``t``."""
    t = np.asarray(t, float) / np.linalg.norm(t)
    d1 = np.cross(t, [0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.cross(t, [1.0, 0.0, 0.0])
    d1 /= np.linalg.norm(d1)
    return np.column_stack([d1, np.cross(t, d1), t])


def free_rod(segments, start, direction, length=LENGTH, clamped=False):
    b = wr.RodBuilder()
    b.add_rod(length=length, segments=segments, section=wr.CircularSection(RADIUS), youngs_modulus=909e3,
              density=DENSITY, magnetization=(0.0, 0.0, M_ROD), base_position=start,
              base_frame=frame_along(direction), clamped=clamped)
    return b.finalize("cpu")


def assembled_wrench(model, state, control, terms, about=(0.0, 0.0, 0.0)):
    """Net force [N] and torque about ``about`` [N·m] of the generalised forces −∂E/∂q: nodal forces
    f_i = −∂E/∂x_i and twisting moments −∂E/∂θ_j about the edge tangents."""
    _, g, _ = checks.evaluate(model, state, control, terms, hessian=False)
    f = -np.array([g[d : d + 3] for d in model.node_dof.numpy()])
    tq = -g[model.edge_dof.numpy()]
    x = state.x.numpy() - np.asarray(about)
    force = f.sum(axis=0)
    torque = np.cross(x, f).sum(axis=0) + (tq[:, None] * state.tangent.numpy()).sum(axis=0)
    return force, torque, f


def continuous_rod_wrench(source, start, direction, length=LENGTH, pieces=2000, about=(0.0, 0.0, 0.0)):
    """∫ (∇B)ᵀ m dV and ∫ [m × B + (x − c) × (∇B)ᵀ m] dV over the straight rod (m = M t), by the
    midpoint rule on ``pieces`` sub-segments with magpylib's B and central differences of it (δ = 1e-7 m)."""
    t = np.asarray(direction, float) / np.linalg.norm(direction)
    s = (np.arange(pieces) + 0.5) * length / pieces
    x = np.asarray(start) + s[:, None] * t
    dm = M_ROD * math.pi * RADIUS**2 * length / pieces * t  # moment of one piece [A·m²]
    b = source.getB(x)
    g = checks.finite_difference_jacobian(lambda p: source.getB(p), x, 1e-7)
    f = np.einsum("nji,j->ni", g, dm)  # (∇B)ᵀ m
    torque = np.cross(dm, b).sum(axis=0) + np.cross(x - np.asarray(about), f).sum(axis=0)
    return f.sum(axis=0), torque


MAG_ONLY = [MagneticTerm()]


def test_rigid_rod_wrench_matches_host_midpoint_sums():
    """The assembled force and torque equal Σ_j V_j (∇B(x̄_j))ᵀ m_j and Σ_j V_j [m_j × B(x̄_j) +
    x̄_j × (∇B)ᵀ m_j] computed on the host from the same field functions: the term's nodal split
    (half the body force to each node, the torque as a couple plus the twist moment) loses
    nothing. Round-off only: 1e-12."""
    dip = mg.DipoleField(MAGNET_MOMENT, [0.03, -0.05, 0.01])
    start, direction = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.2, -0.1])
    model = free_rod(12, start, direction)
    state = model.state()
    force, torque, _ = assembled_wrench(model, state, model.control(dip), MAG_ONLY)
    x = state.x.numpy()
    mid = 0.5 * (x[1:] + x[:-1])
    b, g = mg.field_at(dip, mid)
    vol = model.volume.numpy()
    m = vol[:, None] * M_ROD * state.tangent.numpy()
    f = np.einsum("nji,nj->ni", g, m)
    np.testing.assert_allclose(force, f.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(torque, (np.cross(m, b) + np.cross(mid, f)).sum(axis=0), rtol=1e-12)


def test_rigid_rod_wrench_matches_continuous_rod_at_second_order():
    """Against the continuous rod (independent quadrature with magpylib): the rod's edge-midpoint
    rule errs by (h²/24)·|∂²F/∂s²| ≈ (h²/24)·20|F|/r² for F ∝ r⁻⁴, i.e. ≈ 0.8 (h/r)², r the
    nearest distance to the dipole. Allow 2 (h/r)² at N = 20, and require the error to fall by
    4 ± 20 % from N = 20 to N = 40 (second order)."""
    p = np.array([0.03, -0.05, 0.01])
    dip = mg.DipoleField(MAGNET_MOMENT, p)
    start, direction = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.2, -0.1])
    f_ref, t_ref = continuous_rod_wrench(dip.magpylib(), start, direction)
    t = direction / np.linalg.norm(direction)
    r_min = np.min(np.linalg.norm(start + np.linspace(0, LENGTH, 200)[:, None] * t - p, axis=1))
    errors = []
    for n in (20, 40):
        model = free_rod(n, start, direction)
        force, torque, _ = assembled_wrench(model, model.state(), model.control(dip), MAG_ONLY)
        ef = np.linalg.norm(force - f_ref) / np.linalg.norm(f_ref)
        et = np.linalg.norm(torque - t_ref) / np.linalg.norm(t_ref)
        errors.append(max(ef, et))
        if n == 20:
            bound = 2.0 * (LENGTH / n / r_min) ** 2
            assert ef < bound and et < bound, (ef, et, bound)
    assert 0.8 * 4 < errors[0] / errors[1] < 1.2 * 4


def test_short_far_rod_is_a_point_dipole():
    """A rod of total moment m₂ = M A L t at distance r from a dipole m₁ feels (to O((L/r)²))
    F = 3μ0/(4π r⁴) [(r̂·m₂) m₁ + (r̂·m₁) m₂ + (m₁·m₂) r̂ − 5 (r̂·m₁)(r̂·m₂) r̂] and, about its
    centre, τ = m₂ × B₁(r). At r = 0.3 m, (L/r)² = 6.7e-3: allow (L/r)² for the force (the
    expected 0.8 (L/r)², as above) and 2 (L/r)² for the torque (it also picks up Σ (x−c)×f)."""
    m1 = MAGNET_MOMENT
    r_vec = np.array([0.1, 0.25, -0.13])
    r_vec *= 0.3 / np.linalg.norm(r_vec)
    direction = np.array([0.3, -1.0, 0.5])
    t = direction / np.linalg.norm(direction)
    center = r_vec
    start = center - 0.5 * LENGTH * t
    model = free_rod(10, start, direction)
    dip = mg.DipoleField(m1, [0.0, 0.0, 0.0])
    force, torque, _ = assembled_wrench(model, model.state(), model.control(dip), MAG_ONLY, about=center)
    m2 = M_ROD * math.pi * RADIUS**2 * LENGTH * t
    r = np.linalg.norm(r_vec)
    rh = r_vec / r
    f_ref = 3e-7 / r**4 * ((rh @ m2) * m1 + (rh @ m1) * m2 + (m1 @ m2) * rh - 5 * (rh @ m1) * (rh @ m2) * rh)
    b1 = 1e-7 * (3 * rh * (rh @ m1) - m1) / r**3
    tol = (LENGTH / r) ** 2
    assert np.linalg.norm(force - f_ref) / np.linalg.norm(f_ref) < tol
    assert np.linalg.norm(torque - np.cross(m2, b1)) / np.linalg.norm(np.cross(m2, b1)) < 2 * tol


@pytest.mark.parametrize("kind", ["dipole", "grid", "sum"])
def test_energy_gradient_consistency_with_gradient_force(kind):
    """∂E/∂q assembled (elastic + magnetic with the body force) vs central differences of the
    total energy on a displaced 3D state (checks.finite_difference_gradient, step 1e-6: truncation
    ~1e-12, round-off ~1e-10 of the largest entry): 1e-7 relative to the largest entry. For the
    grid magnet this holds only because ∇B is the exact derivative of the interpolated B."""
    spec = CantileverSpec(segments=8)
    model = cantilever_model(spec)
    p = np.array([spec.length, -0.09, 0.01])
    if kind == "dipole":
        field = mg.DipoleField(MAGNET_MOMENT, p)
    else:
        cyl = mg.Cylinder(0.05, 0.05)
        bounds = mg.workspace_bounds([0.0, 0.0, 0.0], 1.1 * spec.length, p, axis=[0.0, -1.0, 0.3])
        field = mg.MagnetField(cyl, p, axis=[0.0, -1.0, 0.3], bounds=bounds, spacing=4e-3)
        if kind == "sum":
            field = field + wr.UniformField([0.0, 0.0, 5e-3])
    control = model.control(field)
    rng = np.random.default_rng(11)
    d = rng.normal(size=model.dof_count) * 1e-3 * spec.length
    d[3::4] = rng.normal(size=len(d[3::4])) * 0.2
    d[model.dof_fixed_np == 1] = 0.0
    state = checks.displaced(model, model.state(), control, d)
    _, g, _ = checks.evaluate(model, state, control, hessian=False)
    g_fd = checks.finite_difference_gradient(model, state, control)
    free = model.dof_fixed_np == 0
    np.testing.assert_allclose(g[free], g_fd[free], rtol=0, atol=1e-7 * np.abs(g[free]).max())
    # and the body force is really in there: torque-only differs by far more than the tolerance
    _, g_t, _ = checks.evaluate(model, state, control, [StretchTerm(), BendTwistTerm(),
                                                        MagneticTerm(gradient_force=False)], hessian=False)
    assert np.abs(g_t - g)[free].max() > 1e-3 * np.abs(g[free]).max()


def test_torque_only_mode_exerts_no_net_force_on_a_free_rod():
    """MagneticTerm(gradient_force=False): the torque acts as couples, so the nodal forces of a free
    rod in a strongly non-uniform field sum to zero (round-off: 1e-13 of Σ|f|) while the torque is
    Σ m_j × B(x̄_j) exactly; with the body force on, the net force is the (nonzero) Σ (∇B)ᵀ m."""
    dip = mg.DipoleField(MAGNET_MOMENT, [0.03, -0.05, 0.01])
    model = free_rod(16, [0.0, 0.0, 0.0], [1.0, 0.3, 0.2])
    state = model.state()
    control = model.control(dip)
    force, torque, f = assembled_wrench(model, state, control, [MagneticTerm(gradient_force=False)])
    assert np.linalg.norm(force) < 1e-13 * np.abs(f).sum()
    x = state.x.numpy()
    b, _ = mg.field_at(dip, 0.5 * (x[1:] + x[:-1]), gradient=False)
    m = model.volume.numpy()[:, None] * M_ROD * state.tangent.numpy()
    np.testing.assert_allclose(torque, np.cross(m, b).sum(axis=0), rtol=1e-12)
    force_full, _, _ = assembled_wrench(model, state, control, MAG_ONLY)
    assert np.linalg.norm(force_full) > 1e3 * np.linalg.norm(force)


def test_free_rod_initial_acceleration_is_net_force_over_mass():
    """A free (unclamped) magnetised rod released at rest: its centre of mass accelerates at
    a = F_net/m_total, F_net = −Σ_i ∂E/∂x_i from the assembled gradient (all default terms: the
    elastic forces are internal and cancel, 1e-12), m_total = Σ node_mass = ρ A L (1e-12). The
    prediction agrees with the continuous-rod force / (ρ A L) to the quadrature bound 2 (h/r)²."""
    p = np.array([0.03, -0.05, 0.01])
    dip = mg.DipoleField(MAGNET_MOMENT, p)
    start, direction = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.2, -0.1])
    n = 20
    model = free_rod(n, start, direction)
    state = model.state()
    control = model.control(dip)
    _, g, _ = checks.evaluate(model, state, control, hessian=False)  # default terms
    f = -np.array([g[d : d + 3] for d in model.node_dof.numpy()])
    mass = model.node_mass.numpy()
    np.testing.assert_allclose(mass.sum(), DENSITY * math.pi * RADIUS**2 * LENGTH, rtol=1e-12)
    _, _, f_mag = assembled_wrench(model, state, control, MAG_ONLY)
    np.testing.assert_allclose(f.sum(axis=0), f_mag.sum(axis=0), rtol=1e-12)
    accel = f.sum(axis=0) / mass.sum()
    f_ref, _ = continuous_rod_wrench(dip.magpylib(), start, direction)
    a_ref = f_ref / (DENSITY * math.pi * RADIUS**2 * LENGTH)
    t = direction / np.linalg.norm(direction)
    r_min = np.min(np.linalg.norm(start + np.linspace(0, LENGTH, 200)[:, None] * t - p, axis=1))
    assert np.linalg.norm(accel - a_ref) / np.linalg.norm(a_ref) < 2.0 * (LENGTH / n / r_min) ** 2
    assert np.linalg.norm(a_ref) > 1.0  # m/s²: a real pull (≈ 10 m/s² here), not round-off


def test_moving_magnet_reuses_the_captured_solver_graph():
    """Relax a cantilever near a magnet, move the magnet with set() (params rewritten in place)
    and relax again with the same solver (its captured graph is replayed): the result equals a
    fresh solver's from the rest state at the new pose (both converge to residual 1e-8 E·I/L²:
    positions agree to ~1e-8 L, allow 1e-6 L), and differs from the first pose's."""
    spec = CantileverSpec(segments=20)
    model = cantilever_model(spec)
    L = spec.length
    moment = [0.0, -mg.equivalent_moment(mg.Cylinder(0.025, 0.025)), 0.0]  # Ø25 × 25 mm N52: 14 A·m²
    dip = mg.DipoleField(moment, [L, -0.15, 0.0])
    control = model.control(dip)
    solver = wr.SolverImplicit(model)
    state = model.state()
    r1 = solver.relax(state, control)
    tip1 = analysis.tip_position(model, state)
    dip.set(position=[L, -0.07, 0.0])
    r2 = solver.relax(state, control)
    tip2 = analysis.tip_position(model, state)
    fresh_state = model.state()
    r3 = wr.SolverImplicit(model).relax(fresh_state, model.control(mg.DipoleField(moment, [L, -0.07, 0.0])))
    assert r1.converged and r2.converged and r3.converged
    np.testing.assert_allclose(tip2, analysis.tip_position(model, fresh_state), rtol=0, atol=1e-6 * L)
    assert np.linalg.norm(tip2 - tip1) > 0.05 * L
    # attracting pose (the field at the tip points at the magnet): the body force pulls the rod further
    torque_only = wr.SolverImplicit(model, terms=default_terms(model, control, gradient_force=False))
    state_t = model.state()
    assert torque_only.relax(state_t, control).converged
    assert tip2[1] < analysis.tip_position(model, state_t)[1] - 0.01 * L


def test_lagged_torque_only_term_is_the_torque_only_model():
    """MagneticTorqueTerm (B frozen at the current midpoints) has exactly the gradient of the full
    magnetic term minus its body force −½V(∇B)ᵀm per node, computed here on the host (1e-12 of the
    largest entry), MagneticTerm(gradient_force=False) delegates to it, its energy is consistent with that gradient under central differences
    (frozen B: 1e-7 as above), and a cantilever relaxes with it to the torque-only equilibrium
    (residual of the core torque-only gradient ≤ the solver tolerance 1e-8 E·I/L², i.e. ≤ 1e-8
    · E·I/L² in force units) — the energy-based solver cannot accept the core torque-only term's
    steps in a non-uniform field, which is not conservative."""
    spec = CantileverSpec(segments=12)
    model = cantilever_model(spec)
    L = spec.length
    dip = mg.DipoleField([0.0, -14.0, 3.0], [L, -0.07, 0.01])
    control = model.control(dip)
    rng = np.random.default_rng(12)
    d = rng.normal(size=model.dof_count) * 2e-3 * L
    d[3::4] = rng.normal(size=len(d[3::4])) * 0.2
    d[model.dof_fixed_np == 1] = 0.0
    state = checks.displaced(model, model.state(), control, d)
    elastic = [StretchTerm(), BendTwistTerm()]
    lagged = elastic + [MagneticTorqueTerm()]
    core = elastic + [MagneticTerm(gradient_force=False)]  # delegates to the lagged term
    _, g_lag, _ = checks.evaluate(model, state, control, lagged, hessian=False)
    _, g_core, _ = checks.evaluate(model, state, control, core, hessian=False)
    # independent: the full model's gradient minus the body force −½ V (∇B)ᵀm on each edge's nodes
    _, g_full, _ = checks.evaluate(model, state, control, elastic + [MagneticTerm()], hessian=False)
    d1, d2, t = analysis.material_frames(model, state)
    mag = model.magnetization.numpy()
    m = (mag[:, 0:1] * d1 + mag[:, 1:2] * d2 + mag[:, 2:3] * t) * model.volume.numpy()[:, None]
    x = state.x.numpy()
    _, grads = mg.field_at(dip, 0.5 * (x[:-1] + x[1:]))
    half = -0.5 * np.einsum("eji,ej->ei", grads, m)  # ∂U/∂x̄ / 2 per node
    node_dof = model.node_dof.numpy()
    g_force = np.zeros(model.dof_count)
    for e in range(model.edge_count):
        for node in (e, e + 1):
            g_force[node_dof[node]:node_dof[node] + 3] += half[e]
    free = model.dof_fixed_np == 0
    scale = np.abs(g_core[free]).max()
    np.testing.assert_allclose(g_lag[free], g_core[free], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(g_lag[free], (g_full - g_force)[free], rtol=0, atol=1e-12 * scale)
    g_fd = checks.finite_difference_gradient(model, state, control, lagged)  # energy() keeps B frozen
    np.testing.assert_allclose(g_fd[free], g_lag[free], rtol=0, atol=1e-7 * scale)
    state = model.state()
    result = wr.SolverImplicit(model, terms=lagged).relax(state, control)
    assert result.converged
    _, g_end, _ = checks.evaluate(model, state, control, core, hessian=False)
    force_scale = spec.bending_stiffness / L**2
    positions = np.ones(model.dof_count, bool)
    positions[model.edge_dof.numpy()] = False
    assert np.abs(g_end[free & positions]).max() <= 1e-8 * force_scale * 1.0001


def test_magnet_deflection_scene_quantifies_the_body_force(tmp_path):
    """scenes.magnet_deflection (coarse: N = 16, two distances, dipole field): every relaxation
    converges, and in the attracting pose the body force adds deflection toward the magnet at
    both distances (Sec. 4.3), more at the nearer one (the force grows as r⁻⁴, the torque as r⁻³)."""
    import json

    from scenes.magnet_deflection import main

    out = tmp_path / "md.json"
    assert main(["--segments", "16", "--distances", "0.08", "0.15", "--field-model", "dipole", "--quiet",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["results"]
    gain = [r["full"]["tip_toward_magnet_over_L"] - r["torque_only"]["tip_toward_magnet_over_L"] for r in rows]
    assert all(r["full"]["converged"] and r["torque_only"]["converged"] for r in rows)
    assert gain[0] > gain[1] > 0.0


def test_rotating_field_scene_snaps_past_180_degrees(tmp_path):
    """scenes.rotating_field (coarse: N = 12, 30° steps, planar): converged everywhere; the forward
    sweep follows the closed-form branch up to 180° (error ≤ 0.5°: N = 12 discretisation,
    O(h²) ≈ 0.1°) and snaps through on the first step past 180° (circular rod: the branch is a
    saddle there, see the scene's docstring), the backward sweep on the first step below."""
    import json

    from scenes.rotating_field import main

    out = tmp_path / "rf.json"
    assert main(["--segments", "12", "--step-deg", "30", "--case", "planar", "--quiet", "--json", str(out)]) == 0
    case = json.loads(out.read_text())["cases"]["planar"]
    assert case["analytic"]["max_error_deg"] < 0.5
    assert [s["field_angle_from_deg"] for s in case["forward"]["snaps"]] == [180.0]
    assert [s["field_angle_from_deg"] for s in case["backward"]["snaps"]] == [180.0]


def test_free_rod_first_explicit_step_accelerates_at_net_force_over_mass():
    """One step of the explicit solver from rest (SolverExplicit: FIRE; its first step from v = 0
    is plain symplectic Euler, v₁ = Δt f/m, x₁ = x₀ + Δt v₁) moves the centre of mass of a free
    magnetised rod by Δt² F_net/m_total, F_net the assembled net force, i.e. the initial
    acceleration is F_net/m_total. Exact up to the round-off of x + Δx: 10 ε L/Δt² in m/s²
    (Δx ~ 1e-12 m against positions ~ L)."""
    solvers = pytest.importorskip("warp_rods.solvers")
    if not hasattr(solvers, "SolverExplicit"):
        pytest.skip("no explicit solver")
    p = np.array([0.03, -0.05, 0.01])
    dip = mg.DipoleField(MAGNET_MOMENT, p)
    model = free_rod(20, [0.0, 0.0, 0.0], [1.0, 0.2, -0.1])
    state = model.state()
    control = model.control(dip)
    _, g, _ = checks.evaluate(model, state, control, hessian=False)
    f_net = -np.array([g[d : d + 3] for d in model.node_dof.numpy()]).sum(axis=0)
    mass = model.node_mass.numpy()
    solver = solvers.SolverExplicit(model, use_graph=False)
    # the state relax() sets up before its first step (solvers/explicit.py), then a single step
    solver.vel.zero_()
    solver.status.zero_()
    solver.active.fill_(1)
    solver.positive_steps.zero_()
    solver.alpha.fill_(0.1)
    solver.dt.assign(0.1 * solver.dt_max_np)
    x0 = state.x.numpy().copy()
    solver.step(state, control)
    dt = float(solver.dt.numpy()[0])  # the step used (FIRE halves it on the first, power-free step)
    dx_cm = (mass[:, None] * (state.x.numpy() - x0)).sum(axis=0) / mass.sum()
    round_off = 10 * np.finfo(float).eps * LENGTH / dt**2
    np.testing.assert_allclose(dx_cm / dt**2, f_net / mass.sum(), rtol=1e-12, atol=round_off)
    assert np.linalg.norm(f_net / mass.sum()) > 1e4 * round_off  # the check is sharp

"""Relaxation: buckling (eqs. 56–59), twist against a closed-form torsion case, rotational
invariance, dissipation of accepted steps, honest statuses."""

import math

import numpy as np
import pytest

import analytic
import warp_rods as wr
from _helpers import relax_planar, tip_data
from warp_rods import analysis
from warp_rods.analysis import checks
from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field
from warp_rods.solvers import CONVERGED, NOT_CONVERGED
from warp_rods.analysis.stability import critical_field_scale


def test_eigen_critical_load_matches_euler_buckling():
    """Linear stability of the straight rod in an antiparallel field: Λ_cr = π²/4 (eq. 58).
    Discretisation error O(h²) ≈ 1e-4 at N = 100, tolerance 0.2 % (the issue's)."""
    spec = CantileverSpec(segments=100)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, math.pi, 1.0))
    s = critical_field_scale(model, model.state(), control)
    assert abs(s / analytic.critical_load() - 1.0) < 2e-3


def test_post_buckling_branch_and_onset():
    """Exactly antiparallel field, no seeded imperfection: below Λ_cr the rod stays straight and is
    reported stable; above it the solver leaves the unstable straight state along negative
    curvature and lands on the buckled branch (tip angles within 0.05° of eq. 56); the onset
    extrapolated from the branch (θ_L² linear in Λ near Λ_cr) is within 1 % of π²/4."""
    spec = CantileverSpec(segments=100)
    loads = np.array([2.0, 2.4, 2.6, 2.8, 3.0, 5.0, 10.0, 20.0, 30.0])
    model, state, control, result = relax_planar(spec, math.pi, loads)
    assert result.converged, result.summary()
    angle, _ = tip_data(model, state, spec)
    theta = np.abs(angle)  # deflection from +x, in either sense
    ref = np.array([analytic.tip_angle(math.pi, lam) for lam in loads])
    assert np.all(theta[loads < 2.4674] < 1e-10)
    assert np.all(result.escapes[loads > 2.4674] >= 1)
    np.testing.assert_allclose(np.degrees(theta[loads > 2.5]), np.degrees(ref[loads > 2.5]), atol=0.05)
    # θ_L² ≈ c (Λ − Λ_cr) just above onset: extrapolate from Λ = 2.6, 2.8
    l1, l2 = 2.6, 2.8
    t1, t2 = theta[loads == l1][0] ** 2, theta[loads == l2][0] ** 2
    onset = l1 - t1 * (l2 - l1) / (t2 - t1)
    assert abs(onset / analytic.critical_load() - 1.0) < 1e-2


def test_twist_matches_closed_form_torsion():
    """Transverse magnetisation (along d1) and a field in the cross-section plane: the torque m×B
    is axial, the rod stays straight and twists by ψ(s) with GJ ψ'' + MBA sin(β − ψ) = 0,
    ψ(0) = 0, ψ'(L) = 0 — the elastica equation with Λ_t = MBAL²/(GJ), so ψ(L) is eq. 41's θ_L.
    Tolerance 0.01° as for bending (same second-order clamp treatment)."""
    spec = CantileverSpec(segments=100, magnetization_dir=(1.0, 0.0, 0.0))
    model = cantilever_model(spec)
    gj = spec.youngs_modulus / (2 * 1.5) * spec.section().torsion_constant
    area = spec.section().area
    for beta, lam_t in [(math.radians(90), 2.0), (math.radians(150), 5.0)]:
        b = lam_t * gj / (spec.magnetization * area * spec.length**2)
        # d1 = +y at the base; β measured about +x from d1 toward d2 = +z
        field = wr.UniformField([0.0, b * math.cos(beta), b * math.sin(beta)])
        control = model.control(field)
        state = model.state()
        result = wr.SolverImplicit(model).relax(state, control)
        assert result.converged
        d1, d2, t = analysis.material_frames(model, state)
        psi = math.atan2(d1[-1, 2], d1[-1, 1])
        expected = analytic.tip_angle(beta, lam_t)
        assert abs(math.degrees(psi - expected)) < 0.01
        x = state.x.numpy()
        assert np.max(np.abs(x[:, 1:])) < 1e-12 * spec.length + 1e-15


def test_rotational_invariance_out_of_plane():
    """Rotating the field about the rod axis (+x) by α rotates the solution by α (circular
    section, axial magnetisation): tip positions agree to 1e-10 L."""
    spec = CantileverSpec(segments=60)
    phi, lam = math.radians(120), 8.0
    _, state0, _, _ = relax_planar(spec, phi, lam)
    tip0 = state0.x.numpy()[-1]
    alpha = 0.7
    model = cantilever_model(spec)
    b = spec.field_for_load(lam)
    field = wr.UniformField([b * math.cos(phi), b * math.sin(phi) * math.cos(alpha), b * math.sin(phi) * math.sin(alpha)])
    state = model.state()
    result = wr.SolverImplicit(model).relax(state, model.control(field))
    assert result.converged
    ca, sa = math.cos(alpha), math.sin(alpha)
    rot = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    np.testing.assert_allclose(state.x.numpy()[-1], rot @ tip0, atol=1e-10 * spec.length)


def test_accepted_steps_never_increase_energy():
    """Dissipation: along the damped pseudo-time iteration the energy of the committed state is
    non-increasing (to its round-off, 64 ε Σ|E_i|)."""
    spec = CantileverSpec(segments=50)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, math.radians(170), 20.0))
    state = model.state()
    solver = wr.SolverImplicit(model)
    solver.prepare(state, control)
    energies = []
    for _ in range(40):
        solver.step(state, control)
        energies.append(checks.energy(model, state, control)[0])
        if solver.status.numpy()[0] != 0:
            break
    assert solver.status.numpy()[0] == CONVERGED
    e = np.array(energies)
    scale = 64 * np.finfo(float).eps * np.max(np.abs(e)) * 10
    assert np.all(np.diff(e) <= scale)
    assert e[-1] < e[0]


def _buckling_beam_at(load, warm_from=0.98):
    """The Fig. 8 beam (scenes.buckling) warm-started from the straight equilibrium at
    ``warm_from``·π²/4, as the scene's sweep does, then relaxed at ``load``."""
    from scenes.buckling import beam_spec

    spec = beam_spec(100)
    model = cantilever_model(spec)
    field = planar_field(spec, math.pi, warm_from * analytic.critical_load())
    control = model.control(field)
    solver = wr.SolverImplicit(model, tolerance=1e-8)
    state = model.state()
    assert solver.relax(state, control).converged
    field.set(planar_field(spec, math.pi, load).values)
    result = solver.relax(state, control)
    t = state.tangent.numpy()[-1]
    return model, spec, result, abs(math.atan2(t[1], t[0]))


@pytest.mark.parametrize("offset", [-1e-6, 0.0, 1e-6])
def test_pitchfork_converges_to_the_buckled_amplitude(offset):
    """At Λ = π²/4 (1 + offset), 2e-5 above the discrete critical load Λ_h (N = 100), the
    equilibrium is nearly degenerate (H almost singular, quartic energy along the buckling mode).
    The solver must converge to tolerance on the buckled branch: θ_L² = c (Λ − Λ_h), c from the
    closed form (eq. 56) near onset, Λ_h the discrete critical load from linear stability. Measured
    agreement 2.5e-4 (c differs from the discrete slope by O(h²) and O(Λ − Λ_h)); tolerance 2e-3.
    Catches: the probe's Newton correction at a near-singular H overshooting the tolerance and
    ending NOT_CONVERGED (the scene's exit 1 at Λ = π²/4), and the residual test alone accepting
    a state 25 % short of the amplitude (what happened at 1 + 1e-6 with a residual of 8e-9)."""
    lam = analytic.critical_load() * (1.0 + offset)
    model, spec, result, theta = _buckling_beam_at(lam)
    assert result.converged, (result.status, result.residual, result.iterations)
    assert result.residual[0] <= result.tolerance[0]
    lam_h = critical_field_scale(model, model.state(), model.control(planar_field(spec, math.pi, 1.0)))
    d = 1e-3
    c = analytic.tip_angle(math.pi, analytic.critical_load() * (1 + d)) ** 2 / (analytic.critical_load() * d)
    assert lam > lam_h
    assert abs(theta / math.sqrt(c * (lam - lam_h)) - 1.0) < 2e-3, theta


def test_at_the_discrete_critical_load_the_straight_rod_is_kept():
    """At Λ_h itself (H singular at the straight state, the bifurcation point) the straight rod
    is an exact equilibrium: reported converged (marginally stable: no energy decrease along the
    null direction), residual within tolerance, tip angle 0 to round-off; 1e-6 above Λ_h it
    buckles to θ_L = √(c·1e-6·Λ_h) within 1 % (the quartic model's slope, measured 5e-4).
    Catches an escape that leaves a marginal equilibrium by a round-off energy "decrease", and a
    solver that stops on the residual at the straight state where it is unstable."""
    from scenes.buckling import beam_spec

    spec = beam_spec(100)
    model = cantilever_model(spec)
    lam_h = critical_field_scale(model, model.state(), model.control(planar_field(spec, math.pi, 1.0)))
    _, _, result, theta = _buckling_beam_at(lam_h)
    assert result.converged and result.residual[0] <= result.tolerance[0]
    assert theta < 1e-12
    _, _, result, theta = _buckling_beam_at(lam_h * (1 + 1e-6))
    assert result.converged and result.escapes[0] >= 1
    d = 1e-3
    c = analytic.tip_angle(math.pi, analytic.critical_load() * (1 + d)) ** 2 / (analytic.critical_load() * d)
    assert abs(theta / math.sqrt(c * 1e-6 * lam_h) - 1.0) < 1e-2, theta


def test_iteration_cap_at_a_pitchfork_says_the_hessian_is_singular():
    """Stopped by the cap (7 iterations) while the residual is within tolerance but the Newton
    decrement is not (near-singular H at Λ = π²/4 (1 + 1e-6)): the status is SINGULAR, not a bare
    NOT_CONVERGED, and raise_if_failed names it. Catches a cap that silently reports the state
    converged (its residual is below tolerance) or gives no reason."""
    from scenes.buckling import beam_spec
    from warp_rods.solvers import SINGULAR

    spec = beam_spec(100)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, math.pi, analytic.critical_load() * (1 + 1e-6)))
    result = wr.SolverImplicit(model, max_iterations=7).relax(model.state(), control)
    assert result.status_codes[0] == SINGULAR, result.status
    assert result.residual[0] <= result.tolerance[0] and not result.converged
    with pytest.raises(RuntimeError, match="singular Hessian"):
        result.raise_if_failed()


def test_iteration_cap_reports_not_converged():
    spec = CantileverSpec(segments=40)
    model, state, control, result = relax_planar(spec, math.radians(135), 10.0, max_iterations=2)
    assert result.status_codes[0] == NOT_CONVERGED
    assert not result.converged
    assert result.residual[0] > result.tolerance[0]
    assert np.all(np.isfinite(state.x.numpy()))
    with pytest.raises(RuntimeError, match="did not converge"):
        result.raise_if_failed()


def test_batch_rods_are_independent():
    """A batch gives each rod the same answer as solving it alone (to 1e-12 L)."""
    spec = CantileverSpec(segments=30)
    phis = np.radians([20.0, 100.0, 175.0])
    loads = np.array([1.0, 6.0, 12.0])
    model, state, control, result = relax_planar(spec, phis, loads)
    assert result.converged
    _, tips = tip_data(model, state, spec)
    for k in range(3):
        m1, s1, c1, r1 = relax_planar(spec, phis[k], loads[k])
        _, tip1 = tip_data(m1, s1, spec)
        np.testing.assert_allclose(tips[k], tip1[0], atol=1e-12)


def test_explicit_fire_reaches_the_same_equilibrium():
    """The explicit FIRE baseline and the implicit solver relax to the same discrete equilibrium:
    both stop at residual 1e-8, so tip positions agree to ~1e-8 L (tolerance 1e-7 L)."""
    spec = CantileverSpec(segments=12)
    model, state, control, result = relax_planar(spec, math.radians(120), 6.0)
    assert result.converged
    model2 = cantilever_model(spec)
    control2 = model2.control(planar_field(spec, math.radians(120), 6.0))
    state2 = model2.state()
    r2 = wr.SolverExplicit(model2).relax(state2, control2, max_steps=200_000)
    assert r2.converged, r2.summary()
    assert r2.iterations[0] > 100 * result.iterations[0]  # why the implicit solver exists
    np.testing.assert_allclose(state2.x.numpy(), state.x.numpy(), atol=1e-7 * spec.length)


def test_gravity_cantilever_matches_euler_bernoulli():
    """A stiff cantilever under its own weight: tip deflection qL⁴/(8EI), q = ρAg (linear beam
    theory). Deflection 1e-4 L, so the geometric nonlinearity is ~1e-8 relative; tolerance 1e-3
    covers the O(h²) discretisation error at N = 40 (≈ 2e-4 relative)."""
    b = wr.RodBuilder()
    b.set_gravity((0.0, -9.81, 0.0))
    sec = wr.CircularSection(1e-3)
    e_mod, rho, length = 2e9, 1000.0, 0.05
    b.add_rod(length=length, segments=40, section=sec, youngs_modulus=e_mod, density=rho)
    model = b.finalize()
    state = model.state()
    result = wr.SolverImplicit(model).relax(state, model.control())
    assert result.converged
    q = rho * sec.area * 9.81
    expected = q * length**4 / (8 * e_mod * sec.second_moments[1])
    tip = state.x.numpy()[-1]
    assert 1e-5 < expected / length < 1e-3
    assert abs(-tip[1] / expected - 1.0) < 1e-3


def test_prescribed_base_motion_moves_the_rod_rigidly():
    """With no load, moving and rotating the clamp (Control.set_base_pose) carries the straight rod
    with it: every node at base + s·t_new to 1e-12 L."""
    spec = CantileverSpec(segments=20)
    model = cantilever_model(spec)
    control = model.control()
    state = model.state()
    ang = math.radians(30.0)
    c, s = math.cos(ang), math.sin(ang)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    frame = rz @ model.base_frame_np[0]
    base = np.array([0.01, -0.002, 0.003])
    control.set_base_pose([base], [frame])
    result = wr.SolverImplicit(model).relax(state, control)
    assert result.converged
    s_nodes = np.linspace(0.0, spec.length, 21)
    expected = base + np.outer(s_nodes, frame[:, 2])
    np.testing.assert_allclose(state.x.numpy(), expected, atol=1e-12 * spec.length)


def test_pinned_tip_stays_put():
    """A clamped rod with its tip node pinned (propped cantilever) under gravity: the pin holds
    exactly and the relaxation converges."""
    b = wr.RodBuilder()
    b.set_gravity((0.0, -9.81, 0.0))
    b.add_rod(length=0.05, segments=30, section=wr.CircularSection(1e-3), youngs_modulus=1e6, pinned_nodes=[30])
    model = b.finalize()
    state = model.state()
    x0 = state.x.numpy()[-1].copy()
    result = wr.SolverImplicit(model).relax(state, model.control())
    assert result.converged
    np.testing.assert_array_equal(state.x.numpy()[-1], x0)
    assert state.x.numpy()[15, 1] < 0.0


def test_relax_parallel_matches_one_batch():
    """Shards relaxed in threads (relax_parallel) give bit-for-bit the rods of one batch: the
    per-rod arithmetic does not depend on how rods are grouped."""
    rng = np.random.default_rng(3)
    phis, loads = np.radians(rng.uniform(20, 180, 6)), rng.uniform(1, 15, 6)
    spec = CantileverSpec(segments=20)
    builder = wr.RodBuilder()
    for _ in range(6):
        builder.add_rod(length=spec.length, segments=20, section=spec.section(), youngs_modulus=spec.youngs_modulus,
                        magnetization=(0, 0, spec.magnetization))
    shards = builder.finalize_shards(2)
    assert [m.rod_count for m in shards] == [3, 3]
    jobs = []
    for k, m in enumerate(shards):
        control = m.control(planar_field(spec, phis[3 * k:3 * k + 3], loads[3 * k:3 * k + 3]))
        jobs.append((wr.SolverImplicit(m), m.state(), control))
    results = wr.relax_parallel(jobs)
    assert all(r.converged for r in results)
    whole, state, control, result = relax_planar(spec, phis, loads)
    x = state.x.numpy()
    np.testing.assert_array_equal(np.concatenate([j[1].x.numpy() for j in jobs]), x)
    with pytest.raises(ValueError, match="one model per job"):
        wr.relax_parallel([jobs[0], jobs[0]])


def test_heterogeneous_batch_matches_single_solves():
    """One model holding rods with different N, sections, moduli, magnetisations, rest curvature
    and fields: each rod's equilibrium equals its own single-rod solve (to 1e-10 L)."""
    rods = [
        dict(length=0.02, segments=15, section=wr.CircularSection(0.3e-3), youngs_modulus=1e6,
             magnetization=(0, 0, 1e5)),
        dict(length=0.03, segments=28, section=wr.RectangularSection(1e-3, 0.4e-3), youngs_modulus=3e6,
             magnetization=(2e4, 0, 8e4), rest_curvature=(0.0, 20.0)),
        dict(length=0.015, segments=9, section=wr.CircularSection(0.2e-3), youngs_modulus=5e5,
             magnetization=(0, 1e5, 0), clamped=True),
    ]
    fields = np.array([[0.0, 4e-3, 1e-3], [-2e-3, 1e-3, 3e-3], [1e-3, 0.0, -5e-3]])
    b = wr.RodBuilder()
    for r in rods:
        b.add_rod(**r)
    model = b.finalize()
    state = model.state()
    result = wr.SolverImplicit(model).relax(state, model.control(wr.UniformField(fields, 3)))
    assert result.converged, result.summary()
    for k, r in enumerate(rods):
        b1 = wr.RodBuilder()
        b1.add_rod(**r)
        m1 = b1.finalize()
        s1 = m1.state()
        assert wr.SolverImplicit(m1).relax(s1, m1.control(wr.UniformField(fields[k]))).converged
        np.testing.assert_allclose(state.x.numpy()[model.rod_slice(k)], s1.x.numpy(), atol=1e-10 * r["length"])


def test_free_rod_aligns_without_drifting():
    """An unclamped axially magnetised rod in a uniform field: no net force, so it turns to align
    with B about a fixed centroid (the re-centred retraction; 1e-9 L)."""
    b = wr.RodBuilder()
    b.add_rod(length=0.02, segments=20, section=wr.CircularSection(0.3e-3), youngs_modulus=1e6,
              magnetization=(0, 0, 1e5), clamped=False)
    model = b.finalize()
    state = model.state()
    c0 = state.x.numpy().mean(axis=0).copy()
    result = wr.SolverImplicit(model).relax(state, model.control(wr.UniformField([0.0, 5e-3, 0.0])))
    assert result.converged
    x = state.x.numpy()
    assert np.linalg.norm(x.mean(axis=0) - c0) < 1e-9 * 0.02
    np.testing.assert_allclose(np.abs(state.tangent.numpy()[:, 1]), 1.0, atol=1e-8)


def test_graph_is_recorded_again_when_terms_change():
    """Relaxing again replays the recorded graph; changing solver.terms (or the control) records a
    new one instead of replaying a stale graph."""
    spec = CantileverSpec(segments=20)
    model = cantilever_model(spec)
    control = model.control(planar_field(spec, math.radians(135), 10.0))
    solver = wr.SolverImplicit(model)
    state = model.state()
    assert solver.relax(state, control).converged
    captures = solver.graph_captures
    assert solver.relax(state, control).converged
    assert solver.graph_captures == captures  # the same control and terms replay the recorded graph
    bent = state.x.numpy()[-1].copy()
    from warp_rods.terms.bend_twist import BendTwistTerm
    from warp_rods.terms.stretch import StretchTerm

    solver.terms = [StretchTerm(), BendTwistTerm()]  # no field any more: the rod must straighten
    result = solver.relax(state, control)
    assert result.converged
    assert solver.graph_captures == captures + 1
    np.testing.assert_allclose(state.x.numpy()[-1], [spec.length, 0.0, 0.0], atol=1e-9 * spec.length)
    assert np.linalg.norm(bent - state.x.numpy()[-1]) > 0.1 * spec.length


def test_field_on_another_device_is_refused():
    import warp as wp

    model = cantilever_model(CantileverSpec(segments=5))

    class OtherDevice:
        rod_count = 1
        device = "cuda:0"

    if any(d.alias.startswith("cuda") for d in wp.get_devices()):
        pytest.skip("a CUDA device exists here")
    with pytest.raises(ValueError, match="device"):
        model.control(OtherDevice())

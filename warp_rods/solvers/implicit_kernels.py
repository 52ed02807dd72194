"""The implicit solver's per-rod kernels (:mod:`warp_rods.solvers.implicit`): choosing each rod's
mode, accepting or rejecting its step (gain ratio, μ update), its status, the escape along negative
curvature and the terms' step limits. One thread per rod."""

from __future__ import annotations

import warp as wp

from .._types import f64
from ..rod.linalg import MODE_IDLE, MODE_PROBE, MODE_STEP

wp.set_module_options({"enable_backward": False})

#: Smallest μ_start/μ0 of a warm start (initial residual ≪ the largest this solver has started from).
WARM_MU_RATIO = wp.constant(f64(0.01))


@wp.kernel
def choose_mode_kernel(
    status: wp.array(dtype=wp.int32),
    residual: wp.array(dtype=f64),
    tolerance: wp.array(dtype=f64),
    energy: wp.array(dtype=f64),
    rod_iterations: wp.array(dtype=wp.int32),
    mu0: f64,
    residual_start: wp.array(dtype=f64),
    indefinite_residual: f64,
    # outputs
    mode: wp.array(dtype=wp.int32),
    mu: wp.array(dtype=f64),
    residual_reference: wp.array(dtype=f64),
    corrected: wp.array(dtype=wp.int32),
    singular: wp.array(dtype=wp.int32),
    definite: wp.array(dtype=wp.int32),
    energy_trial: wp.array(dtype=f64),
    energy_trial_abs: wp.array(dtype=f64),
):
    rod = wp.tid()
    definite[rod] = 0
    # the trial's energy sums start here (two launches fewer per iteration)
    energy_trial[rod] = f64(0.0)
    energy_trial_abs[rod] = f64(0.0)
    if status[rod] != 0:
        mode[rod] = MODE_IDLE
        return
    if rod_iterations[rod] == 0:
        # warm start: μ0 scaled by how far this start is from equilibrium compared with the
        # largest start this solver has relaxed the rod from (a small field change after a full
        # solve starts near Newton: 4 iterations instead of 6), never below μ0/100
        r = residual[rod]
        if wp.isfinite(r):
            ref = wp.max(residual_reference[rod], r)
            residual_reference[rod] = ref
            if ref > f64(0.0):
                mu[rod] = mu0 * wp.max(wp.min(r / ref, f64(1.0)), WARM_MU_RATIO)
    if residual[rod] <= tolerance[rod] and corrected[rod] != 2:
        mode[rod] = MODE_PROBE
    else:
        # above tolerance, or within it where the last probe's Newton correction still had a
        # decrement above the threshold but raised the energy (a nearly singular H at a
        # pitchfork: quartic energy along the soft mode): a damped step
        if residual[rod] > tolerance[rod]:
            corrected[rod] = 0
            singular[rod] = 0
        mode[rod] = MODE_STEP
        # the step must come from a positive definite H + μD (accept_kernel rejects an indefinite
        # one) unless the residual is far above the rod's initial one (a damaged state): then the
        # factorisation raises μ itself (ldlt_step_kernel)
        start = residual_start[rod]
        if rod_iterations[rod] == 0:
            start = residual[rod]
        if not (residual[rod] > indefinite_residual * start):
            definite[rod] = 1


#: Smallest fraction of a damped Newton step that counts as a step (a term's step filter can
#: cut it to 0): below it the step is rejected (μ ← μ·ν), so μ grows and the next step is shorter.
MIN_STEP_FRACTION = wp.constant(f64(1.0e-12))
#: A step a term cut below half is a trust-region shrink (μ ← μ/a) only where its gain ratio is at
#: most this (the classic trust-region threshold: the quadratic model was poor even on the part of
#: the step that was taken); otherwise μ follows Nielsen's rule on ρ like any accepted step. Shrinking
#: on every cut (ρ regardless) ratcheted μ up (×1/a, ~20× per cut step, against ×1/10 per full
#: step): a rod's base moved 10 mm onto a thin plate ended at residual 7e3 after 300 iterations
#: (200 iterations to converge with this rule) and the ratio-1e8 wall cell took 178 iterations
#: instead of 30.
TRUST_SHRINK_RHO = wp.constant(f64(0.25))


@wp.kernel
def accept_kernel(
    mode: wp.array(dtype=wp.int32),
    energy: wp.array(dtype=f64),
    energy_abs: wp.array(dtype=f64),
    energy_trial: wp.array(dtype=f64),
    g_dot_delta: wp.array(dtype=f64),
    delta_d_delta: wp.array(dtype=f64),
    negative_pivots: wp.array(dtype=wp.int32),
    scale: wp.array(dtype=f64),
    mu_max: f64,
    mu_min: f64,
    residual: wp.array(dtype=f64),
    indefinite_residual: f64,
    mu_shrink: f64,
    tolerance: wp.array(dtype=f64),
    energy_scale: wp.array(dtype=f64),
    decrement_tolerance: f64,
    # outputs
    residual_start: wp.array(dtype=f64),
    mu: wp.array(dtype=f64),
    nu: wp.array(dtype=f64),
    step_scale: wp.array(dtype=f64),
    accepted: wp.array(dtype=wp.int32),
    status: wp.array(dtype=wp.int32),
    rod_iterations: wp.array(dtype=wp.int32),
    escapes: wp.array(dtype=wp.int32),
    corrected: wp.array(dtype=wp.int32),
    singular: wp.array(dtype=wp.int32),
):
    rod = wp.tid()
    m = mode[rod]
    accepted[rod] = 0
    if m == MODE_IDLE:
        return
    if rod_iterations[rod] == 0:
        residual_start[rod] = residual[rod]
    rod_iterations[rod] = rod_iterations[rod] + 1
    e0 = energy[rod]
    e1 = energy_trial[rod]
    tol_e = f64(64.0 * 2.220446049250313e-16) * energy_abs[rod]
    if m == MODE_PROBE:
        if negative_pivots[rod] == 0:
            # stable stationary point: keep the Newton correction δ = −H⁻¹g this probe already
            # computed (its trial state and energy exist), unless it raised the energy beyond
            # round-off. For tiny loads, whose initial residual is already below the absolute
            # tolerance, this one step is what makes the shape right.
            # Newton decrement gᵀH⁻¹g in units of the rod's energy scale: the energy-norm distance
            # to the equilibrium. A residual within tolerance bounds it only where H is well
            # conditioned; near a pitchfork (H nearly singular) a state 25 % short of the buckled
            # amplitude has a residual below 1e-8, so the decrement is tested as well.
            dec = -g_dot_delta[rod]
            far = dec > wp.max(tol_e, decrement_tolerance * tolerance[rod] * tolerance[rod] * energy_scale[rod])
            if far:
                singular[rod] = 1  # reported if the cap stops the rod before the decrement test passes
            if wp.isfinite(e1) and e1 <= e0 + tol_e:
                accepted[rod] = 1
                if far:
                    # the corrected state is not known to be close: probe again there (or, if its
                    # residual left the tolerance, damped steps go on)
                    corrected[rod] = 1
                    return
            elif far:
                # Newton's step overshoots along the soft mode (raised the energy): damped steps
                corrected[rod] = 2
                return
            status[rod] = 1  # converged at a stable equilibrium
            return
        # escape along negative curvature: accept any energy decrease, else halve the step
        if wp.isfinite(e1) and e1 < e0 - tol_e:
            accepted[rod] = 1
            escapes[rod] = escapes[rod] + 1
            mu[rod] = wp.max(mu[rod], f64(1.0e-3))
        else:
            step_scale[rod] = step_scale[rod] * f64(0.5)
            if step_scale[rod] < f64(1.0) / f64(64.0):
                # no energy decrease along the non-positive pivot's direction down to displacements
                # of L/1280: a zero mode (a symmetry, e.g. rotation about an axial field) or a
                # pivot that is negative by round-off only. The state is marginally stable.
                status[rod] = 1
        return
    ok = wp.isfinite(e1)
    if negative_pivots[rod] != 0 and not (residual[rod] > indefinite_residual * residual_start[rod]):
        ok = False
    rho = f64(-1.0)
    if ok:
        # decrease predicted by the quadratic model for the step a·δ, (H + μD)δ = −g; a < 1 when a
        # term limited the step (a contact sample would reach a wall): −(a − a²/2) g·δ + a²/2 μ δᵀDδ
        a = scale[rod]
        pred = -(a - f64(0.5) * a * a) * g_dot_delta[rod] + f64(0.5) * a * a * mu[rod] * delta_d_delta[rod]
        actual = e0 - e1
        if negative_pivots[rod] != 0 and not (pred > tol_e):
            # H + μD indefinite and no predicted decrease: the step is not a model minimiser
            rho = f64(-1.0)
        elif pred <= tol_e:
            # the model predicts a change below the round-off of E: Newton regime, accept
            # unless the energy rose measurably
            if actual >= -tol_e:
                rho = f64(1.0)
        else:
            rho = actual / pred
    if ok and scale[rod] < MIN_STEP_FRACTION:
        ok = False  # a term cut the step to (almost) nothing: no progress, a rejected step
    if ok and rho > f64(0.0):
        accepted[rod] = 1
        if corrected[rod] == 2:
            corrected[rod] = 0  # a damped step below tolerance taken: probe again
        nu[rod] = f64(2.0)
        if scale[rod] >= f64(0.5) or rho > TRUST_SHRINK_RHO:
            # Nielsen's rule on the gain ratio of the step taken, cut by a term or not: a
            # collision cut is a feasibility limit (the wall), not a sign that the model is poor
            c = f64(2.0) * rho - f64(1.0)
            mu[rod] = wp.max(mu[rod] * wp.max(mu_shrink, f64(1.0) - c * c * c), mu_min)
        else:
            # a term (the collision check) cut the step to a < 1/2 AND the model was poor even on
            # the part taken (0 < ρ ≤ 1/4): a trust-region shrink to that part. Where μD dominates
            # H the step is ∝ 1/μ, so μ/a makes the next step about as long as the part that was
            # taken; at least doubled
            mu[rod] = wp.max(mu[rod], mu_min) / wp.min(wp.max(scale[rod], MIN_STEP_FRACTION), f64(0.5))
    else:
        mu[rod] = mu[rod] * nu[rod]
        nu[rod] = nu[rod] * f64(2.0)
        if mu[rod] > mu_max:
            status[rod] = 4  # the pseudo-time step collapsed: failed


@wp.kernel
def status_active_kernel(status: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
    rod = wp.tid()
    if status[rod] == 0:
        active[rod] = 1
    else:
        active[rod] = 0


@wp.kernel
def init_rods_kernel(
    energy: wp.array(dtype=f64),
    tolerance_in: wp.array(dtype=f64),
    mu0: f64,
    # outputs
    status: wp.array(dtype=wp.int32),
    mu: wp.array(dtype=f64),
    nu: wp.array(dtype=f64),
    step_scale: wp.array(dtype=f64),
    rod_iterations: wp.array(dtype=wp.int32),
    escapes: wp.array(dtype=wp.int32),
    tolerance: wp.array(dtype=f64),
    corrected: wp.array(dtype=wp.int32),
    singular: wp.array(dtype=wp.int32),
):
    rod = wp.tid()
    status[rod] = 0
    corrected[rod] = 0
    singular[rod] = 0
    if not wp.isfinite(energy[rod]):
        status[rod] = 3  # diverged: the initial state is not finite
    mu[rod] = mu0
    nu[rod] = f64(2.0)
    step_scale[rod] = f64(1.0)
    rod_iterations[rod] = 0
    escapes[rod] = 0
    tolerance[rod] = tolerance_in[rod]


@wp.kernel
def escape_scale_kernel(
    mode: wp.array(dtype=wp.int32),
    negative_pivots: wp.array(dtype=wp.int32),
    delta: wp.array(dtype=f64),
    grad: wp.array(dtype=f64),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    rod_length: wp.array(dtype=f64),
    step_scale: wp.array(dtype=f64),
    # outputs
    scale: wp.array(dtype=f64),
):
    """Scale for this iteration's δ: 1 for damped Newton steps; for an escape, a step whose
    largest displacement is step_scale·0.05·L (or twist step_scale·0.05 rad), signed to go downhill."""
    rod = wp.tid()
    scale[rod] = f64(1.0)
    if mode[rod] != MODE_PROBE or negative_pivots[rod] == 0:
        return
    s = rod_dof_start[rod]
    n = 4 * rod_segments[rod] + 3
    # largest component in units of the escape size: 0.05·L for positions, 0.05 rad for twists
    # (a pure twist mode has no position component)
    vmax = f64(0.0)
    gd = f64(0.0)
    for j in range(n):
        gd = gd + grad[s + j] * delta[s + j]
        if j % 4 != 3:
            vmax = wp.max(vmax, wp.abs(delta[s + j]) / (f64(0.05) * rod_length[rod]))
        else:
            vmax = wp.max(vmax, wp.abs(delta[s + j]) / f64(0.05))
    a = step_scale[rod] / wp.max(vmax, f64(1.0e-300))
    if gd > f64(0.0):
        a = -a
    scale[rod] = a


@wp.kernel
def apply_limit_kernel(
    mode: wp.array(dtype=wp.int32),
    limit: wp.array(dtype=f64),
    # outputs
    scale: wp.array(dtype=f64),
    limited: wp.array(dtype=wp.int32),
):
    """Scale the step of rods whose trial path a term cut short (``limit`` < 1)."""
    rod = wp.tid()
    limited[rod] = 0
    if mode[rod] == MODE_IDLE:
        return
    a = limit[rod]
    if a < f64(1.0):
        scale[rod] = scale[rod] * wp.max(a, f64(0.0))
        limited[rod] = 1

"""Implicit damped dynamics relaxed to rest: backward-Euler pseudo-time stepping that becomes
Newton's method near equilibrium.

Each iteration takes one backward-Euler step of the overdamped flow D q̇ = −∇E(q), linearised
about the current state (pseudo-transient continuation):

    (H + μ D) δ = −g,      μ = 1/Δτ (inverse pseudo-time step, dimensionless: D is diagonal,
                           per DOF ``Model.dof_damping``: b·h̄/ℓ⁴ per position and G·J·h/ℓ² per
                           twist with the local stiffness b, G·J over its run ℓ (E·I·h/L⁴,
                           G·J·h/L² for a uniform rod, :mod:`warp_rods.rod.scales`), built from
                           bending and twist stiffness only, so nothing scales with E·A; μ0 = 100)

and accepts it when the energy decreases as the quadratic model predicts (gain ratio ρ > 0,
energy guard). D scales with the edge length h like a lumped mass, as the softest (global) modes
of H do, so a given μ damps the same shapes at every resolution: the iteration count does not
grow with N (with D ∝ 1/h it did: 11 iterations at N = 100, 38 at N = 800). While the residual
is more than 100× the rod's initial one (a large step kinked the free end: residual spikes of
1e4 E·I/L²), a step of an indefinite H + μD is accepted on the same gain-ratio test when the model
predicts a decrease: rejecting those steps only escalated μ by orders of magnitude, which took a
dozen steps to undo. Otherwise an indefinite H + μD is never stepped with, so that the stability
probe, not a damped step, picks the branch at a saddle: the factorisation kernel itself raises μ
by the rule of a rejected step (μ ← μν, ν ← 2ν) until H + μD is positive definite
(``ldlt_step_kernel``). Near a saddle (a near-antiparallel field above the buckling load: two
negative eigenvalues of the straight rod) Nielsen's ÷10 after each accepted step puts μ below the
definiteness threshold again, and each rejection there cost a whole iteration (evaluation, trial,
line-search energy): 11 of 28 iterations at φ = 179.755°, Λ = 17.7 (now 17). A warm start (initial residual far below
the largest this solver has started the rod from, e.g. a small field change after a solve)
starts from a proportionally smaller μ (≥ μ0/100). One metric and one μ0 for every solve,
contact included (no per-solve switch). A term that limits the step (the contact term's collision
check) cuts the straight path state → trial to a fraction a; the trial is then formed again by the
retraction at a·δ, and the contact term checks that trial's own path once more (a crossing:
infinite energy, the step is rejected). The straight chord point x + a(x_trial − x), tried in its
place, failed: a 10 mm base jump onto a thin plate (node 0 alone jumps: the first edge at axial strain 6.6) never relaxed
that edge (strain 6.3 after 50 iterations) while a sample's clearance shrank ~5× per cut step to
1e-17 m (residual 1e11 after 300 iterations), and a ratio-1e8 rod against a wall took 134–142
iterations instead of 30–37; with the retraction the edge relaxes in ~18 iterations. A cut step is
judged by its gain ratio like any other (Nielsen's rule on ρ: the wall, not the model, limited
it); only where the model was poor even on the part taken (ρ ≤ ¼, ``TRUST_SHRINK_RHO``) is a cut
below ½ a trust-region shrink, μ ← μ/a (the next step about as long as the part taken). Shrinking
on every cut ratcheted μ up (×1/a per cut step against ×1/10 per full step: the plate push ended
at residual 7e3 after 300 iterations, the wall rod took 178); keeping μ on every cut (the rule
before) let the plate push crawl at cuts of ~0.3 % with μ0 = 100 (residual 2e-4 after 300). The
pseudo-time step grows (μ shrinks, Nielsen's rule) on success, so the method
is Newton's near equilibrium (quadratic convergence), and shrinks on failure, so it never
diverges. Stretching is exact and implicit: no step depends on the axial wave speed.

The position update is a *retraction*: each edge gets the direction of e + δe and the length
ℓ + t·δe (first-order identical to x + δ, but a finite rotation does not stretch stiff edges),
with reference frames moved by parallel transport.

At a stationary point (residual within tolerance) the Hessian itself is factored. Positive pivots
only: a stable equilibrium, converged when the Newton decrement gᵀH⁻¹g is within
``DECREMENT_TOLERANCE``·tolerance²·E·I/L (``Model.rod_energy_scale``) as well (or below the energy's round-off); otherwise H is
nearly singular (a pitchfork, where the energy is quartic along the buckling mode and the residual
no longer bounds the distance to the equilibrium) and the iteration goes on: the Newton correction
is taken and probed again, or, where it raised the energy, damped steps continue below the
tolerance. A rod the cap stops in that regime is reported SINGULAR. A negative pivot ⇒ the state is a saddle (e.g. a straight rod in an antiparallel
field above the buckling load) and the solver steps along the negative-curvature direction
L⁻ᵀe_k, with the sign that lowers the energy. No imperfection needs to be seeded.

Everything per rod runs in kernels (one thread per rod for the band solve), so a batch of rods
relaxes with one launch per term and each rod keeps its own μ and status.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import BAND, f64
from ..rod.kinematics import commit_kernel, fill_kernel, retract_kernel, retraction_mode_kernel
from ..rod.linalg import ldlt_step_kernel
from ..terms.assembly import zero
from ..validation import check_int_at_least, check_positive
from .base import RelaxSolver, residual_kernel
from .implicit_kernels import (  # noqa: F401  (the kernels are part of this solver)
    MIN_STEP_FRACTION, WARM_MU_RATIO, accept_kernel, apply_limit_kernel, choose_mode_kernel, escape_scale_kernel,
    init_rods_kernel, status_active_kernel,
)
from .result import CONVERGED, DIVERGED, FAILED, NOT_CONVERGED, RUNNING, SINGULAR, RelaxResult  # noqa: F401

wp.set_module_options({"enable_backward": False})

#: Default μ0, for every solve, contact included (the metric is the Model's per-DOF ``dof_damping``).
MU0 = 100.0
#: A step of an indefinite H + μD may be accepted while the residual is above this multiple of the
#: rod's initial residual (a previous step damaged the state: a kinked free end).
INDEFINITE_RESIDUAL = 100.0
#: Smallest factor by which an accepted step shrinks μ (Nielsen's rule: max(MU_SHRINK, 1 − (2ρ − 1)³)).
#: 1/10 instead of Nielsen's 1/3: with the mass-like metric a good model (ρ ≈ 1) reaches the Newton
#: regime in 2–3 steps instead of 5–6 (N = 100, 135°, Λ = 10: 10 iterations instead of 11).
MU_SHRINK = 0.1
#: A stable stationary point is converged when its Newton decrement gᵀH⁻¹g is at most this multiple
#: of tolerance²·(E·I/L) (``Model.rod_energy_scale``: the softest run's b/ℓ; or below the energy's round-off):
#: what a residual at the tolerance implies
#: where the stiffness is O(E·I/L³) per L² of displacement. Measured on the buckling beam at
#: Λ_cr(1 + 1e-6): the residual test alone stopped at 75 % of the buckled amplitude (decrement 3e6×
#: this bound); a converged well-conditioned cantilever has decrements ~1e-20, far below.
DECREMENT_TOLERANCE = 1.0


class SolverImplicit(RelaxSolver):
    """Relaxes a :class:`~warp_rods.rod.model.State` to equilibrium by implicit damped dynamics.

    Args:
        model: the model.
        terms: energy terms (default: :func:`warp_rods.terms.default_terms` for the control given
            to :meth:`relax`).
        tolerance: residual tolerance on the largest generalised force, made dimensionless by
            E·I/L² (forces) and E·I/L (moments). Raised per rod to the round-off floor
            ``floor_factor·ε·max(N³, E·A·L²/(E·I)·N)`` when that is larger (reported): positions
            are stored absolutely, so one ulp of x (≈ ε·L) moves the bending forces by ~ε·N³·E·I/L²
            and the stretching forces by ~ε·ratio·N·E·I/L² (measured: the noise is 0.3–1× these;
            the default factor 10 sits 8–32× above it).
        max_iterations: cap on pseudo-time steps; rods still running end NOT_CONVERGED.
        mu0: initial inverse pseudo-time step (dimensionless; scaled down for warm starts, see above).
            Default :data:`MU0` (100) for every solve, contact included (one metric: the Model's
            per-DOF ``dof_damping``).
        retraction: use the length-preserving edge update (default True; rods with a held node
            other than node 0 use the plain update, rods with no fixed DOF keep the centroid of the
            plain update: chosen per relax from the control's ``dof_fixed``).

    Boundary conditions come from the Control (base pose, ``dof_fixed``, prescribed nodes), so
    changing them between relaxations replays the recorded graph.

    Order: the pseudo-time integration is backward Euler (first order in pseudo time, which does
    not matter at rest); the converged state is the exact discrete equilibrium.
    """

    def __init__(
        self,
        model,
        terms=None,
        *,
        tolerance: float = 1e-8,
        max_iterations: int = 500,
        mu0: float | None = None,
        retraction: bool = True,
        floor_factor: float = 10.0,
        use_graph: bool = True,
    ):
        super().__init__(model, terms, tolerance=tolerance, floor_factor=floor_factor, use_graph=use_graph)
        self.max_iterations = check_int_at_least("max_iterations", max_iterations, 1)
        self.progress_label = "relaxing"
        self.mu0 = None if mu0 is None else check_positive("mu0", mu0)
        self.mu_min = 1e-12
        self.mu_max = 1e16
        self.indefinite_residual = INDEFINITE_RESIDUAL
        self.mu_shrink = MU_SHRINK
        self.decrement_tolerance = DECREMENT_TOLERANCE
        dev = model.device
        rc = model.rod_count
        self.factor = wp.zeros((model.dof_count, BAND + 1), dtype=f64, device=dev)
        self.delta = wp.zeros(model.dof_count, dtype=f64, device=dev)
        z = lambda dtype=f64: wp.zeros(rc, dtype=dtype, device=dev)  # noqa: E731
        self.energy_trial, self.energy_trial_abs = z(), z()
        self.mu, self.nu, self.step_scale, self.scale = z(), z(), z(), z()
        self.g_dot_delta, self.delta_d_delta = z(), z()
        self.tolerance_rod = z()
        self.mode, self.accepted, self.definite = z(wp.int32), z(wp.int32), z(wp.int32)
        self.negative_pivots, self.most_negative = z(wp.int32), z(wp.int32)
        self.rod_iterations, self.escapes = z(wp.int32), z(wp.int32)
        # 1: a probe's Newton correction taken but not confirmed (probe again); 2: it overshot
        # (damped steps below tolerance). singular: a probe's decrement test failed since the
        # residual last left the tolerance (reported as SINGULAR if the cap stops the rod)
        self.corrected, self.singular = z(wp.int32), z(wp.int32)
        self.step_limit, self.limited = z(), z(wp.int32)
        self.residual_start = z()
        self.residual_reference = z()  # largest initial residual per rod so far (warm starts)
        # position update per rod: 0 retraction chained from a fixed node 0, 1 plain linear update
        # (pins beyond node 0 would be moved by the chain), 2 retraction re-centred (no fixed DOF);
        # from the model's pins here (the warm-up step before capture), from the control's in prepare
        self.retraction = bool(retraction)
        lin = np.zeros(rc, dtype=np.int32)
        for r in range(rc):
            pins = model.pinned_nodes(r)
            if not retraction or any(k > 0 for k in pins):
                lin[r] = 1
            elif not model.is_clamped(r) and 0 not in pins:
                lin[r] = 2
        self.linear_update = wp.array(lin, dtype=wp.int32, device=dev)

    # -- pieces of one iteration ------------------------------------------------------------
    def prepare(self, state, control) -> None:
        """Apply the base pose (prescribed motion) and reset per-rod solver state."""
        m = self.model
        self.apply_base(state, control)
        wp.launch(retraction_mode_kernel, dim=m.rod_count,
                  inputs=[control.dof_fixed, m.rod_dof_start, m.rod_segments, int(self.retraction)],
                  outputs=[self.linear_update], device=m.device)
        self.active.fill_(1)
        a = self.assembly
        a.zero(hessian=False)
        for term in self._terms(control):
            term.energy(m, state, control, a.energy, a.energy_abs, self.active)
        wp.launch(init_rods_kernel, dim=m.rod_count, inputs=[a.energy, self._tolerance_in, f64(self._mu0())],
                  outputs=[self.status, self.mu, self.nu, self.step_scale, self.rod_iterations, self.escapes,
                           self.tolerance_rod, self.corrected, self.singular], device=m.device)
        wp.launch(status_active_kernel, dim=m.rod_count, inputs=[self.status], outputs=[self.active],
                  device=m.device)

    def prepare_capturable(self, control) -> bool:
        """Kernel launches only unless a term limits steps (the contact term's carry check and its
        ``check_jump`` run on the host)."""
        return not any(term.has_step_limit for term in self._terms(control))

    def _graph_key(self, control) -> tuple:
        # the scalars the recorded launches carry by value: a changed setting records anew
        return (*super()._graph_key(control), self._mu0(), self.mu_min, self.mu_max, self.indefinite_residual,
                self.mu_shrink, self.decrement_tolerance, self.retraction)

    def step(self, state, control) -> None:
        """One pseudo-time step for every running rod (no allocation: capturable)."""
        m = self.model
        a = self.assembly
        dev = m.device
        terms = self._terms(control)
        for term in terms:
            term.begin_step(m, state, control, self.active)
        a.zero(active=self.active)  # idle rods' buffers are not read this step
        for term in terms:
            term.evaluate(m, state, control, a, self.active, True)
        zero(self.residual)
        wp.launch(residual_kernel, dim=m.dof_count,
                  inputs=[a.grad, control.dof_fixed, self.dof_rod, m.dof_scale, self.active],
                  outputs=[self.residual], device=dev)
        wp.launch(choose_mode_kernel, dim=m.rod_count,
                  inputs=[self.status, self.residual, self.tolerance_rod, a.energy, self.rod_iterations, f64(self._mu0()),
                          self.residual_start, f64(self.indefinite_residual)],
                  outputs=[self.mode, self.mu, self.residual_reference, self.corrected, self.singular, self.definite,
                           self.energy_trial, self.energy_trial_abs], device=dev)
        wp.launch(ldlt_step_kernel, dim=m.rod_count,
                  inputs=[a.band, a.grad, control.dof_fixed, m.rod_dof_start, m.rod_segments, m.dof_damping,
                          self.mode, self.definite, f64(self.mu_max)],
                  outputs=[self.mu, self.nu, self.factor, self.delta, self.negative_pivots, self.most_negative,
                           self.g_dot_delta, self.delta_d_delta], device=dev)
        wp.launch(escape_scale_kernel, dim=m.rod_count,
                  inputs=[self.mode, self.negative_pivots, self.delta, a.grad, m.rod_dof_start, m.rod_segments,
                          m.rod_length, self.step_scale], outputs=[self.scale], device=dev)
        tr = self.trial
        self._retract(state, tr, control)
        limiting = [term for term in terms if term.has_step_limit]
        if limiting:
            # step filter: terms cut the straight path state → trial (e.g. before a contact sample
            # reaches a wall)
            wp.launch(fill_kernel, dim=m.rod_count, inputs=[self.step_limit, f64(1.0)], device=dev)
            for term in limiting:
                term.limit_step(m, state, tr, control, self.step_limit, self.active)
            wp.launch(apply_limit_kernel, dim=m.rod_count, inputs=[self.mode, self.step_limit],
                      outputs=[self.scale, self.limited], device=dev)
            # the trial is formed again at the cut step a·δ (the retraction keeps the stiff edges'
            # lengths; the straight chord state → trial at a did not, see the module docstring); the
            # contact term's energy() checks this trial's own path once more (a crossing: infinite
            # energy, the step is rejected)
            self._retract(state, tr, control)
        for term in terms:
            term.energy(m, tr, control, self.energy_trial, self.energy_trial_abs, self.active)
        wp.launch(accept_kernel, dim=m.rod_count,
                  inputs=[self.mode, a.energy, a.energy_abs, self.energy_trial, self.g_dot_delta, self.delta_d_delta,
                          self.negative_pivots, self.scale, f64(self.mu_max), f64(self.mu_min),
                          self.residual, f64(self.indefinite_residual), f64(self.mu_shrink), self.tolerance_rod,
                          m.rod_energy_scale, f64(self.decrement_tolerance)],
                  outputs=[self.residual_start, self.mu, self.nu, self.step_scale, self.accepted, self.status, self.rod_iterations,
                           self.escapes, self.corrected, self.singular], device=dev)
        wp.launch(commit_kernel, dim=m.node_count,
                  inputs=[self.accepted, m.node_rod, m.node_edge, tr.x, tr.theta, tr.tangent,
                          tr.ref_d1, tr.ref_twist],
                  outputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist], device=dev)
        wp.launch(status_active_kernel, dim=m.rod_count, inputs=[self.status], outputs=[self.active], device=dev)

    def _mu0(self) -> float:
        return MU0 if self.mu0 is None else self.mu0

    def _retract(self, state, trial, control) -> None:
        m = self.model
        wp.launch(retract_kernel, dim=m.rod_count,
                  inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, self.delta, self.scale,
                          self.mode, m.rod_node_start, m.rod_edge_start, m.rod_dof_start, m.rod_segments,
                          m.node_kind, self.linear_update, control.base_d1, control.base_tangent],
                  outputs=[trial.x, trial.theta, trial.tangent, trial.ref_d1, trial.ref_twist], device=m.device)

    def running_codes(self):
        """A rod stopped within the residual tolerance but not the decrement one is SINGULAR."""
        sing = (self.host(self.singular) != 0) & (self.host(self.residual) <= self.tolerance_effective)
        return np.where(sing, SINGULAR, NOT_CONVERGED).astype(np.int32)

    def iteration_counts(self):
        return self.host(self.rod_iterations).copy(), self.host(self.escapes).copy()


__all__ = ["SolverImplicit", "CONVERGED", "NOT_CONVERGED", "DIVERGED", "FAILED"]

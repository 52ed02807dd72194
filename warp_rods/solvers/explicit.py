"""Explicit damped dynamics (FIRE) relaxed to rest: the baseline the implicit solver is compared
with, and a low-memory option for huge GPU batches.

Semi-implicit (symplectic) Euler on the lumped masses (node masses ρA·l, edge twist inertias
ρ(I1+I2)·ℓ) with FIRE's velocity mixing and adaptive step (Bitzek et al., PRL 97, 170201, 2006):
when the power P = F·v is positive the velocity is turned toward the force and the step grows;
otherwise the velocity is zeroed and the step shrinks. Mixing uses the kinetic-energy metric
(√m v and F/√m) so positions and twists are weighted consistently.

The step is bounded by the stability limit of the explicit integrator, computed from the
stiffnesses: Δt_max = safety · min(h/c_axial, h²/(4·√(E·I/ρA)), h/c_twist), with
c = √(E/ρ) (axial) and √(G/ρ) (twist). The axial limit makes it slow on slender, stiff rods —
exactly what the implicit solver avoids. First order in time (symplectic Euler); at rest only
the equilibrium matters.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .._types import f64
from ..rod.linalg import MODE_STEP
from ..terms.assembly import zero
from ..validation import check_int_at_least, check_range
from .base import RelaxSolver
from ..rod.kinematics import commit_kernel, retract_kernel
from .result import CONVERGED, DIVERGED, RelaxResult

wp.set_module_options({"enable_backward": False})


@wp.kernel
def dof_mass_kernel(
    node_mass: wp.array(dtype=f64),
    edge_inertia: wp.array(dtype=f64),
    node_dof: wp.array(dtype=wp.int32),
    edge_dof: wp.array(dtype=wp.int32),
    node_count: int,
    # outputs
    mass: wp.array(dtype=f64),
):
    i = wp.tid()
    if i < node_count:
        d = node_dof[i]
        for k in range(3):
            mass[d + k] = node_mass[i]
    else:
        e = i - node_count
        mass[edge_dof[e]] = edge_inertia[e]


@wp.kernel
def fire_power_kernel(
    grad: wp.array(dtype=f64),
    vel: wp.array(dtype=f64),
    mass: wp.array(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    dof_rod: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    # outputs
    power: wp.array(dtype=f64),
    v_norm2: wp.array(dtype=f64),
    f_norm2: wp.array(dtype=f64),
):
    d = wp.tid()
    rod = dof_rod[d]
    if active[rod] == 0 or fixed[d] != 0:
        return
    f = -grad[d]
    v = vel[d]
    m = mass[d]
    wp.atomic_add(power, rod, f * v)
    wp.atomic_add(v_norm2, rod, m * v * v)
    wp.atomic_add(f_norm2, rod, f * f / m)


@wp.kernel
def fire_control_kernel(
    power: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    dt_max: wp.array(dtype=f64),
    # outputs
    dt: wp.array(dtype=f64),
    alpha: wp.array(dtype=f64),
    positive_steps: wp.array(dtype=wp.int32),
    reset: wp.array(dtype=wp.int32),
):
    rod = wp.tid()
    reset[rod] = 0
    if active[rod] == 0:
        return
    if power[rod] > f64(0.0):
        positive_steps[rod] = positive_steps[rod] + 1
        if positive_steps[rod] > 20:
            dt[rod] = wp.min(dt[rod] * f64(1.1), dt_max[rod])
            alpha[rod] = alpha[rod] * f64(0.99)
    else:
        positive_steps[rod] = 0
        dt[rod] = dt[rod] * f64(0.5)
        alpha[rod] = f64(0.1)
        reset[rod] = 1


@wp.kernel
def fire_velocity_kernel(
    grad: wp.array(dtype=f64),
    mass: wp.array(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    dof_rod: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    reset: wp.array(dtype=wp.int32),
    alpha: wp.array(dtype=f64),
    dt: wp.array(dtype=f64),
    v_norm2: wp.array(dtype=f64),
    f_norm2: wp.array(dtype=f64),
    # outputs
    vel: wp.array(dtype=f64),
):
    d = wp.tid()
    rod = dof_rod[d]
    if active[rod] == 0:
        return
    if fixed[d] != 0:
        vel[d] = f64(0.0)
        return
    m = mass[d]
    f = -grad[d]
    v = vel[d]
    if reset[rod] != 0:
        v = f64(0.0)
    else:
        a = alpha[rod]
        fn = wp.sqrt(f_norm2[rod])
        if fn > f64(0.0):
            # mix in the kinetic metric: √m v ← (1−α) √m v + α |√m v| (F/√m)/|F/√m|
            v = (f64(1.0) - a) * v + a * wp.sqrt(v_norm2[rod]) * f / (m * fn)
    vel[d] = v + dt[rod] * f / m


@wp.kernel
def fire_status_kernel(
    residual: wp.array(dtype=f64),
    tolerance: wp.array(dtype=f64),
    # outputs
    status: wp.array(dtype=wp.int32),
    active: wp.array(dtype=wp.int32),
    steps: wp.array(dtype=wp.int32),
    steps_per_check: int,
):
    rod = wp.tid()
    if status[rod] != 0:
        active[rod] = 0
        return
    steps[rod] = steps[rod] + steps_per_check
    r = residual[rod]
    if not wp.isfinite(r) or r >= f64(1.0e299):
        status[rod] = 3
        active[rod] = 0
    elif r <= tolerance[rod]:
        status[rod] = 1
        active[rod] = 0


class SolverExplicit(RelaxSolver):
    """FIRE-damped explicit dynamics to rest (baseline).

    "Converged" means *stationary*: FIRE stops at any point where the residual is below the
    tolerance, saddles included (e.g. the straight rod in an exactly antiparallel field above
    Λ_cr). :class:`~warp_rods.solvers.SolverImplicit` checks stability and leaves saddles; for a
    FIRE result, check :func:`warp_rods.analysis.stability.smallest_eigenvalue`.

    Args:
        model: the model; ``terms`` as for :class:`~warp_rods.solvers.SolverImplicit`.
        tolerance: the same dimensionless residual test as the implicit solver.
        max_iterations: cap on time steps.
        safety: fraction of the explicit stability limit used as the largest step (0.5: at 0.9
            FIRE keeps resetting on the stiff axial modes and stalls; measured on the cantilever).
        check_every: time steps between residual checks (one graph replay: the steps and the
            check run on the device, the host syncs once per replay).

    The iterations of :meth:`relax` and of the result are time steps.
    """

    progress_label = "FIRE"

    def __init__(self, model, terms=None, *, tolerance: float = 1e-8, max_iterations: int = 2_000_000,
                 safety: float = 0.5, check_every: int = 100, floor_factor: float = 10.0,
                 use_graph: bool = True):
        super().__init__(model, terms, tolerance=tolerance, floor_factor=floor_factor, use_graph=use_graph)
        self.max_iterations = check_int_at_least("max_iterations", max_iterations, 1)
        self.safety = check_range("safety", safety, 0.0, 1.0, low_open=True)
        self.steps_per_check = check_int_at_least("check_every", check_every, 1)
        self.iterations_per_replay = self.steps_per_check
        dev = model.device
        rc = model.rod_count
        self.vel = wp.zeros(model.dof_count, dtype=f64, device=dev)
        self.mass = wp.zeros(model.dof_count, dtype=f64, device=dev)
        wp.launch(dof_mass_kernel, dim=model.node_count + model.edge_count,
                  inputs=[model.node_mass, model.edge_inertia, model.node_dof, model.edge_dof, model.node_count],
                  outputs=[self.mass], device=dev)
        z = lambda dtype=f64: wp.zeros(rc, dtype=dtype, device=dev)  # noqa: E731
        self.power, self.v_norm2, self.f_norm2, self.dt, self.alpha = (z() for _ in range(5))
        self.positive_steps, self.reset, self.steps = (z(wp.int32) for _ in range(3))
        self.ones_i = wp.ones(rc, dtype=wp.int32, device=dev)
        self.step_mode = wp.full(rc, int(MODE_STEP), dtype=wp.int32, device=dev)
        self.dt_max_np = self._stable_step() * self.safety
        self.dt_max = wp.array(self.dt_max_np, dtype=f64, device=dev)

    def _stable_step(self) -> np.ndarray:
        """Explicit stability limit per rod [s] from the axial, bending and twist wave speeds."""
        m = self.model
        out = np.empty(m.rod_count)
        for r, spec in enumerate(m.rods):
            h = np.diff(spec.rest_positions, axis=0)
            h = float(np.min(np.linalg.norm(h, axis=1)))
            rho_a = float(np.min(spec.mass_per_length))
            axial = h / math.sqrt(float(np.max(spec.stretch)) / rho_a)
            bend = h * h / (4.0 * math.sqrt(float(np.max(spec.bend)) / rho_a))
            twist = h / math.sqrt(float(np.max(spec.twist)) / float(np.min(spec.polar_inertia_per_length)))
            out[r] = min(axial, bend, twist)
        return out

    def step(self, state, control) -> None:
        """One FIRE time step of every active rod (allocation-free)."""
        m = self.model
        a = self.assembly
        dev = m.device
        terms = self._terms(control)
        if any(term.has_step_limit for term in terms):
            raise ValueError("SolverExplicit (FIRE) has no step filter: terms that limit steps (contact) "
                             "need SolverImplicit")
        for term in terms:
            term.begin_step(m, state, control, self.active)
        a.zero(hessian=False)
        for term in terms:
            term.evaluate(m, state, control, a, self.active, False)
        zero(self.power)
        zero(self.v_norm2)
        zero(self.f_norm2)
        wp.launch(fire_power_kernel, dim=m.dof_count,
                  inputs=[a.grad, self.vel, self.mass, control.dof_fixed, self.dof_rod, self.active],
                  outputs=[self.power, self.v_norm2, self.f_norm2], device=dev)
        wp.launch(fire_control_kernel, dim=m.rod_count, inputs=[self.power, self.active, self.dt_max],
                  outputs=[self.dt, self.alpha, self.positive_steps, self.reset], device=dev)
        wp.launch(fire_velocity_kernel, dim=m.dof_count,
                  inputs=[a.grad, self.mass, control.dof_fixed, self.dof_rod, self.active, self.reset, self.alpha, self.dt,
                          self.v_norm2, self.f_norm2], outputs=[self.vel], device=dev)
        tr = self.trial
        wp.launch(retract_kernel, dim=m.rod_count,
                  inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, self.vel, self.dt,
                          self.step_mode, m.rod_node_start, m.rod_edge_start, m.rod_dof_start, m.rod_segments,
                          m.node_kind, self.ones_i, control.base_d1, control.base_tangent],
                  outputs=[tr.x, tr.theta, tr.tangent, tr.ref_d1, tr.ref_twist], device=dev)
        wp.launch(commit_kernel, dim=m.node_count,
                  inputs=[self.active, m.node_rod, m.node_edge, tr.x, tr.theta, tr.tangent,
                          tr.ref_d1, tr.ref_twist],
                  outputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist], device=dev)

    def _check(self, state, control) -> None:
        self.evaluate_residual(state, control)
        wp.launch(fire_status_kernel, dim=self.model.rod_count, inputs=[self.residual, self._tolerance_in],
                  outputs=[self.status, self.active, self.steps, self.steps_per_check], device=self.model.device)

    def replay_body(self, state, control) -> None:
        """``check_every`` time steps, then the residual check (status and active flags)."""
        for _ in range(self.steps_per_check):
            self.step(state, control)
        self._check(state, control)

    def prepare(self, state, control) -> None:
        """Apply the base pose; zero the velocities, reset FIRE's per-rod state."""
        self.apply_base(state, control)
        self.vel.zero_()
        self.status.zero_()
        self.steps.zero_()
        self.active.fill_(1)
        self.positive_steps.zero_()
        self.alpha.fill_(0.1)
        self.dt.assign(0.1 * self.dt_max_np)

    def iteration_counts(self):
        return self.steps.numpy().copy(), np.zeros(self.model.rod_count, dtype=np.int32)

    def relax(self, state, control, *, max_iterations: int | None = None, check_every: int | None = None,
              progress: bool = False, max_steps: int | None = None) -> RelaxResult:
        """:meth:`RelaxSolver.relax`; ``max_steps`` is the older name of ``max_iterations``."""
        if max_steps is not None:
            if max_iterations is not None:
                raise ValueError("give max_iterations or its older name max_steps, not both")
            max_iterations = max_steps
        return super().relax(state, control, max_iterations=max_iterations, check_every=check_every,
                             progress=progress)


__all__ = ["SolverExplicit", "CONVERGED", "DIVERGED"]

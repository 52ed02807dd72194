"""What every relaxation solver shares: the terms it composes, the residual test and its
round-off floor, the relaxation loop (graph capture, sync points, progress, report) and the
working state a captured graph replays on.

Step contract a solver implements (see :class:`RelaxSolver`): :meth:`~RelaxSolver.prepare`
(uncaptured, once per relax: base pose, per-rod resets), :meth:`~RelaxSolver.step` (one
iteration of every running rod: kernel launches only, capturable), ``iterations_per_replay``
(how many iterations one :meth:`~RelaxSolver.replay_body` makes) and
:meth:`~RelaxSolver.iteration_counts`.
"""

from __future__ import annotations

import time

import numpy as np
import warp as wp

from .._types import f64, vec3
from ..rod.kinematics import apply_base_kernel
from ..rod.model import State, _assign_state_kernel
from ..terms import Assembly, default_terms
from ..terms.assembly import zero
from ..validation import check_int_at_least, check_positive
from .result import CONVERGED, FAILED, NOT_CONVERGED, RUNNING, RelaxResult
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})

EPS = float(np.finfo(np.float64).eps)


@wp.kernel
def undo_carry_kernel(
    limit: wp.array(dtype=f64),
    rod_node_start: wp.array(dtype=wp.int32),
    rod_edge_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=vec3),
    tangent0: wp.array(dtype=vec3),
    ref_d10: wp.array(dtype=vec3),
    ref_twist0: wp.array(dtype=f64),
    base_position: wp.array(dtype=vec3),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    # outputs
    x: wp.array(dtype=vec3),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    state_base_position: wp.array(dtype=vec3),
    state_base_d1: wp.array(dtype=vec3),
    state_base_tangent: wp.array(dtype=vec3),
):
    """Rods whose rigid carry a term cut short (``limit`` < 1): back to the configuration before
    the carry, with the state's base pose set to the control's (so applying the base again only
    puts node 0 on the base, and the solver's checked steps bring the rest of the rod)."""
    rod = wp.tid()
    if limit[rod] >= f64(1.0):
        return
    ns = rod_node_start[rod]
    es = rod_edge_start[rod]
    n = rod_segments[rod]
    for k in range(n + 1):
        x[ns + k] = x0[ns + k]
        ref_twist[ns + k] = ref_twist0[ns + k]
    for j in range(n):
        tangent[es + j] = tangent0[es + j]
        ref_d1[es + j] = ref_d10[es + j]
    state_base_position[rod] = base_position[rod]
    state_base_d1[rod] = base_d1[rod]
    state_base_tangent[rod] = base_tangent[rod]


@wp.kernel
def residual_kernel(
    grad: wp.array(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    dof_rod: wp.array(dtype=wp.int32),
    dof_scale: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    # outputs
    residual: wp.array(dtype=f64),
):
    """Largest |∂E/∂q| of each rod's free DOFs over the DOF's local scale (``Model.dof_scale``:
    b/ℓ² for positions, b/ℓ for twists; E·I/L², E·I/L for a uniform rod)."""
    d = wp.tid()
    rod = dof_rod[d]
    if active[rod] == 0 or fixed[d] != 0:
        return
    r = wp.abs(grad[d]) / dof_scale[d]
    if not wp.isfinite(r):
        r = f64(1.0e300)
    wp.atomic_max(residual, rod, r)


@wp.kernel
def _fill_int_kernel(a: wp.array(dtype=wp.int32), value: int):
    a[wp.tid()] = value


class RelaxSolver:
    """Base of the relaxation solvers: one relaxation loop (:meth:`relax`) over the step a
    subclass implements.

    Subclasses implement :meth:`prepare`, :meth:`step`, :meth:`iteration_counts` and set
    ``iterations_per_replay`` (default 1: :meth:`replay_body` is one :meth:`step`) and
    ``max_iterations``.

    Args:
        model: the model.
        terms: energy terms (default: :func:`warp_rods.terms.default_terms` for the control given
            to ``relax``: only what the model and field need).
        tolerance: residual tolerance, dimensionless (largest force / (E·I/L²), moment / (E·I/L)).
        floor_factor: the tolerance is raised per rod to ``floor_factor·ε·(1 + |x_0|/L)·max(N³, ratio·N)``,
            the round-off floor (one ulp of the absolute positions, ≈ ε·(|x_0| + L), moves bending
            forces by ~ε·N³·E·I/L² and stretching forces by ~ε·ratio·N·E·I/L² per unit of
            (1 + |x_0|/L); measured noise 0.3–1× these).
    """

    def __init__(self, model, terms=None, *, tolerance: float = 1e-8, floor_factor: float = 10.0,
                 use_graph: bool = True):
        self.model = model
        self.terms = terms
        self.tolerance = check_positive("tolerance", tolerance)
        floor_factor = check_positive("floor_factor", floor_factor)
        dev = model.device
        rc = model.rod_count
        self.assembly = Assembly(model)
        self.trial = model.state()
        self._work = model.state()
        self.residual = wp.zeros(rc, dtype=f64, device=dev)
        self.status = wp.zeros(rc, dtype=wp.int32, device=dev)
        self.active = wp.zeros(rc, dtype=wp.int32, device=dev)
        self.dof_rod = model.dof_rod
        # one ulp of the absolute positions is ε·(|x_0| + L): a rod based far from the origin has
        # a proportionally higher floor; per node ε(|x_0| + L)·ℓ²·max(1/h̄³, E·A/(b·h̄)) in its local
        # units (warp_rods.rod.scales), the largest over the rod: ε(1 + |x_0|/L)·max(N³, ratio·N)
        # for a uniform rod
        reach = np.linalg.norm(model.base_position_np, axis=1) + model.rod_length_np
        self.tolerance_floor = floor_factor * EPS * reach * model.rod_floor_np
        self.tolerance_effective = np.maximum(self.tolerance, self.tolerance_floor)
        self._tolerance_in = wp.array(self.tolerance_effective, dtype=f64, device=dev)
        self.use_graph = use_graph
        self._graph_cache = None
        self._aux_graphs = {}
        self._on_cpu = wp.get_device(dev).is_cpu
        self._views = {}
        self._copies = {}
        self._terms_for = None
        #: graphs recorded so far (a relax whose control changed only in its data replays, not records)
        self.graph_captures = 0

    # -- the step contract -------------------------------------------------------------------
    iterations_per_replay = 1
    max_iterations = 1
    progress_label = "relaxing"

    def prepare(self, state, control) -> None:
        """Once per relax, uncaptured: apply the base pose and reset the per-rod solver state."""
        raise NotImplementedError

    def step(self, state, control) -> None:
        """One iteration of every running rod (kernel launches only: capturable)."""
        raise NotImplementedError

    def replay_body(self, state, control) -> None:
        """What one graph replay does: ``iterations_per_replay`` iterations (default: one step)."""
        self.step(state, control)

    def running_codes(self) -> np.ndarray:
        """Status reported for rods the iteration cap stopped (default NOT_CONVERGED for all)."""
        return np.full(self.model.rod_count, NOT_CONVERGED, dtype=np.int32)

    def iteration_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(iterations per rod, escapes per rod) of the last relax, for the report."""
        raise NotImplementedError

    def apply_base(self, state, control) -> None:
        """Put the rods where the control's boundary conditions say: a clamped rod whose base pose
        moved is carried rigidly to it (the warm start), then its node 0 is put on the base;
        prescribed nodes are put at their values (:func:`warp_rods.rod.kinematics.apply_base_kernel`).

        With terms that limit steps (contact), the carry is checked like a step: where a term cuts
        the straight path from the old positions to the carried ones (the carry would pass the
        rod through a wall), that rod is not carried; only node 0 jumps to the base (and prescribed
        nodes to their values), and the relaxation's checked steps move the rest. Such a jump is
        checked too (``check_jump``): one whose path crosses a wall raises ValueError.
        """
        m = self.model
        limiting = [term for term in self._terms(control) if term.has_step_limit]
        if limiting:
            if getattr(self, "_carry_from", None) is None:
                self._carry_from = m.state()
                self._carry_limit = wp.ones(m.rod_count, dtype=f64, device=m.device)
                self._carry_active = wp.ones(m.rod_count, dtype=wp.int32, device=m.device)
            self._carry_from.assign(state)
        self._launch_apply_base(state, control)
        if not limiting:
            return
        self._carry_limit.fill_(1.0)
        for term in limiting:
            term.limit_step(m, self._carry_from, state, control, self._carry_limit, self._carry_active)
        c = self._carry_from
        launch(undo_carry_kernel, dim=m.rod_count,
                  inputs=[self._carry_limit, m.rod_node_start, m.rod_edge_start, m.rod_segments, c.x, c.tangent,
                          c.ref_d1, c.ref_twist, control.base_position, control.base_d1, control.base_tangent],
                  outputs=[state.x, state.tangent, state.ref_d1, state.ref_twist, state.base_position, state.base_d1,
                           state.base_tangent], device=m.device)
        self._launch_apply_base(state, control)
        for term in limiting:
            check = getattr(term, "check_jump", None)
            if check is not None:
                check(m, self._carry_from, state, control)

    def _launch_apply_base(self, state, control) -> None:
        m = self.model
        launch(apply_base_kernel, dim=m.rod_count,
                  inputs=[control.base_position, control.base_d1, control.base_tangent, control.node_prescribed,
                          control.prescribed_x, m.rod_node_start, m.rod_edge_start, m.rod_clamped, m.rod_segments,
                          m.node_kind],
                  outputs=[state.x, state.tangent, state.ref_d1, state.ref_twist, state.base_position, state.base_d1,
                           state.base_tangent], device=m.device)

    # -- the relaxation loop ------------------------------------------------------------------
    def relax(self, state, control, *, max_iterations: int | None = None, check_every: int | None = None,
              progress: bool = False) -> RelaxResult:
        """Relax ``state`` in place to equilibrium under ``control``; returns a :class:`RelaxResult`.

        Args:
            max_iterations: cap on iterations (pseudo-time steps, or time steps for FIRE) for this
                call (default: the solver's). Rods still running end NOT_CONVERGED.
            check_every: iterations between host sync points (rounded up to whole graph replays;
                default one replay).
            progress: show a tqdm bar of the rods done.

        The iterations run on the solver's own working state (so a captured graph can be
        replayed), which is copied from ``state`` first and back into it at the end. One call is
        one increment. Hooks: each term's ``begin_increment`` on the incoming state (before
        :meth:`prepare` applies the base pose), ``begin_relax`` after :meth:`prepare`,
        ``begin_step`` inside every step.
        """
        m = self.model
        max_it = self.max_iterations if max_iterations is None else check_int_at_least("max_iterations",
                                                                                         max_iterations, 1)
        per = self.iterations_per_replay
        every = per if check_every is None else max(per, check_int_at_least("check_every", check_every, 1))
        t0 = time.perf_counter()
        work = self._work
        self._copy_state(work, state)
        captures = self.graph_captures
        graph = self._graph(control)  # recorded (after an uncaptured warm-up) before the resets below
        if self.graph_captures != captures or graph is None:
            self._copy_state(work, state)  # the warm-up step moved the working state
        for term in self._terms(control):
            hook = getattr(term, "begin_increment", None)  # Term subclasses have it; duck-typed terms may not
            if hook is not None:
                hook(m, work, control)
        self._run_captured("prepare", graph, control, lambda: self.prepare(work, control),
                           self.prepare_capturable(control))
        for term in self._terms(control):
            term.begin_relax(m, work, control)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=m.rod_count, desc=self.progress_label, unit="rod", leave=False)
        done = 0
        since_check = 0
        while done < max_it:
            if graph is not None:
                wp.capture_launch(graph)
            else:
                self.replay_body(work, control)
            done += per
            since_check += per
            if since_check >= every or done >= max_it:
                since_check = 0
                wp.synchronize_device(m.device)
                running = int(np.count_nonzero(self.host(self.status) == RUNNING))
                if bar is not None:
                    bar.n = m.rod_count - running
                    bar.refresh()
                if running == 0:
                    break
        # the report's residual at the returned state, evaluated on the working state (the same
        # data as ``state`` after the copy below, and the arrays the captured graphs point into)
        self._run_captured("result", graph, control, lambda: self._evaluate_final(work, control), True)
        wp.synchronize_device(m.device)
        if bar is not None:
            bar.close()
        self._copy_state(state, work)
        elapsed = time.perf_counter() - t0
        iterations, escapes = self.iteration_counts()
        return self._result(state, control, elapsed, iterations, escapes)

    def prepare_capturable(self, control) -> bool:
        """Whether :meth:`prepare` is kernel launches only for this control (then it is recorded
        once and replayed like the step; default False)."""
        return False

    def _run_captured(self, label: str, graph, control, body, capturable: bool) -> None:
        """Run ``body`` (kernel launches on the working state): by replaying its graph, recorded
        with the step's (:meth:`_graph`), where there is one, else directly. ~0.2 µs per recorded
        launch instead of ~10 µs of Python each: prepare and the final residual were ~0.4 ms of a
        2 ms solve at N = 100."""
        aux = self._aux_graphs.get(label) if graph is not None and capturable else None
        if aux is None:
            body()
        else:
            wp.capture_launch(aux)

    def _record_aux(self, control) -> None:
        """Record prepare (where :meth:`prepare_capturable`) and the final evaluation for the
        current key, each run once directly first (modules loaded, lazy buffers allocated; the
        working state is assigned again by :meth:`relax` afterwards). Here, with the step's graph,
        so that no capture runs in a worker thread (:func:`~warp_rods.solvers.parallel.relax_parallel`:
        CPU capture is global)."""
        work = self._work
        bodies = {"result": lambda: self._evaluate_final(work, control)}
        if self.prepare_capturable(control):
            bodies["prepare"] = lambda: self.prepare(work, control)
        for label, body in bodies.items():
            body()
            wp.synchronize_device(self.model.device)
            try:
                with wp.ScopedCapture(device=self.model.device, force_module_load=False) as cap:
                    body()
            except Exception:  # pragma: no cover  (the step's capture worked: these should too)
                continue
            self._aux_graphs[label] = cap.graph

    def _evaluate_final(self, state, control) -> None:
        """Energy, gradient and residual of every rod at ``state`` (for the report)."""
        launch(_fill_int_kernel, dim=self.active.shape[0], inputs=[self.active, 1], device=self.model.device)
        self.evaluate_residual(state, control)

    def _copy_state(self, dst, src) -> None:
        """``dst.assign(src)`` by a recorded launch kept per (dst, src) pair: a relax copies between
        the caller's state and the working state twice, and building the launch's key over its 20
        arrays was most of each copy's ~10 µs. The record is reused only while both states still
        hold the arrays it was recorded with."""
        if not isinstance(dst, State) or not isinstance(src, State):
            dst.assign(src)
            return
        arrays = tuple(getattr(src, f) for f in State._FIELDS) + tuple(getattr(dst, f) for f in State._FIELDS)
        key = (id(dst), id(src))
        hit = self._copies.get(key)
        if hit is None or len(hit[1]) != len(arrays) or not all(a is b for a, b in zip(hit[1], arrays)):
            if len(self._copies) > 8:
                self._copies.clear()
            n = len(State._FIELDS)
            cmd = wp.launch(_assign_state_kernel, dim=max(dst.x.shape[0], dst.theta.shape[0], dst.base_d1.shape[0]),
                            inputs=list(arrays[:n]), outputs=list(arrays[n:]), device=dst.x.device, record_cmd=True)
            hit = self._copies[key] = (cmd, arrays)  # the arrays kept alive: their ids stay theirs
        hit[0].launch()

    def host(self, arr: wp.array) -> np.ndarray:
        """``arr.numpy()``; on CPU that is a view of the array's memory, taken once per array (a
        fresh view costs ~3 µs, and a relax reads ~10): copy what you keep."""
        if not self._on_cpu:
            return arr.numpy()
        hit = self._views.get(id(arr))
        if hit is None or hit[0] is not arr:  # the array itself is kept: its id stays its own
            hit = self._views[id(arr)] = (arr, arr.numpy())
        return hit[1]

    # -- graph capture ------------------------------------------------------------------------
    def capture(self, state, control) -> None:
        """Record (or reuse) the graph for ``control``, warmed up on a copy of ``state``, so that a
        later :meth:`relax` only replays it (e.g. before relaxing from worker threads)."""
        self._work.assign(state)
        self._graph(control)

    def _graph_key(self, control) -> tuple:
        # the objects themselves (compared by identity), not their ids: an id can be reused
        # after an object is freed, and holding them keeps alive the arrays a graph points into
        field = control.field
        return (control, field, getattr(field, "params", None), *self._terms(control))

    def _graph(self, control):
        """The captured :meth:`_graph_body` on the working state for ``control``, recorded once
        (and again whenever the control, its field, or the terms change).

        A replay costs ~0.2 µs per recorded launch instead of ~10–60 µs of Python launch overhead
        each. The body (:meth:`replay_body`) runs once uncaptured first, so every module is loaded and every lazily
        allocated buffer exists before recording; where capture is unavailable the solver
        launches directly.
        """
        if not self.use_graph:
            return None
        key = self._graph_key(control)
        if self._graph_cache is not None and len(key) == len(self._graph_cache[0]) and all(
            a is b for a, b in zip(key, self._graph_cache[0])
        ):
            return self._graph_cache[1]
        work = self._work
        self.replay_body(work, control)
        wp.synchronize_device(self.model.device)
        try:
            with wp.ScopedCapture(device=self.model.device, force_module_load=False) as cap:
                self.replay_body(work, control)
            graph = cap.graph
        except Exception:  # capture not supported on this device/version: launch directly
            self.use_graph = False
            return None
        self._graph_cache = (key, graph)
        self._aux_graphs = {}  # prepare and the final evaluation, recorded for this key
        self._record_aux(control)
        self.graph_captures += 1
        return graph

    def _terms(self, control):
        if self.terms is not None:
            return self.terms
        if self._terms_for is None or self._terms_for[0] is not control.field:
            self._terms_for = (control.field, default_terms(self.model, control))
        return self._terms_for[1]

    def evaluate_residual(self, state, control) -> None:
        """Energy, gradient (no Hessian) and residual of the active rods into the solver's buffers
        (lagged quantities taken at ``state``: each term's ``begin_step`` first)."""
        m = self.model
        a = self.assembly
        a.zero(hessian=False)
        terms = self._terms(control)
        for term in terms:
            term.begin_step(m, state, control, self.active)
        for term in terms:
            term.evaluate(m, state, control, a, self.active, False)
        zero(self.residual)
        launch(residual_kernel, dim=m.dof_count,
                  inputs=[a.grad, control.dof_fixed, self.dof_rod, m.dof_scale, self.active],
                  outputs=[self.residual], device=m.device)

    def _result(self, state, control, elapsed: float, iterations: np.ndarray, escapes: np.ndarray) -> RelaxResult:
        """Report at the returned state (its residual and energy, for every rod, were evaluated by
        :meth:`_evaluate_final` at the end of :meth:`relax`)."""
        status = self.host(self.status)
        codes = np.where(status == RUNNING, self.running_codes(), status)
        # safety net: never call a rod converged whose final residual is far above its tolerance
        res = self.host(self.residual)
        codes = np.where((codes == CONVERGED) & ~(res <= 10.0 * self.tolerance_effective), NOT_CONVERGED, codes)
        return RelaxResult(
            status_codes=codes,
            iterations=iterations,
            residual=res.copy(),
            energy=self.host(self.assembly.energy).copy(),
            tolerance=self.tolerance_effective.copy(),
            escapes=escapes,
            solve_time_s=elapsed,
        )


__all__ = ["RelaxSolver", "residual_kernel", "EPS", "FAILED"]

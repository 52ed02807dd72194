"""What every relaxation solver shares: the terms it composes, the residual test and its
round-off floor, the working state a captured graph replays on, and the final report."""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64
from ..terms import Assembly, default_terms
from ..terms.assembly import zero
from ..validation import check_positive
from .result import CONVERGED, FAILED, NOT_CONVERGED, RUNNING, RelaxResult

wp.set_module_options({"enable_backward": False})

EPS = float(np.finfo(np.float64).eps)


@wp.kernel
def residual_kernel(
    grad: wp.array(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    dof_rod: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    force_scale: wp.array(dtype=f64),
    moment_scale: wp.array(dtype=f64),
    active: wp.array(dtype=wp.int32),
    # outputs
    residual: wp.array(dtype=f64),
):
    """Largest |∂E/∂q| of each rod's free DOFs over E·I/L² (positions) or E·I/L (twists)."""
    d = wp.tid()
    rod = dof_rod[d]
    if active[rod] == 0 or fixed[d] != 0:
        return
    scale = force_scale[rod]
    if (d - rod_dof_start[rod]) % 4 == 3:
        scale = moment_scale[rod]
    r = wp.abs(grad[d]) / scale
    if not wp.isfinite(r):
        r = f64(1.0e300)
    wp.atomic_max(residual, rod, r)


class RelaxSolver:
    """Base of the relaxation solvers.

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
        dof_rod = np.repeat(np.arange(rc, dtype=np.int32), 4 * model.rod_segments_np + 3)
        self.dof_rod = wp.array(dof_rod, dtype=wp.int32, device=dev)
        seg = model.rod_segments_np.astype(float)
        # one ulp of the absolute positions is ε·(|x_0| + L): a rod based far from the origin has
        # a proportionally higher floor
        reach = 1.0 + np.linalg.norm(model.base_position_np, axis=1) / model.rod_length_np
        self.tolerance_floor = floor_factor * EPS * reach * np.maximum(seg**3, model.rod_stiffness_ratio_np * seg)
        self.tolerance_effective = np.maximum(self.tolerance, self.tolerance_floor)
        self._tolerance_in = wp.array(self.tolerance_effective, dtype=f64, device=dev)
        self.use_graph = use_graph
        self._graph_cache = None
        self._terms_for = None

    # -- graph capture ------------------------------------------------------------------------
    def _graph_body(self, state, control) -> None:
        """What one graph replay does (a pseudo-time step, or a block of time steps)."""
        raise NotImplementedError

    def _graph_key(self, control) -> tuple:
        # the objects themselves (compared by identity), not their ids: an id can be reused
        # after an object is freed, and holding them keeps alive the arrays a graph points into
        field = control.field
        return (control, field, getattr(field, "params", None), *self._terms(control))

    def _graph(self, control):
        """The captured :meth:`_graph_body` on the working state for ``control``, recorded once
        (and again whenever the control, its field, or the terms change).

        A replay costs ~0.2 µs per recorded launch instead of ~10–60 µs of Python launch overhead
        each. The body runs once uncaptured first, so every module is loaded and every lazily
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
        self._graph_body(work, control)
        wp.synchronize_device(self.model.device)
        try:
            with wp.ScopedCapture(device=self.model.device, force_module_load=False) as cap:
                self._graph_body(work, control)
            graph = cap.graph
        except Exception:  # capture not supported on this device/version: launch directly
            self.use_graph = False
            return None
        self._graph_cache = (key, graph)
        return graph

    def _terms(self, control):
        if self.terms is not None:
            return self.terms
        if self._terms_for is None or self._terms_for[0] is not control.field:
            self._terms_for = (control.field, default_terms(self.model, control))
        return self._terms_for[1]

    def evaluate_residual(self, state, control) -> None:
        """Energy, gradient (no Hessian) and residual of the active rods into the solver's buffers."""
        m = self.model
        a = self.assembly
        a.zero(hessian=False)
        for term in self._terms(control):
            term.evaluate(m, state, control, a, self.active, False)
        zero(self.residual)
        wp.launch(residual_kernel, dim=m.dof_count,
                  inputs=[a.grad, m.dof_fixed, self.dof_rod, m.rod_dof_start, m.rod_force_scale, m.rod_moment_scale,
                          self.active], outputs=[self.residual], device=m.device)

    def _result(self, state, control, elapsed: float, iterations: np.ndarray, escapes: np.ndarray) -> RelaxResult:
        """Report at the returned state: the residual is evaluated once more there, for every rod."""
        self.active.fill_(1)
        self.evaluate_residual(state, control)
        status = self.status.numpy().copy()
        codes = np.where(status == RUNNING, NOT_CONVERGED, status)
        # safety net: never call a rod converged whose final residual is far above its tolerance
        res = self.residual.numpy()
        codes = np.where((codes == CONVERGED) & ~(res <= 10.0 * self.tolerance_effective), NOT_CONVERGED, codes)
        return RelaxResult(
            status_codes=codes,
            iterations=iterations,
            residual=self.residual.numpy().copy(),
            energy=self.assembly.energy.numpy().copy(),
            tolerance=self.tolerance_effective.copy(),
            escapes=escapes,
            solve_time_s=elapsed,
        )


__all__ = ["RelaxSolver", "residual_kernel", "EPS", "FAILED"]

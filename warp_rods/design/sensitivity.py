"""Sensitivity of an equilibrium to its control by the implicit function theorem.

At a converged equilibrium q*(p) the free generalised forces vanish, g(q*(p), p) = 0, so

    dq*/dp = −H⁻¹ ∂g/∂p,        H = ∂²E/∂q² at q*,  ∂g/∂p = ∂²E/∂q∂p,

with the fixed DOFs (clamp, pins) held: their rows of ∂g/∂p are dropped and dq = 0 there.

* H⁻¹ reuses the banded LDLᵀ factor of the converged Newton solve: at convergence the implicit
  solver factors the plain Hessian (μ = 0) to test stability and keeps it in
  ``SolverImplicit.factor`` (band storage, ``factor[s+j, 0] = d_j``, ``factor[s+j, j−i] = L[j, i]``);
  :func:`factor_solve` back-substitutes with it in a Warp kernel (one thread per rod). The
  factor belongs to the state of the last probe, one Newton correction (|δ| at the residual
  tolerance) before the returned state, which changes dq/dp by O(|δ|). :func:`refactor`
  factors H again at a given state when that is wanted (or when the probe found a
  non-positive pivot).
* ∂g/∂B for a uniform field is exact: the magnetic gradient is linear in B, so ∂g/∂B_k is the
  magnetic term's gradient at the unit field e_k (:func:`uniform_field_columns`).
* ∂g/∂p for a magnet's pose (or any field parameter) is the central difference of the magnetic
  gradient in p, at fixed q (:func:`field_parameter_columns`): O(h²) with h = 1e-5 (in the
  parameter's units, relative to L for positions), ~1e-10 relative.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import BAND, f64
from ..rod.linalg import MODE_PROBE, ldlt_step_kernel

wp.set_module_options({"enable_backward": False})


@wp.kernel
def factor_solve_kernel(
    factor: wp.array2d(dtype=f64),
    rhs: wp.array2d(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    columns: int,
    # outputs
    out: wp.array2d(dtype=f64),
):
    """out[:, c] = A⁻¹ rhs[:, c] per rod with A = L diag(d) Lᵀ in the band storage of
    `warp_rods.rod.linalg.ldlt_step_kernel` (fixed DOFs: identity rows, zero result)."""
    rod = wp.tid()
    s = rod_dof_start[rod]
    n = 4 * rod_segments[rod] + 3
    for c in range(columns):
        for j in range(n):
            acc = f64(0.0)
            if fixed[s + j] == 0:
                acc = rhs[s + j, c]
            j0 = wp.max(0, j - BAND)
            for k in range(j0, j):
                acc = acc - factor[s + j, j - k] * out[s + k, c]
            out[s + j, c] = acc
        for j in range(n):
            out[s + j, c] = out[s + j, c] / factor[s + j, 0]
        i = n - 1
        while i >= 0:
            acc = out[s + i, c]
            i1 = wp.min(n - 1, i + BAND)
            for j in range(i + 1, i1 + 1):
                acc = acc - factor[s + j, j - i] * out[s + j, c]
            if fixed[s + i] != 0:
                acc = f64(0.0)
            out[s + i, c] = acc
            i = i - 1


def refactor(solver, state, control, terms) -> None:
    """Factor the plain Hessian H(q) at ``state`` into ``solver.factor`` (and its inertia into
    ``solver.negative_pivots``), as the solver's stability probe does."""
    from ..terms import Assembly

    m = solver.model
    asm = Assembly(m)
    asm.zero()
    active = wp.ones(m.rod_count, dtype=wp.int32, device=m.device)
    for t in terms:
        t.begin_step(m, state, control, active)
    for t in terms:
        t.evaluate(m, state, control, asm, active, True)
    mode = wp.full(m.rod_count, int(MODE_PROBE), dtype=wp.int32, device=m.device)
    # the probe's factorisation (MODE_PROBE: H itself, μ and ν untouched)
    wp.launch(ldlt_step_kernel, dim=m.rod_count,
              inputs=[asm.band, asm.grad, control.dof_fixed, m.rod_dof_start, m.rod_segments, m.dof_damping, mode,
                      solver.definite, f64(solver.mu_max)],
              outputs=[solver.mu, solver.nu, solver.factor, solver.delta, solver.negative_pivots, solver.most_negative,
                       solver.g_dot_delta, solver.delta_d_delta], device=m.device)


def factor_is_probe(solver) -> bool:
    """True when ``solver.factor`` holds the plain Hessian H (no damping) with positive pivots for
    every rod: the last iteration of every rod was the stability probe (``MODE_PROBE``) of a
    converged relaxation. Then :func:`refactor` is not needed (the factor belongs to the probe's
    state, one Newton correction at the residual tolerance before the returned state)."""
    from ..solvers.result import CONVERGED

    mode = solver.mode.numpy()
    return bool(np.all(mode == int(MODE_PROBE)) and np.all(solver.negative_pivots.numpy() == 0)
                and np.all(solver.status.numpy() == CONVERGED))


def factor_solve(solver, control, rhs: np.ndarray) -> np.ndarray:
    """H⁻¹ rhs with the solver's current factor; ``rhs`` (dof_count,) or (dof_count, P);
    ``control``: the one relaxed under (its ``dof_fixed`` mask says which DOFs are held).

    Raises ``ValueError`` when the factor is not positive definite for some rod (the probe found
    a non-positive pivot: a marginally stable state); call :func:`refactor` first or treat the
    sensitivity as undefined there.
    """
    m = solver.model
    b = np.asarray(rhs, dtype=float)
    one = b.ndim == 1
    b = b.reshape(m.dof_count, -1)
    neg = solver.negative_pivots.numpy()
    if np.any(neg != 0):
        raise ValueError(f"the Hessian factor has {int(neg.max())} non-positive pivot(s) (rod "
                         f"{int(np.flatnonzero(neg)[0])}): the equilibrium is not strictly stable, dq/dp is undefined")
    buffers = getattr(solver, "_factor_solve_buffers", None)
    if buffers is None or buffers[0].shape != b.shape:
        # (kept on the solver: the closed-loop controller solves with 3 or 6 columns every increment)
        buffers = solver._factor_solve_buffers = (wp.zeros(b.shape, dtype=f64, device=m.device),
                                                  wp.zeros(b.shape, dtype=f64, device=m.device))
    rhs_w, out = buffers
    rhs_w.assign(np.ascontiguousarray(b))
    wp.launch(factor_solve_kernel, dim=m.rod_count,
              inputs=[solver.factor, rhs_w, control.dof_fixed, m.rod_dof_start, m.rod_segments, int(b.shape[1])],
              outputs=[out], device=m.device)
    x = out.numpy().copy()
    return x[:, 0] if one else x


def _gradient(model, state, control, terms) -> np.ndarray:
    from ..terms import Assembly

    asm = Assembly(model)
    asm.zero(hessian=False)
    active = wp.ones(model.rod_count, dtype=wp.int32, device=model.device)
    for t in terms:
        t.begin_step(model, state, control, active)
    for t in terms:
        t.evaluate(model, state, control, asm, active, False)
    return asm.grad.numpy().copy()


def uniform_field_columns(model, state) -> np.ndarray:
    """∂g/∂B [N/T per DOF], (dof_count, 3): the magnetic gradient at unit fields e_x, e_y, e_z
    (exact: g is linear in a uniform B). Every rod gets the same unit field."""
    from ..fields import UniformField
    from ..terms.magnetic import MagneticTerm

    from ..terms import Assembly

    cache = getattr(model, "_unit_field_columns", None)
    if cache is None:
        # one term, three unit-field controls, one assembly: made once per model (~1 ms of host
        # allocation per call otherwise)
        controls = []
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            controls.append(model.control(UniformField(e, model.rod_count, model.device)))
        cache = (MagneticTerm(), controls, Assembly(model), wp.ones(model.rod_count, dtype=wp.int32, device=model.device))
        model._unit_field_columns = cache
    term, controls, asm, active = cache
    cols = np.empty((model.dof_count, 3))
    for k, control in enumerate(controls):
        asm.zero(hessian=False)
        term.begin_step(model, state, control, active)
        term.evaluate(model, state, control, asm, active, False)
        cols[:, k] = asm.grad.numpy()
    return cols


def field_parameter_columns(model, state, control, set_parameters, p: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """∂g/∂p by central differences of the magnetic gradient at fixed q, (dof_count, len(p)).

    ``set_parameters(p)`` writes the field parameters p into ``control.field`` in place; it is
    left at ``p`` on return. ``steps``: difference step per parameter (its own units).
    """
    from ..terms.magnetic import MagneticTerm

    term = MagneticTerm()
    p = np.asarray(p, dtype=float)
    cols = np.empty((model.dof_count, len(p)))
    try:
        for k in range(len(p)):
            dp = np.zeros_like(p)
            dp[k] = steps[k]
            set_parameters(p + dp)
            gp = _gradient(model, state, control, [term])
            set_parameters(p - dp)
            gm = _gradient(model, state, control, [term])
            cols[:, k] = (gp - gm) / (2.0 * steps[k])
    finally:
        set_parameters(p)
    return cols


def equilibrium_sensitivity(solver, control, dgrad_dp: np.ndarray) -> np.ndarray:
    """dq*/dp = −H⁻¹ ∂g/∂p with the solver's converged factor under ``control``; (dof_count, P)."""
    fixed = np.asarray(control.dof_fixed.numpy(), dtype=bool)
    rhs = np.array(dgrad_dp, dtype=float, copy=True).reshape(solver.model.dof_count, -1)
    rhs[fixed] = 0.0
    return -factor_solve(solver, control, rhs)


def tip_jacobian(model, state, dq_dp: np.ndarray, rod: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(d tip/dp (3, P) [m per unit p], d tip-tangent/dp (3, P)) of ``rod`` from dq*/dp."""
    ds = int(model.topology.dof_start[rod])
    n = int(model.rod_segments_np[rod])
    tip = dq_dp[ds + 4 * n : ds + 4 * n + 3]
    prev = dq_dp[ds + 4 * (n - 1) : ds + 4 * (n - 1) + 3]
    x = state.x.numpy()[model.rod_slice(rod)]
    e = x[-1] - x[-2]
    ell = float(np.linalg.norm(e))
    t = e / ell
    dt = (np.eye(3) - np.outer(t, t)) @ (tip - prev) / ell
    return tip, dt


__all__ = ["equilibrium_sensitivity", "factor_is_probe", "factor_solve", "factor_solve_kernel", "field_parameter_columns", "refactor",
           "tip_jacobian", "uniform_field_columns"]

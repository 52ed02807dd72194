"""Closed-loop steering: the tip's equilibrium sensitivity to the control and a damped least-squares update.

After every increment's relaxation has converged, the implicit solver holds the LDLᵀ factor of
the Hessian at the equilibrium, with every term in it: the graded body, the wall barrier and
friction's lagged stiffness, the magnetic term (torque and, in a non-uniform field, the gradient
force (∇B)ᵀm). :mod:`warp_rods.design.sensitivity` turns it into dq*/dp = −H⁻¹ ∂g/∂p (here solved on
the tip's rows only, :mod:`~warp_rods.navigation.tip_solve`) and the tip tangent's Jacobian
J = dt_tip/dp (3 × P), t_tip the unit tangent of the last edge:

* uniform field: p = B (3 components, T; ∂g/∂B exact);
* magnet: p = (position / D, axis) (6 parameters; D the current distance of the magnet to the tip,
  so that a unit of position is one standoff; ∂g/∂p by central differences of the dipole's
  magnetic gradient, the gradient force included).

The update (Levenberg, with the closed-form elastica command p_ff as a weak prior):

    Δp = argmin |J Δp − e|² + λ² |Δp|² + w² |p + Δp − p_ff|²,

e the wanted change of the tip tangent (toward the desired heading, at most
``max_heading_step_deg``), λ = ``damping``, w = ``prior_weight`` (both in rad per unit p, rad/T
for the field). Where contact pins the tip, J is small and the update falls back to the prior.
"""

from __future__ import annotations

import math

import numpy as np


def heading_error(t: np.ndarray, d: np.ndarray, max_angle: float) -> tuple[np.ndarray, float]:
    """(wanted tangent change e (3,), angle [rad] between t and d): e is tangent to the sphere at
    t, along the great circle toward d, of length min(angle, max_angle)."""
    c = float(np.clip(np.dot(t, d), -1.0, 1.0))
    ang = math.acos(c)
    perp = d - c * t
    n = float(np.linalg.norm(perp))
    if n < 1e-12:
        return np.zeros(3), ang
    return perp / n * min(ang, max_angle), ang


def tip_sensitivity(insertion, source: str, field, params: np.ndarray | None = None,
                    scale: float = 1.0, refresh: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(J_t (3, P), J_x (3, P)): tip tangent and tip position sensitivities at the insertion's
    current (converged) equilibrium, from its solver's factor (``refresh``: factored again at the
    state unless the last relaxation ended on a positive definite stability probe, whose factor is
    the plain Hessian already, :func:`~warp_rods.design.sensitivity.factor_is_probe`). ``source="uniform"``: P = 3 (per
    tesla). ``"magnet"``: ``params`` = (position (3) [m], unit axis (3)) of the dipole ``field``,
    P = 6, position columns per ``scale`` metres. Raises ``ValueError`` when the factor is not
    positive definite (a marginally stable equilibrium)."""
    from ..design.sensitivity import (factor_is_probe, field_parameter_columns, refactor, tip_jacobian,
                                      uniform_field_columns)

    m, st, ctl = insertion.model, insertion.state, insertion.control
    if source == "uniform":
        cols = uniform_field_columns(m, st)
    else:
        p = np.asarray(params, float)
        moment = float(np.linalg.norm(field.moment[0]))

        def set_params(q):
            a = q[3:] / np.linalg.norm(q[3:])
            field.set(moment=moment * a, position=q[:3])

        steps = np.array([1e-5 * scale] * 3 + [1e-5] * 3)
        cols = field_parameter_columns(m, st, ctl, set_params, p, steps)
        cols[:, :3] *= scale
    if refresh and not factor_is_probe(insertion.solver):
        # the plain Hessian at the equilibrium: the factor the solver's last iteration left may
        # carry its Levenberg damping (a relaxation that ended on rejected, damped steps), which
        # stiffens H and shrinks dq/dp. A relaxation that ended on its stability probe left H
        # itself, positive definite (at the probe's state, one Newton correction at the residual
        # tolerance before the returned one): that factor is used as it is
        refactor(insertion.solver, st, ctl, insertion.terms)
    # dq/dp on the tip's rows only (what tip_jacobian reads: the last two nodes), bitwise the
    # full solve's there (:mod:`~warp_rods.navigation.tip_solve`)
    solve = getattr(insertion, "_tip_solve", None)
    if solve is None or solve.solver is not insertion.solver:
        from .tip_solve import TipSolve

        solve = insertion._tip_solve = TipSolve(insertion.solver, rows=7)
    dq = solve(ctl, cols)
    jx, jt = tip_jacobian(m, st, dq)
    return jt, jx


def dls_step(jac: np.ndarray, e: np.ndarray, damping: float, prior_weight: float = 0.0,
             offset: np.ndarray | None = None) -> np.ndarray:
    """Δp minimising |J Δp − e|² + λ²|Δp|² + w²|Δp − offset|² (offset = p_ff − p; see the module)."""
    jac = np.asarray(jac, float)
    p = jac.shape[1]
    a = jac.T @ jac + (damping**2 + prior_weight**2) * np.eye(p)
    rhs = jac.T @ np.asarray(e, float)
    if offset is not None and prior_weight > 0.0:
        rhs = rhs + prior_weight**2 * np.asarray(offset, float)
    return np.linalg.solve(a, rhs)


__all__ = ["heading_error", "tip_sensitivity", "dls_step"]

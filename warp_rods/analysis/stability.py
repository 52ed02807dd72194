"""Linear stability of equilibria: spectrum of the stiffness (Hessian) on the free DOFs, and the
critical scale of the applied field at which it loses positive definiteness (linear buckling).

Dense eigen-solves: meant for single rods of up to a few hundred segments (analysis, tests).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .checks import evaluate
from ..terms import default_terms


def free_hessian(model, state, control, terms=None, rod: int = 0) -> np.ndarray:
    """Dense Hessian [SI] restricted to the free DOFs of ``rod``."""
    _, _, h = evaluate(model, state, control, terms)
    ds = int(model.rod_dof_start.numpy()[rod])
    n = 4 * int(model.rod_segments_np[rod]) + 3
    free = np.flatnonzero(model.dof_fixed_np[ds : ds + n] == 0) + ds
    return h[np.ix_(free, free)]


def smallest_eigenvalue(model, state, control, terms=None, rod: int = 0) -> float:
    """Smallest eigenvalue of the free Hessian (negative: the state is unstable)."""
    return float(scipy.linalg.eigvalsh(free_hessian(model, state, control, terms, rod), subset_by_index=[0, 0])[0])


def critical_field_scale(model, state, control, rod: int = 0) -> float:
    """Smallest s > 0 for which the stiffness at ``state`` under the field scaled by s is singular.

    The magnetic energy is linear in B, so H(s) = H_el + s·H_mag and the critical scale solves
    the generalised eigenproblem H_el v = −s H_mag v (smallest positive s). Valid when ``state``
    stays an equilibrium as B is scaled (e.g. a straight rod in an antiparallel field, eq. 58);
    returns inf when no real positive s exists.
    """
    terms = default_terms(model, control)
    elastic = [t for t in terms if not t.field_linear]  # everything the field scale does not scale
    h_el = free_hessian(model, state, control, elastic, rod)
    h_mag = free_hessian(model, state, control, [t for t in terms if t.field_linear], rod)
    # eigenvalues of H_el^{-1}(−H_mag): s = 1/μ for the largest positive μ
    mu = scipy.linalg.eigvals(-h_mag, h_el)
    mu = mu[np.abs(mu.imag) < 1e-9 * np.max(np.abs(mu))].real
    mu = mu[mu > 0.0]
    return float(1.0 / mu.max()) if mu.size else float("inf")

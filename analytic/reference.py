"""Independent numerical solution of the hard-magnetic elastica BVP with ``scipy.integrate.solve_bvp``.

This shares no code with :mod:`analytic.elastica` beyond input validation: it
discretises eq. 33 (dimensionless, eq. 41 load) as a first-order system::

    theta' = w,   w' = -LAMBDA sin(phi - theta),   x' = cos(theta),   y' = sin(theta)   (eqs. 33, 42)
    theta(0) = 0,  x(0) = 0,  y(0) = 0,  w(1) = 0

and solves it by collocation.  It doubles as the "scipy solve_bvp" peer in benchmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_bvp

from .elastica import CRITICAL_LOAD, _check_load, _check_phi

__all__ = ["BvpReference", "solve_bvp_reference"]

_COARSE_TOL = 1e-8


@dataclass(frozen=True)
class BvpReference:
    """Result of :func:`solve_bvp_reference`.

    ``tip_angle`` theta(1) [rad]; ``tip_position`` ``(x(1), y(1))`` / L; ``status`` and
    ``message`` from the final ``solve_bvp`` call (0 = converged); ``success``;
    ``num_nodes`` of the final mesh; ``num_solves`` the ``solve_bvp`` calls made;
    ``initial_guess`` which seed was used (``"linear"``, ``"buckled"``,
    ``"boundary-layer"``, ``+continuation`` when the fallback ran); ``tol`` the collocation tolerance the
    returned solution meets (``requested_tol`` if reached; the coarse 1e-8 stage if the
    tightening hit ``max_nodes``; ``nan`` if nothing converged); ``solution`` the final ``scipy`` result (``.sol(s)`` gives
    ``[theta, theta', x, y]``).
    """

    tip_angle: float
    tip_position: tuple[float, float]
    status: int
    message: str
    success: bool
    num_nodes: int
    num_solves: int
    initial_guess: str
    tol: float
    requested_tol: float
    solution: object


def _rhs(load: float, phi: float):
    def fun(s, y):
        th = y[0]
        return np.vstack([y[1], -load * np.sin(phi - th), np.cos(th), np.sin(th)])

    return fun


def _jac(load: float, phi: float):
    def jac(s, y):
        th = y[0]
        n = th.size
        j = np.zeros((4, 4, n))
        j[0, 1] = 1.0
        j[1, 0] = load * np.cos(phi - th)
        j[2, 0] = -np.sin(th)
        j[3, 0] = np.cos(th)
        return j

    return jac


def _bc(ya, yb):
    return np.array([ya[0], yb[1], ya[2], ya[3]])


def _bc_jac(ya, yb):
    dya = np.zeros((4, 4))
    dyb = np.zeros((4, 4))
    dya[0, 0] = 1.0
    dyb[1, 1] = 1.0
    dya[2, 2] = 1.0
    dya[3, 3] = 1.0
    return dya, dyb


def _states_from_theta(s: np.ndarray, theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Guess ``[theta, theta', x, y]`` with x, y from the trapezoidal rule."""
    ds = np.diff(s)
    x = np.concatenate([[0.0], np.cumsum(0.5 * ds * (np.cos(theta[1:]) + np.cos(theta[:-1])))])
    y = np.concatenate([[0.0], np.cumsum(0.5 * ds * (np.sin(theta[1:]) + np.sin(theta[:-1])))])
    return np.vstack([theta, dtheta, x, y])


def _solve(phi: float, load: float, s, y, tol: float, max_nodes: int):
    return solve_bvp(
        _rhs(load, phi),
        _bc,
        s,
        y,
        fun_jac=_jac(load, phi),
        bc_jac=_bc_jac,
        tol=tol,
        bc_tol=tol,
        max_nodes=max_nodes,
    )


def _initial_guess(phi: float, load: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """``(theta, theta', kind)`` guess on the branch with 0 < theta_L < phi."""
    if phi == math.pi and load > CRITICAL_LOAD and load <= 1.5 * CRITICAL_LOAD:
        eps = load / CRITICAL_LOAD - 1.0
        amp = min(2.0 * math.sqrt(2.0 * eps), 2.5)  # first buckling mode, post-buckling amplitude
        return amp * np.sin(0.5 * math.pi * s), amp * 0.5 * math.pi * np.cos(0.5 * math.pi * s), "buckled"
    if load <= 1.0 or (phi == math.pi and load <= CRITICAL_LOAD):
        c = load * math.sin(phi)  # linearised small-load solution
        return c * (s - 0.5 * s * s), c * (1.0 - s), "linear"
    # near-alignment boundary layer: alpha' = -2 sqrt(LAMBDA) sin(alpha/2), alpha(0) = phi
    root = math.sqrt(load)
    alpha = 4.0 * np.arctan(math.tan(0.25 * phi) * np.exp(-root * s))
    return phi - alpha, 2.0 * root * np.sin(0.5 * alpha), "boundary-layer"


def _solve_from_guess(phi: float, load: float, s: np.ndarray, tol: float, max_nodes: int):
    theta0, dtheta0, kind = _initial_guess(phi, load, s)
    return _solve(phi, load, s, _states_from_theta(s, theta0, dtheta0), tol, max_nodes), kind


def _on_branch(res, phi: float, load: float) -> bool:
    """Converged, with theta increasing from 0 and 0 < theta_L < phi (theta_L = 0 straight only for phi = pi below LAMBDA_cr)."""
    if res.status != 0:
        return False
    th = res.y[0]
    tip = th[-1]
    if phi == math.pi and load <= CRITICAL_LOAD:
        return abs(tip) < 1e-6
    if load == 0.0:
        return abs(tip) < 1e-12
    return bool(0.0 < tip < phi and np.all(np.diff(th) > -1e-9))


def solve_bvp_reference(phi, load, tol: float = 1e-10, num_nodes: int = 201, max_nodes: int = 20_000):
    """Solve eq. 33 with ``scipy.integrate.solve_bvp`` (independent of the closed form).

    ``phi`` in (0, pi] [rad] and ``load`` = ``LAMBDA = M B A L^2/(E I) >= 0`` [-], scalars.
    ``tol`` is the collocation residual tolerance of ``solve_bvp`` (also its ``bc_tol``);
    ``num_nodes`` the initial uniform mesh on s in [0, 1]; ``max_nodes`` the mesh cap.

    Initial guess and branch selection (the seed only picks the branch; the answer is
    whatever solution of eq. 33 the collocation converges to):

    * ``LAMBDA <= 1`` (or ``phi = pi`` below ``pi^2/4``): the small-load linear solution
      ``theta = LAMBDA sin(phi) (s - s^2/2)`` (exactly 0 for ``phi = pi``: the straight column);
    * ``phi = pi`` with ``pi^2/4 < LAMBDA <= 1.5 pi^2/4``: the first buckling mode
      ``theta = A sin(pi s/2)``, ``A = 2 sqrt(2 eps)``, ``eps = LAMBDA/LAMBDA_cr - 1``;
    * otherwise the near-alignment boundary layer
      ``tan((phi - theta)/4) = tan(phi/4) exp(-sqrt(LAMBDA) s)``.

    The solve runs at ``max(tol, 1e-8)`` first and is then tightened to ``tol`` on the
    converged mesh (collocation at 1e-10 from a cold start can refine the mesh without
    end).  If the first stage does not converge to a monotone ``theta`` with ``0 < theta_L < phi``, the
    solve is repeated by continuation in ``LAMBDA`` (steps of 20 %) from ``LAMBDA = 1``
    (``1.2 pi^2/4`` for ``phi = pi``).
    Returns a :class:`BvpReference` (tip angle [rad], tip position / L, scipy status).
    """
    p = float(_check_phi(phi))
    lam = float(_check_load(load))
    if not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol must be finite and > 0; got tol={tol!r}")
    num_nodes = int(num_nodes)
    if num_nodes < 3:
        raise ValueError(f"num_nodes must be >= 3; got num_nodes={num_nodes}")
    s = np.linspace(0.0, 1.0, num_nodes)

    coarse = max(tol, _COARSE_TOL)
    res, guess = _solve_from_guess(p, lam, s, coarse, max_nodes)
    num_solves = 1
    if not _on_branch(res, p, lam):
        # fallback: continuation in 20 % load steps from a load where the guess is reliable
        guess += "+continuation"
        lam_i = min(lam, 1.2 * CRITICAL_LOAD if p == math.pi else 1.0)
        res, _ = _solve_from_guess(p, lam_i, s, coarse, max_nodes)
        num_solves += 1
        while lam_i < lam:
            lam_i = min(lam, 1.2 * lam_i)
            res = _solve(p, lam_i, res.x, res.y, coarse, max_nodes)
            num_solves += 1
    achieved = coarse if res.status == 0 else math.nan
    if tol < coarse and res.status == 0:
        # tighten on the converged mesh; keep the coarse solution if the mesh cap is hit
        fine = _solve(p, lam, res.x, res.y, tol, max_nodes)
        num_solves += 1
        if fine.status == 0 or not _on_branch(res, p, lam):
            res = fine
            achieved = tol if fine.status == 0 else math.nan
    tip = res.y[:, -1]
    return BvpReference(
        tip_angle=float(tip[0]),
        tip_position=(float(tip[2]), float(tip[3])),
        status=int(res.status),
        message=str(res.message),
        success=bool(res.success),
        num_nodes=int(res.x.size),
        num_solves=num_solves,
        initial_guess=guess,
        tol=achieved,
        requested_tol=float(tol),
        solution=res,
    )

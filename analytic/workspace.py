"""Workspace of the tip and the inverse problem (Wang et al., Sec. 4.1-4.2, Figs. 9-10).

For a fixed field angle ``phi`` the tip moves, as ``LAMBDA`` grows from 0 to infinity,
from ``(1, 0)`` towards ``(cos phi, sin phi)`` (full alignment) along a *trajectory*
(eq. 46).  Sweeping ``phi`` over ``(0, pi]`` fills the region between the unit
semicircle (reached only as ``LAMBDA -> inf``) and the ``phi = pi`` trajectory (Fig. 9b).
A cap ``LAMBDA <= max_load`` replaces the semicircle by the iso-load curve
``{tip(phi, max_load)}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .elastica import (
    CRITICAL_LOAD,
    _asymptotic_alpha,
    _branch_root,
    _check_nonnegative,
    _phi_scalar,
    _solve_scalar,
    _tip_from_angles,
)

__all__ = ["Workspace", "workspace_boundary", "inverse", "tip_trajectory"]


@dataclass(frozen=True)
class Workspace:
    """Tip workspace (Fig. 9b); all lengths divided by L, angles in radians.

    ``phi``: ``(n,)`` field angles of the trajectories.
    ``loads``: ``(n, m)`` load ``LAMBDA`` along each trajectory (``inf`` = aligned limit;
    the ``phi = pi`` trajectory starts at ``LAMBDA_cr = pi^2/4``, where it leaves (1, 0)).
    ``tip_angles``: ``(n, m)`` ``theta_L`` along each trajectory.
    ``trajectories``: ``(n, m, 2)`` tip positions ``(delta_x/L, delta_y/L)``.
    ``boundary``: ``(k, 2)`` vertices of the reachable region, counter-clockwise, not
    repeated at the end: the outer curve (unit semicircle, or the iso-load curve at
    ``max_load``) from (1, 0), then the ``phi = pi`` trajectory back to (1, 0).
    ``max_load``: the cap on ``LAMBDA`` (``None``: uncapped).
    """

    phi: np.ndarray
    loads: np.ndarray
    tip_angles: np.ndarray
    trajectories: np.ndarray
    boundary: np.ndarray
    max_load: float | None

    def contains(self, points) -> np.ndarray:
        """Whether ``points`` (``(..., 2)``, / L) lie inside :attr:`boundary` (even-odd rule).

        Resolution is that of the polygon; use :func:`inverse` for an exact answer.
        """
        pts = np.asarray(points, dtype=float)
        px, py = pts[..., 0][..., None], pts[..., 1][..., None]
        x0, y0 = self.boundary[:, 0], self.boundary[:, 1]
        x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
        crosses = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        inside = np.sum(crosses & (px < x_at), axis=-1) % 2 == 1
        return inside


def _check_phi_closed(phi) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(phi, dtype=float))
    bad = ~(np.isfinite(arr) & (arr >= 0.0) & (arr <= math.pi))
    if np.any(bad):
        raise ValueError(f"phi_values must lie in [0, pi] radians; got phi={float(arr[bad][0])!r}")
    return arr


def _check_max_load(max_load) -> float | None:
    if max_load is None:
        return None
    value = float(_check_nonnegative("max_load", max_load))
    if value <= 0.0:
        raise ValueError(f"max_load must be > 0 (or None for no cap); got max_load={value!r}")
    return value


def _load_from_angles(phi: float, theta_l: float, alpha_l: float) -> float:
    if theta_l == 0.0:
        return CRITICAL_LOAD if phi == math.pi else 0.0
    if alpha_l == 0.0:
        return math.inf
    return 0.5 * _phi_scalar(phi, theta_l, alpha_l) ** 2


def tip_trajectory(phi: float, max_load: float | None = None, num_points: int = 201):
    """Tip trajectory (eq. 46) for one field angle ``phi`` in [0, pi] [rad] (a solid curve of Fig. 9b).

    Samples ``w = sqrt(LAMBDA)/(1 + sqrt(LAMBDA))`` uniformly on ``[w0, w_max]``
    (``w0 = 0``, or the critical load for ``phi = pi``; ``w_max = 1`` i.e. ``LAMBDA = inf``,
    or ``max_load``), which spreads points evenly along the curve at both small loads
    (``delta ~ LAMBDA``) and large loads (``1 - |delta| ~ 1/sqrt(LAMBDA)``).
    Returns ``(loads, tip_angles, xy)`` with shapes ``(m,)``, ``(m,)``, ``(m, 2)``.
    ``phi = 0`` gives the fixed point (1, 0).
    """
    phi = float(_check_phi_closed(phi)[0])
    cap = _check_max_load(max_load)
    m = int(num_points)
    if m < 2:
        raise ValueError(f"num_points must be >= 2; got num_points={m}")
    lam0 = CRITICAL_LOAD if phi == math.pi else 0.0
    w0 = math.sqrt(lam0) / (1.0 + math.sqrt(lam0))
    w1 = 1.0 if cap is None else math.sqrt(cap) / (1.0 + math.sqrt(cap))
    if cap is not None and cap <= lam0:
        w1 = w0
    w = np.linspace(w0, w1, m)
    loads = np.empty(m)
    thetas = np.empty(m)
    xy = np.empty((m, 2))
    for i, wi in enumerate(w):
        if wi >= 1.0:
            lam = math.inf
        else:
            lam = (wi / (1.0 - wi)) ** 2
            if cap is not None and i == m - 1:
                lam = cap
        loads[i] = lam
        if phi == 0.0:
            thetas[i], xy[i] = 0.0, (1.0, 0.0)
        elif math.isinf(lam):
            thetas[i], xy[i] = phi, (math.cos(phi), math.sin(phi))
        else:
            th, al = _solve_scalar(phi, lam)
            thetas[i] = th
            xy[i] = _tip_from_angles(phi, th, al, lam)
    return loads, thetas, xy


def workspace_boundary(
    num_phi: int = 91,
    max_load: float | None = None,
    num_points: int = 201,
    phi_values=None,
) -> Workspace:
    """Reachable tip region for ``phi`` in [0, pi] and ``0 <= LAMBDA <= max_load`` (Fig. 9b).

    ``num_phi``: field angles ``linspace(0, pi, num_phi)`` used for the outer boundary
    and, unless ``phi_values`` [rad] is given, for the returned trajectories.
    ``max_load``: cap on ``LAMBDA`` (``None``: no cap, the outer boundary is the unit
    semicircle, approached as ``LAMBDA -> inf`` but not attained).
    ``num_points``: samples per trajectory (see :func:`tip_trajectory`).
    The boundary is the image of the edges of ``[0, pi] x [0, max_load]`` under eq. 46:
    the ``phi = pi`` trajectory (inner) and the ``LAMBDA = max_load`` curve (outer); the
    ``phi = 0`` and ``LAMBDA = 0`` edges collapse to (1, 0).
    Returns a :class:`Workspace`.
    """
    cap = _check_max_load(max_load)
    n = int(num_phi)
    if n < 2:
        raise ValueError(f"num_phi must be >= 2; got num_phi={n}")
    grid = np.linspace(0.0, math.pi, n)
    phis = grid if phi_values is None else _check_phi_closed(phi_values)
    rows = [tip_trajectory(p, cap, num_points) for p in phis]
    loads = np.array([r[0] for r in rows])
    thetas = np.array([r[1] for r in rows])
    traj = np.array([r[2] for r in rows])

    if cap is None:
        outer = np.column_stack([np.cos(grid), np.sin(grid)])
    else:
        outer = np.empty((n, 2))
        for i, p in enumerate(grid):
            if p == 0.0:
                outer[i] = (1.0, 0.0)
            else:
                th, al = _solve_scalar(p, cap)
                outer[i] = _tip_from_angles(p, th, al, cap)
    inner = tip_trajectory(math.pi, cap, num_points)[2][::-1]  # from outer end back to (1, 0)
    boundary = np.vstack([outer, inner[1:-1]]) if len(inner) > 2 else outer
    return Workspace(phis, loads, thetas, traj, boundary, cap)


def _ray_crossing(phi: float, direction: float):
    """Tip angle where the ``phi`` trajectory meets the ray at polar angle ``direction``.

    Returns ``(theta_l, alpha_l, r, load)``; beyond ``alpha_L < 1e-140`` the
    boundary-layer tip of :mod:`analytic.elastica` is used (error O(alpha_L)), so ``r``
    is continuous up to the aligned limit ``r = 1``.
    """
    sd, cd = math.sin(direction), math.cos(direction)

    def side(th: float, al: float) -> float:
        # > 0 while the tip is clockwise of the ray (tips lie in the upper half-plane)
        x, y = _tip_from_angles(phi, th, al)
        return -(x * sd - y * cd)

    theta_l, alpha_l, flag = _branch_root(phi, side)
    if flag == "high":
        # boundary-layer regime (alpha_L < 1e-140): tip = (1 - A q) e_B - B q e_perp with
        # q = 1/sqrt(LAMBDA), A = 4 sin^2(phi/4), B = 2 sin(phi/2); the ray condition is linear in q
        a_c, b_c = 4.0 * math.sin(0.25 * phi) ** 2, 2.0 * math.sin(0.5 * phi)
        sdp, cdp = math.sin(direction - phi), math.cos(direction - phi)
        denom = a_c * sdp - b_c * cdp
        q = sdp / denom if denom != 0.0 else 0.0
        if not q > 0.0:
            return phi, 0.0, 1.0, math.inf
        along, perp = 1.0 - a_c * q, -b_c * q
        return phi, _asymptotic_alpha(phi, 1.0 / q), math.hypot(along, perp), 1.0 / (q * q)
    if flag == "low":  # ray hugging the x axis: use the smallest resolved tip angle
        theta_l, alpha_l = 1e-140, phi - 1e-140
    x, y = _tip_from_angles(phi, theta_l, alpha_l)
    return theta_l, alpha_l, math.hypot(x, y), _load_from_angles(phi, theta_l, alpha_l)


def inverse(target_xy, max_load: float | None = None, num_scan: int = 48):
    """Field angle and load that place the tip at ``target_xy = (delta_x/L, delta_y/L)`` (Sec. 4.2, Fig. 10).

    Follows the paper's construction: the ray from the clamp through the target (slope
    ``delta_y/delta_x``) is intersected with the trajectory of each ``phi``; the
    intersection distance ``r(phi)`` runs from 1 (``phi`` -> ray angle, aligned limit) to
    the ``phi = pi`` value, and every ``phi`` with ``r(phi) = |target|`` (found by a scan of
    ``num_scan`` angles and ``brentq``) is a solution.
    The map ``(phi, LAMBDA) -> tip`` was found one-to-one over the workspace (Jacobian of
    one sign), so the list normally has one element; the scan would also catch more.
    Cost ~5 ms.  Returns a list of ``(phi [rad], LAMBDA [-])`` pairs, sorted by load, with
    ``LAMBDA <= max_load`` when a cap is given.  A target at (1, 0) returns
    ``[(pi/2, 0.0)]`` (no load, any ``phi``).  Raises ``ValueError`` naming the target when
    it lies outside the workspace (or needs more than ``max_load``).
    """
    t = np.asarray(target_xy, dtype=float)
    if t.shape != (2,) or not np.all(np.isfinite(t)):
        raise ValueError(f"target_xy must be two finite numbers (delta_x/L, delta_y/L); got {target_xy!r}")
    cap = _check_max_load(max_load)
    tx, ty = float(t[0]), float(t[1])
    label = f"target ({tx:.6g}, {ty:.6g})"
    if math.hypot(tx - 1.0, ty) < 1e-12:
        return [(math.pi / 2.0, 0.0)]
    r_t = math.hypot(tx, ty)
    if ty <= 0.0 or r_t >= 1.0:
        raise ValueError(
            f"{label} is outside the workspace: reachable tips have delta_y > 0 and lie "
            f"strictly inside the unit circle (distance {r_t:.6g})"
        )
    direction = math.atan2(ty, tx)

    def excess(phi: float) -> float:
        return _ray_crossing(phi, direction)[2] - r_t

    lo = direction
    grid = [lo + (math.pi - lo) * (j / num_scan) for j in range(1, num_scan + 1)]
    values = [excess(p) for p in grid]
    roots = []
    prev_p, prev_v = lo, 1.0 - r_t  # r -> 1 as phi -> ray angle
    for p, v in zip(grid, values):
        if v == 0.0:
            roots.append(p)
        elif prev_v > 0.0 > v or prev_v < 0.0 < v:
            roots.append(brentq(excess, prev_p, p, xtol=1e-15, rtol=4.0 * np.finfo(float).eps))
        prev_p, prev_v = p, v
    if not roots and abs(values[-1]) <= 1e-13:
        roots.append(math.pi)  # on the phi = pi (inner) boundary

    solutions = []
    for p in roots:
        hit = _ray_crossing(p, direction)
        if math.isfinite(hit[3]):
            solutions.append((p, hit[3]))
    if not solutions:
        raise ValueError(
            f"{label} is outside the workspace: it lies between the phi = pi trajectory and the "
            f"x axis (distance {r_t:.6g} below the phi = pi trajectory's "
            f"{values[-1] + r_t:.6g} along that direction)"
        )
    if cap is not None:
        capped = [sol for sol in solutions if sol[1] <= cap * (1.0 + 1e-12)]
        if not capped:
            need = min(sol[1] for sol in solutions)
            raise ValueError(
                f"{label} is outside the workspace for max_load={cap:.6g}: it needs load {need:.6g}"
            )
        solutions = capped
    return sorted(solutions, key=lambda sol: sol[1])

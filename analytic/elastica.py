"""Closed-form hard-magnetic elastica under a uniform field (Wang et al., Sec. 2.3-3.3).

Planar cantilever of length ``L``, clamped at ``s = 0`` along ``+x``, magnetised along
its axis, in a uniform field ``B`` at angle ``phi`` from ``+x``.  In arc length
normalised by ``L`` the tangent angle obeys (eq. 33, with eq. 41 for the load)::

    theta'' + LAMBDA * sin(phi - theta) = 0,   theta(0) = 0,   theta'(1) = 0,
    LAMBDA = M B A L^2 / (E I).

Every function here takes angles in radians and returns lengths divided by ``L``.

Numerics
--------
The paper writes ``Phi`` (eq. 39) with an elliptic modulus ``csc((phi - theta_L)/2) > 1``,
which cannot be evaluated reliably in real arithmetic.  With ``alpha = phi - theta``
(field-to-tangent angle, ``alpha_L = phi - theta_L`` at the tip) and the classical
substitution ``cos(alpha/2) = k sin(psi)``, ``k = cos(alpha_L/2) < 1``::

    Phi = sqrt(2) [K(k) - F(psi_0, k)],           sin(psi_0) = cos(phi/2) / k,

and with Legendre's addition theorem ``K - F(psi_0) = F(chi)``,
``tan(chi) = cot(psi_0)/k'`` (``k' = sin(alpha_L/2)``), the difference is a single
incomplete integral with no cancellation.  In Carlson's symmetric form, using only
products of sines of accurately known angles::

    a   = sqrt(sin((phi + alpha_L)/2) sin(theta_L/2))     (= sqrt((cos alpha_L - cos phi)/2))
    b   = cos(phi/2) sin(alpha_L/2)
    Phi = sqrt(2) a R_F(b^2, b^2 + k'^2 a^2, a^2 + b^2)                       (eq. 39)

(``sin(chi) = a/h``, ``cos(chi) = b/h``, ``h^2 = a^2 + b^2``, ``Delta^2 = 1 - k^2 sin^2(chi)``;
the factors of ``h`` cancel by the homogeneity of ``R_F`` and ``R_D``).

The tip position is computed in the frame of the field (along ``e_B``, and along
``e_perp = e_z x e_B``) where eq. 45 integrates in closed form::

    perp  = -2 sqrt(2) a / Phi                                (exact: moment balance)
    along = 1 - 2 sqrt(2) D / Phi,   D = E(k) - E(psi_0, k)
          = k'^2 a [R_F(b^2, y, z) + (k^2/3) a^2 R_D(b^2, z, y)],  y = b^2 + k'^2 a^2, z = a^2 + b^2

(``D = k'^2 int_0^chi dpsi / Delta^3`` by the reflection ``dn(u) dn(K - u) = k'``, and
``int_0^chi dpsi/Delta^3 = sin(chi) R_F(c^2, Delta^2, 1) + (k^2/3) sin^3(chi) R_D(c^2, 1, Delta^2)``,
DLMF 19.25.10 rearranged; all terms positive, no cancellation).  Both forms are checked
against direct quadrature of eqs. 39 and 45 in ``tests/test_analytic.py``.
``theta_L`` is found with ``brentq`` in ``log(theta_L)`` when ``theta_L <= phi/2`` and in
``log(alpha_L)`` otherwise, so both small deflections and near-alignment (where
``alpha_L ~ 8 tan(phi/4) exp(-sqrt(LAMBDA))`` is far below ``eps * phi``) keep full
relative precision.  Beyond ``alpha_L < 1e-140`` (``LAMBDA`` above about 1e5) the
boundary-layer solution ``tan(alpha/4) = tan(phi/4) exp(-sqrt(LAMBDA) s)`` is used,
whose neglected terms are ``O(alpha_L)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq
from scipy.special import elliprd, elliprf

__all__ = [
    "CRITICAL_LOAD",
    "load_parameter",
    "phi_integral",
    "load_for_tip_angle",
    "tip_angle",
    "tip_misalignment",
    "tip_position",
    "tip_position_from_angle",
    "centerline",
    "critical_load",
    "critical_field",
    "critical_mb_over_g_rectangular",
    "load_from_mb_over_g",
    "mb_over_g_from_load",
    "uniaxial_stretch",
]

CRITICAL_LOAD = math.pi**2 / 4.0
"""Buckling load ``LAMBDA_cr = pi^2/4`` of the antiparallel case (eq. 58)."""

_SQRT2 = math.sqrt(2.0)
_TINY = 1e-140  # smallest theta_L / alpha_L bracketed; squares stay normal floats
_XTOL = 1e-15
_RTOL = 4.0 * np.finfo(float).eps


# --------------------------------------------------------------------------- validation


def _first_bad(arr: np.ndarray, bad: np.ndarray) -> float:
    return float(arr[bad].flat[0]) if arr.ndim else float(arr)


def _check_phi(phi: Any) -> np.ndarray:
    arr = np.asarray(phi, dtype=float)
    bad = ~(np.isfinite(arr) & (arr > 0.0) & (arr <= math.pi))
    if np.any(bad):
        raise ValueError(
            f"phi must be a field angle in radians with 0 < phi <= pi ({math.pi!r}); "
            f"got phi={_first_bad(arr, bad)!r}"
        )
    return arr


def _check_nonnegative(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    bad = ~(np.isfinite(arr) & (arr >= 0.0))
    if np.any(bad):
        raise ValueError(f"{name} must be finite and >= 0; got {name}={_first_bad(arr, bad)!r}")
    return arr


def _check_positive(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    bad = ~(np.isfinite(arr) & (arr > 0.0))
    if np.any(bad):
        raise ValueError(f"{name} must be finite and > 0; got {name}={_first_bad(arr, bad)!r}")
    return arr


def _check_load(load: Any) -> np.ndarray:
    return _check_nonnegative("load", load)


def _check_theta_l(phi: np.ndarray, theta_l: Any) -> np.ndarray:
    arr = np.asarray(theta_l, dtype=float)
    phi_b, arr_b = np.broadcast_arrays(phi, arr)
    bad = ~(np.isfinite(arr_b) & (arr_b >= 0.0) & (arr_b <= phi_b))
    if np.any(bad):
        raise ValueError(
            f"theta_l must be a tip angle in radians with 0 <= theta_l <= phi; "
            f"got theta_l={_first_bad(arr_b, bad)!r} for phi={_first_bad(phi_b, bad)!r}"
        )
    return arr


def _elementwise(func, *arrays: np.ndarray, nout: int = 1):
    """Apply a scalar ``func`` over broadcast arrays; plain floats for scalar inputs."""
    bcast = np.broadcast(*arrays)
    if bcast.ndim == 0:
        return func(*(float(a) for a in arrays))
    outs = [np.empty(bcast.shape) for _ in range(nout)]
    for idx, vals in zip(np.ndindex(bcast.shape), bcast):
        res = func(*(float(v) for v in vals))
        if nout == 1:
            outs[0][idx] = res
        else:
            for o, r in zip(outs, res):
                o[idx] = r
    return outs[0] if nout == 1 else tuple(outs)


# ------------------------------------------------------------------------ core integrals


def _cos_half(x: float) -> float:
    """``cos(x/2)`` written as ``sin((pi - x)/2)``: exact zero and full precision near pi."""
    return math.sin(0.5 * (math.pi - x))


def _carlson(phi: float, theta_l: float, alpha_l: float):
    """Arguments of the Carlson forms for ``Phi`` and ``D`` (see module docstring)."""
    a = math.sqrt(math.sin(0.5 * (phi + alpha_l)) * math.sin(0.5 * theta_l))
    kp = math.sin(0.5 * alpha_l)
    k = math.cos(0.5 * alpha_l)
    b = _cos_half(phi) * kp
    x = b * b
    y = x + kp * kp * a * a
    z = a * a + x
    return a, k, kp, x, y, z


def _phi_scalar(phi: float, theta_l: float, alpha_l: float) -> float:
    """``Phi(phi, theta_L)`` of eq. 39 (``alpha_l = phi - theta_l`` passed separately)."""
    a, _, _, x, y, z = _carlson(phi, theta_l, alpha_l)
    return _SQRT2 * a * float(elliprf(x, y, z))


def _tip_scalar(phi: float, theta_l: float, alpha_l: float) -> tuple[float, float, float]:
    """``(Phi, along, perp)``: eq. 39 and eq. 45-46 in the field frame (needs theta_l > 0)."""
    a, k, kp, x, y, z = _carlson(phi, theta_l, alpha_l)
    rf = float(elliprf(x, y, z))
    rd = float(elliprd(x, z, y))
    big_phi = _SQRT2 * a * rf
    d = kp * kp * a * (rf + (k * k / 3.0) * a * a * rd)
    along = 1.0 - 2.0 * _SQRT2 * d / big_phi
    perp = -2.0 * _SQRT2 * a / big_phi
    return big_phi, along, perp


def _to_xy(phi: float, along: float, perp: float) -> tuple[float, float]:
    c, s = math.cos(phi), math.sin(phi)
    return along * c - perp * s, along * s + perp * c


def _boundary_layer_tip(phi: float, sqrt_load: float) -> tuple[float, float]:
    """Tip for ``alpha_L -> 0``: ``tan(alpha/4) = tan(phi/4) exp(-sqrt(LAMBDA) s)``, error O(alpha_L)."""
    if math.isinf(sqrt_load):
        return math.cos(phi), math.sin(phi)
    along = 1.0 - 4.0 * math.sin(0.25 * phi) ** 2 / sqrt_load
    perp = -2.0 * math.sin(0.5 * phi) / sqrt_load
    return _to_xy(phi, along, perp)


def _asymptotic_alpha(phi: float, sqrt_load: float) -> float:
    """Near-alignment asymptote ``alpha_L = 8 tan(phi/4) exp(-sqrt(LAMBDA))`` (relative error O(alpha_L^2))."""
    return 8.0 * math.tan(0.25 * phi) * math.exp(-sqrt_load)


def _branch_root(phi: float, func) -> tuple[float, float, str]:
    """Root ``theta_L`` in (0, phi) of ``func(theta_l, alpha_l)`` (negative at 0+, positive at phi-).

    Searches ``log(theta_L)`` on ``[log 1e-140, log(phi/2)]`` or ``log(alpha_L)`` on the
    mirror interval.  Returns ``(theta_l, alpha_l, flag)``; ``flag`` is ``"ok"``, ``"low"``
    (root below theta_L = 1e-140) or ``"high"`` (root at alpha_L < 1e-140).
    """
    half = 0.5 * phi
    f_mid = func(half, half)
    if f_mid == 0.0:
        return half, half, "ok"
    t_hi = math.log(half)
    t_lo = math.log(_TINY)
    if f_mid > 0.0:
        if func(_TINY, phi - _TINY) >= 0.0:
            return 0.0, phi, "low"

        def g(t: float) -> float:
            th = math.exp(t)
            return func(th, phi - th)

        t = brentq(g, t_lo, t_hi, xtol=_XTOL, rtol=_RTOL, maxiter=200)
        th = math.exp(t)
        return th, phi - th, "ok"
    if func(phi - _TINY, _TINY) <= 0.0:
        return phi, 0.0, "high"

    def h(t: float) -> float:
        al = math.exp(t)
        return func(phi - al, al)

    t = brentq(h, t_lo, t_hi, xtol=_XTOL, rtol=_RTOL, maxiter=200)
    al = math.exp(t)
    return phi - al, al, "ok"


def _solve_scalar(phi: float, load: float) -> tuple[float, float]:
    """``(theta_L, alpha_L)`` solving eq. 41, each with full relative precision."""
    if load == 0.0:
        return 0.0, phi
    if phi == math.pi and load <= CRITICAL_LOAD:
        return 0.0, phi  # straight column below the Euler load (eq. 58)
    target = math.sqrt(2.0 * load)
    theta_l, alpha_l, flag = _branch_root(phi, lambda th, al: _phi_scalar(phi, th, al) - target)
    if flag == "low":
        # theta_L < 1e-140: linear regime, theta_L = (LAMBDA/2) sin(phi) (1 + O(LAMBDA)).
        theta_l = 0.5 * load * math.sin(phi)
        return theta_l, phi - theta_l
    if flag == "high":
        return phi, _asymptotic_alpha(phi, math.sqrt(load))
    return theta_l, alpha_l


def _tip_from_angles(phi: float, theta_l: float, alpha_l: float, load: float | None = None):
    """Tip ``(x/L, y/L)`` for a known tip angle (eq. 46); ``load`` only used for alpha_L < 1e-140."""
    if theta_l == 0.0:
        return 1.0, 0.0
    if alpha_l < _TINY:
        if load is not None:
            sqrt_load = math.sqrt(load)
        elif alpha_l > 0.0:
            sqrt_load = math.log(8.0 * math.tan(0.25 * phi) / alpha_l)
        else:
            sqrt_load = math.inf
        return _boundary_layer_tip(phi, sqrt_load)
    _, along, perp = _tip_scalar(phi, theta_l, alpha_l)
    return _to_xy(phi, along, perp)


# ----------------------------------------------------------------------------- public API


def load_parameter(magnetization, field, area, youngs_modulus, second_moment, length):
    """Dimensionless load ``LAMBDA = M B A L^2 / (E I)`` (left side of eq. 41).

    Parameters (SI): ``magnetization`` M [A/m], ``field`` B [T], ``area`` A [m^2],
    ``youngs_modulus`` E [Pa], ``second_moment`` I [m^4], ``length`` L [m].
    ``M`` and ``B`` must be >= 0, the others > 0.  Returns ``LAMBDA`` [-] (array-valued
    when any input is an array).  ``M B A`` is the equivalent tip force of eq. 50 [N].
    """
    m = _check_nonnegative("magnetization", magnetization)
    b = _check_nonnegative("field", field)
    a = _check_positive("area", area)
    e = _check_positive("youngs_modulus", youngs_modulus)
    i = _check_positive("second_moment", second_moment)
    ell = _check_positive("length", length)
    out = m * b * a * ell**2 / (e * i)
    return float(out) if np.ndim(out) == 0 else out


def phi_integral(phi, theta_l):
    """``Phi(phi, theta_L)`` of eq. 39 [-], evaluated with an elliptic modulus < 1.

    ``phi`` in (0, pi] and ``0 <= theta_l <= phi`` [rad].  ``Phi = sqrt(2 LAMBDA)`` on the
    solution (eq. 41).  ``Phi(pi, 0) = pi/sqrt(2)`` (limit, eq. 58); ``Phi(phi, phi) = inf``.
    """
    phi_a = _check_phi(phi)
    th_a = _check_theta_l(phi_a, theta_l)

    def one(p: float, th: float) -> float:
        if th == p:
            return math.inf
        if th == 0.0:
            return math.pi / _SQRT2 if p == math.pi else 0.0
        return _phi_scalar(p, th, p - th)

    return _elementwise(one, phi_a, th_a)


def load_for_tip_angle(phi, theta_l):
    """Load ``LAMBDA = Phi^2(phi, theta_L) / 2`` that produces tip angle ``theta_l`` (eq. 41).

    Inverse of :func:`tip_angle`.  ``phi`` in (0, pi], ``0 <= theta_l <= phi`` [rad];
    returns ``LAMBDA`` [-] (``inf`` at ``theta_l = phi``; ``pi^2/4`` for ``phi = pi``,
    ``theta_l = 0``, the bifurcation point of eq. 58).
    """
    big_phi = phi_integral(phi, theta_l)
    return 0.5 * big_phi * big_phi


def tip_angle(phi, load):
    """Tip rotation ``theta_L`` [rad] solving eq. 41, ``LAMBDA = Phi^2(phi, theta_L)/2``.

    ``phi``: field angle in (0, pi] [rad]; ``load``: ``LAMBDA = M B A L^2/(E I) >= 0`` [-].
    Returns ``theta_L`` in [0, phi] (the non-inflectional branch, theta increasing along
    the rod; it rounds to ``phi`` once ``phi - theta_L`` is below an ulp, roughly
    ``LAMBDA > 1e3``: use :func:`tip_misalignment` for the gap itself).  For ``phi = pi`` the straight column ``theta_L = 0`` is returned up to
    ``LAMBDA_cr = pi^2/4`` (eq. 58) and the buckled branch ``theta_L > 0`` above it.
    Vectorised over broadcast array inputs; scalars give a float.  Raises ``ValueError``
    for ``phi`` outside (0, pi] or a negative / non-finite ``load``.
    """
    phi_a = _check_phi(phi)
    load_a = _check_load(load)
    return _elementwise(lambda p, lam: _solve_scalar(p, lam)[0], phi_a, load_a)


def tip_misalignment(phi, load):
    """``phi - theta_L`` [rad], computed directly (no cancellation) from eq. 41.

    Same inputs as :func:`tip_angle`.  At large loads it follows the near-alignment
    asymptote ``8 tan(phi/4) exp(-sqrt(LAMBDA))`` and underflows to 0 only when that does.
    """
    phi_a = _check_phi(phi)
    load_a = _check_load(load)
    return _elementwise(lambda p, lam: _solve_scalar(p, lam)[1], phi_a, load_a)


def tip_position(phi, load):
    """Tip position ``(delta_x/L, delta_y/L)`` [-] (eq. 46, with X, Y of eq. 45).

    Same inputs as :func:`tip_angle`; returns a pair of floats (or of broadcast arrays).
    """
    phi_a = _check_phi(phi)
    load_a = _check_load(load)

    def one(p: float, lam: float):
        th, al = _solve_scalar(p, lam)
        return _tip_from_angles(p, th, al, lam)

    return _elementwise(one, phi_a, load_a, nout=2)


def tip_position_from_angle(phi, theta_l):
    """Tip position ``(delta_x/L, delta_y/L)`` [-] for a given tip angle (eqs. 45-46).

    ``phi`` in (0, pi], ``0 <= theta_l <= phi`` [rad]; ``theta_l = phi`` gives the
    fully aligned limit ``(cos phi, sin phi)``.
    """
    phi_a = _check_phi(phi)
    th_a = _check_theta_l(phi_a, theta_l)
    return _elementwise(lambda p, th: _tip_from_angles(p, th, p - th), phi_a, th_a, nout=2)


def _carlson_np(alpha_top, delta, alpha_l: float):
    """Vectorised ``(Phi, D, a)`` for the stretch of rod between angle ``alpha_top`` and the tip."""
    a = np.sqrt(np.sin(0.5 * (alpha_top + alpha_l)) * np.sin(0.5 * delta))
    kp = math.sin(0.5 * alpha_l)
    k = math.cos(0.5 * alpha_l)
    b = np.sin(0.5 * (math.pi - alpha_top)) * kp
    x = b * b
    y = x + kp * kp * a * a
    z = a * a + x
    with np.errstate(invalid="ignore", divide="ignore"):
        rf = elliprf(x, y, z)
        rd = elliprd(x, z, y)
        big_phi = np.where(a > 0, _SQRT2 * a * rf, 0.0)
        d = np.where(a > 0, kp * kp * a * (rf + (k * k / 3.0) * a * a * rd), 0.0)
    return big_phi, d, a


def centerline(phi, load, num_points: int = 201):
    """Deformed centreline for scalar ``phi`` [rad] in (0, pi] and ``load`` = LAMBDA >= 0.

    Returns ``(xy, theta)``: ``xy`` of shape ``(num_points, 2)`` with ``(x/L, y/L)`` at
    ``s = linspace(0, 1, num_points)`` and the tangent angle ``theta(s)`` [rad].

    Arc length from the tip to a point of angle ``alpha = phi - theta`` is the partial
    integral of eq. 37, ``Phi(alpha; alpha_L)/Phi(phi; alpha_L)``, inverted by bisection
    in ``log(alpha - alpha_L)``; positions are the partial integrals of eq. 43 in closed
    form (see module docstring).  Accuracy ~1e-15 in theta and positions.
    """
    if np.ndim(phi) or np.ndim(load):
        raise ValueError("centerline takes scalar phi and load")
    p = float(_check_phi(phi))
    lam = float(_check_load(load))
    num_points = int(num_points)
    if num_points < 2:
        raise ValueError(f"num_points must be >= 2; got num_points={num_points}")
    s = np.linspace(0.0, 1.0, num_points)
    theta_l, alpha_l = _solve_scalar(p, lam)
    if theta_l == 0.0:
        return np.column_stack([s, np.zeros_like(s)]), np.zeros_like(s)
    if alpha_l < _TINY:
        root = math.sqrt(lam)
        tq = math.tan(0.25 * p)
        u = np.exp(-root * s)
        alpha = 4.0 * np.arctan(tq * u)
        theta = p - alpha
        along = s - (4.0 / root) * (1.0 / (1.0 + (tq * u) ** 2) - 1.0 / (1.0 + tq * tq))
        perp = -(4.0 * tq / root) * (1.0 / (1.0 + tq * tq) - u / (1.0 + (tq * u) ** 2))
    else:
        phi_tot, d_tot, a_tot = _carlson_np(np.array([p]), np.array([theta_l]), alpha_l)
        phi_tot, d_tot, a_tot = float(phi_tot[0]), float(d_tot[0]), float(a_tot[0])
        sigma = 1.0 - s  # arc length measured from the tip
        lo = np.full(num_points, math.log(1e-300))
        hi = np.full(num_points, math.log(theta_l))
        for _ in range(75):  # bisection in log(delta); 75 halvings of ~700 reach 1 ulp
            mid = 0.5 * (lo + hi)
            dm = np.exp(mid)
            val = _carlson_np(alpha_l + dm, dm, alpha_l)[0] / phi_tot
            above = val > sigma
            hi = np.where(above, mid, hi)
            lo = np.where(above, lo, mid)
        delta = np.exp(0.5 * (lo + hi))
        delta[0] = theta_l
        delta[-1] = 0.0
        _, d_pt, a_pt = _carlson_np(alpha_l + delta, delta, alpha_l)
        theta = theta_l - delta
        along = s - 2.0 * _SQRT2 * (d_tot - d_pt) / phi_tot
        perp = -2.0 * _SQRT2 * (a_tot - a_pt) / phi_tot
    c, sn = math.cos(p), math.sin(p)
    xy = np.column_stack([along * c - perp * sn, along * sn + perp * c])
    xy[0] = 0.0
    theta[0] = 0.0
    return xy, theta


def critical_load() -> float:
    """Buckling load ``LAMBDA_cr = M B_cr A L^2/(E I) = pi^2/4`` for ``phi = pi`` (eq. 58) [-]."""
    return CRITICAL_LOAD


def critical_field(magnetization, youngs_modulus, second_moment, area, length):
    """Critical field ``B_cr = pi^2 E I / (4 M A L^2)`` [T] for ``phi = pi`` (eq. 58).

    SI inputs: ``magnetization`` M [A/m] > 0, ``youngs_modulus`` E [Pa],
    ``second_moment`` I [m^4], ``area`` A [m^2], ``length`` L [m] (all > 0).
    """
    m = _check_positive("magnetization", magnetization)
    e = _check_positive("youngs_modulus", youngs_modulus)
    i = _check_positive("second_moment", second_moment)
    a = _check_positive("area", area)
    ell = _check_positive("length", length)
    out = CRITICAL_LOAD * e * i / (m * a * ell**2)
    return float(out) if np.ndim(out) == 0 else out


def critical_mb_over_g_rectangular(length_over_thickness):
    """``M B_cr / G = pi^2 C^2 / (16 L^2)`` [-] for a rectangular beam with ``E = 3G`` (eq. 59).

    ``length_over_thickness`` = L/C > 0, C the thickness in the bending plane.
    """
    r = _check_positive("length_over_thickness", length_over_thickness)
    out = math.pi**2 / (16.0 * r**2)
    return float(out) if np.ndim(out) == 0 else out


_SECTION_FACTOR = {
    # LAMBDA = factor * (M B / G) * slenderness^2, with E = 3G (incompressible)
    "rectangular": 4.0,  # A/I = 12/C^2  ->  LAMBDA = 12 MB L^2/(E C^2)   (eq. 51)
    "circular": 16.0 / 3.0,  # A/I = 16/D^2  ->  LAMBDA = 16 MB L^2/(E D^2)
}


def _section_factor(section: str) -> float:
    try:
        return _SECTION_FACTOR[section]
    except KeyError:
        raise ValueError(
            f"section must be one of {sorted(_SECTION_FACTOR)}; got section={section!r}"
        ) from None


def load_from_mb_over_g(mb_over_g, slenderness, section: str = "rectangular"):
    """``LAMBDA`` from the normalised field ``M B / G`` [-] assuming ``E = 3G`` (eq. 51).

    ``slenderness`` is L/C (rectangular: C the thickness in the bending plane) or L/D
    (circular: D the diameter).  Rectangular: ``LAMBDA = 4 (MB/G)(L/C)^2``; circular:
    ``LAMBDA = (16/3) (MB/G)(L/D)^2``.
    """
    f = _section_factor(section)
    mbg = _check_nonnegative("mb_over_g", mb_over_g)
    r = _check_positive("slenderness", slenderness)
    out = f * mbg * r**2
    return float(out) if np.ndim(out) == 0 else out


def mb_over_g_from_load(load, slenderness, section: str = "rectangular"):
    """Normalised field ``M B / G`` [-] giving load ``LAMBDA`` (inverse of :func:`load_from_mb_over_g`)."""
    f = _section_factor(section)
    lam = _check_load(load)
    r = _check_positive("slenderness", slenderness)
    out = lam / (f * r**2)
    return float(out) if np.ndim(out) == 0 else out


def uniaxial_stretch(mb_over_g):
    """Uniaxial stretch ``lambda`` [-] of an incompressible neo-Hookean bar, ``lambda - 1/lambda^2 = MB/G`` (eq. 55).

    ``mb_over_g``: finite real (negative for a field against the magnetisation).  The left
    side is increasing on ``lambda > 0`` so the root is unique (bracketed ``brentq``).
    """
    c = np.asarray(mb_over_g, dtype=float)
    bad = ~np.isfinite(c)
    if np.any(bad):
        raise ValueError(f"mb_over_g must be finite; got mb_over_g={_first_bad(c, bad)!r}")

    def one(cv: float) -> float:
        # f(v) = v - 1/v^2 - c is increasing; f(lo) <= 0 <= f(hi) on the brackets below.
        if cv == 0.0:
            return 1.0
        lo, hi = (1.0, 1.0 + cv) if cv > 0 else (1.0 / math.sqrt(1.0 - cv), 1.0)
        return brentq(lambda v: v - 1.0 / (v * v) - cv, lo, hi, xtol=1e-16, rtol=_RTOL)

    return _elementwise(one, c)

"""PyElastica peer for the hard-magnetic cantilever error-vs-runtime benchmark.

Problem
-------
A planar cantilever of length ``L`` is clamped at the origin along ``+x``.  It
carries a uniform axial remanent magnetisation ``M`` [A/m] and sits in a
uniform field ``B`` at angle ``phi`` from ``+x`` in the xy-plane.  With a
circular section of radius ``r`` (``A = pi r^2``, ``I = pi r^4 / 4``) the
dimensionless load is ``load = Lambda = M |B| A L^2 / (E I)`` and the
equilibrium is the hard-magnetic elastica

    theta'' + Lambda sin(phi - theta) = 0,   theta(0) = 0,  theta'(1) = 0.

Because the field is uniform the net magnetic force vanishes, so the internal
force of the equilibrium is zero everywhere: PyElastica's shearable,
extensible Cosserat rod has *exactly* the elastica as its continuum
equilibrium, and everything measured here is discretisation + stopping error.

The peer runs PyElastica (``CosseratRod`` + ``PositionVerlet``) dynamically
from the straight state, with the field switched on at ``t = 0``, under
``AnalyticalLinearDamper`` until a residual criterion is met (see
:func:`solve_pyelastica`).

Magnetic torque
---------------
:class:`UniformMagneticTorque` is a ``elastica.NoForces`` subclass, the way
MagnetoPyElastica's ``MagneticForces`` works: per element the lab-frame dipole
is ``m = V M d3`` (``V = A dl`` the element rest volume, ``d3`` the tangent
director) and PyElastica stores torques in the material frame, so

    external_torques[:, k] += Q_k (m_k x B) = V_k M e3 x (Q_k B).

Clamps
------
``clamp="default"``  ``OneEndFixedBC`` on node 0 and element 0's directors,
    rod from the origin with length ``L``.  The director clamp acts at the
    first element's midpoint ``s = dl/2``: first-order error in ``dl``.
``clamp="shifted"``  the rod starts at ``-dl/2`` along ``x`` and has length
    ``L n / (n - 1/2)`` (``dl = L / (n - 1/2)``), so the clamped first element's
    midpoint sits at the origin and the free length from there to the last node
    is exactly ``L``: a cell-centred Dirichlet condition, second order.
    Positions are reported relative to the origin; ``s = L`` is the last node.

Settings (measured, see ``DT_SAFETY`` / ``DEFAULT_DAMPING_FACTOR`` / ``_Residual``)
------------------------------------------------------------------------------
* ``dt = 0.9 x dt_limit_estimate``: with ``r = 0.42 mm`` the element-rotation
  (bending + *shear*) zig-zag mode, not the axial wave, limits the step once
  ``dl`` is comparable to ``r``, so ``dt/(dl/c)`` is 0.53 (n=25), 0.75 (50),
  0.85 (100), 0.89 (n=200), ``c = sqrt(E/rho)``.
* ``AnalyticalLinearDamper(uniform_damping_constant = 1.6 x omega_1 estimate)``
  (about critical damping of the first bending mode).
* Stop: max free-node speed / (L omega_c) < ``tol`` at two consecutive checks;
  the resulting tip-angle stopping error is <~ ``tol`` rad (5e-6 deg at 1e-6).
* First JIT ever ~22 s (numba ``cache=True`` then makes it ~0.4 s per process);
  it is done by :func:`_warmup` before any timing.

Run ``python -m bench.peers.pyelastica_cantilever`` for the self-check table
(phi = 90 deg, Lambda = 5, n = 25/50/100, both clamps, ~10 s).
"""

from __future__ import annotations

import logging
import math
import time as _time
from typing import Any

import numpy as np

try:  # guarded import: PyElastica is an optional benchmark dependency
    from numba import njit
    from elastica.boundary_conditions import OneEndFixedBC
    from elastica.dissipation import AnalyticalLinearDamper, LaplaceDissipationFilter
    from elastica.external_forces import NoForces
    from elastica.modules import BaseSystemCollection, Constraints, Damping, Forcing
    from elastica.rod.cosserat_rod import CosseratRod
    from elastica.timestepper.symplectic_steppers import PositionVerlet
except ImportError as _exc:  # pragma: no cover - depends on the environment
    raise ImportError(
        "PyElastica is not installed: pip install -e '.[bench]' "
        f"(needed by bench.peers.pyelastica_cantilever; original error: {_exc})"
    ) from _exc

__all__ = [
    "solve_pyelastica",
    "UniformMagneticTorque",
    "DT_SAFETY",
    "DEFAULT_DAMPING_FACTOR",
    "characteristic_frequency",
    "stable_dt",
    "dt_limit_estimate",
    "first_mode_estimate",
]

#: Time step as a fraction of :func:`dt_limit_estimate` (bending+shear zig-zag
#: mode).  The measured PositionVerlet limit (bisection, 2e4 and 1e5 steps,
#: phi = 90 deg, Lambda = 5, r = 0.42 mm, L = 24.6 mm) is 0.962-0.995 x the
#: estimate for n = 10..200, i.e. 0.27 (n=10), 0.57 (25), 0.80 (50), 0.93 (100),
#: 0.98 (200) x dl/sqrt(E/rho); 0.9 keeps >= 6 % margin everywhere.
DT_SAFETY = 0.9

#: Default ``AnalyticalLinearDamper`` uniform damping constant in units of
#: :func:`first_mode_estimate` (~3.516 omega_c sqrt(1 + Lambda/(pi/2)^2)).
#: Steps-to-tol is minimised at critical damping of the first bending mode; the
#: sweep (n = 25 and 50, tol 1e-6, steps are mesh independent in sim time) gave
#: optima ~1.75 (phi = 45..90 deg), ~1.6 (135..150 deg), ~1.1 (170 deg); 1.6
#: is within ~10 % of the optimum for phi <= 150 deg and stays on the
#: (cheaper) under-damped side.  LaplaceDissipationFilter adds nothing here.
DEFAULT_DAMPING_FACTOR = 1.6

_CLAMPS = ("default", "shifted")


# --------------------------------------------------------------------------
# magnetic forcing
# --------------------------------------------------------------------------
@njit(cache=True)
def _magnetic_torque_kernel(directors, volume, magnetization, field, out):
    """out[:, k] += V_k M e3 x (Q_k B)  (material frame)."""
    n = volume.shape[0]
    for k in range(n):
        # field in the material frame: b = Q_k B (rows of Q_k are d1, d2, d3)
        b0 = directors[0, 0, k] * field[0] + directors[0, 1, k] * field[1] + directors[0, 2, k] * field[2]
        b1 = directors[1, 0, k] * field[0] + directors[1, 1, k] * field[1] + directors[1, 2, k] * field[2]
        mk = magnetization * volume[k]
        # e3 x b = (-b1, b0, 0)
        out[0, k] += -mk * b1
        out[1, k] += mk * b0


class UniformMagneticTorque(NoForces):
    """Torque of a uniform field on an axially magnetised rod (material frame).

    Parameters
    ----------
    magnetization : float
        Remanent magnetisation magnitude ``M`` [A/m], along the tangent
        director ``d3`` of every element.
    field : array_like, shape (3,)
        Uniform lab-frame flux density ``B`` [T].
    """

    def __init__(self, magnetization: float, field: np.ndarray) -> None:
        super().__init__()
        self.magnetization = float(magnetization)
        self.field = np.asarray(field, dtype=np.float64).reshape(3).copy()

    def apply_torques(self, system: Any, time: np.float64 = np.float64(0.0)) -> None:
        _magnetic_torque_kernel(
            system.director_collection,
            system.volume,
            self.magnetization,
            self.field,
            system.external_torques,
        )

    def add_torque_to(self, system: Any, out: np.ndarray) -> None:
        """Add the material-frame torque of ``system``'s current state to ``out``."""
        _magnetic_torque_kernel(
            system.director_collection, system.volume, self.magnetization, self.field, out
        )


class _Simulator(BaseSystemCollection, Constraints, Forcing, Damping):
    pass


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _section(radius: float) -> tuple[float, float]:
    area = math.pi * radius**2
    inertia = math.pi * radius**4 / 4.0
    return area, inertia


def characteristic_frequency(length: float, radius: float, youngs_modulus: float, density: float) -> float:
    """``omega_c = sqrt(E I / (rho A L^4))`` [rad/s]."""
    area, inertia = _section(radius)
    return math.sqrt(youngs_modulus * inertia / (density * area * length**4))


_BETA1_SQ = 1.8751040687119611**2  # first cantilever eigenvalue (beta_1 L)^2 = 3.516


def first_mode_estimate(load: float, omega_c: float) -> float:
    """Rough first bending frequency of the magnetically loaded cantilever [rad/s].

    ``omega_1 ~ 3.516 omega_c sqrt(1 + |Lambda| / (pi/2)^2)``: the unloaded
    cantilever value times the magnetic stiffening of the lowest rotational
    mode (``Lambda`` added to its static eigenvalue ``(pi/2)^2``; exact for a
    tip aligned with the field, an over-estimate otherwise).  Only used to
    scale the default damping.
    """
    return _BETA1_SQ * omega_c * math.sqrt(1.0 + abs(load) / (math.pi / 2) ** 2)


def _element_length(length: float, n_elements: int, clamp: str) -> float:
    return length / n_elements if clamp == "default" else length / (n_elements - 0.5)


_ALPHA_SHEAR = 27.0 / 28.0  # PyElastica's shear correction factor (straight_rod)


def dt_limit_estimate(length: float, n_elements: int, radius: float, youngs_modulus: float,
                      density: float, poisson_ratio: float = 0.5, clamp: str = "shifted") -> float:
    """Estimated PositionVerlet stability limit ``2 / omega_max`` [s].

    ``omega_max`` is the zig-zag element-rotation mode, stiffened by bending
    (``4 EI / dl``) *and* by shear (``alpha G A dl``) against the element's
    rotary inertia ``rho I dl`` (the axial zig-zag mode gives the same first
    term):

        omega_max^2 = 4 E / (rho dl^2) + 4 alpha G / (rho r^2)

    so ``dt_max = 1 / sqrt(E/(rho dl^2) + alpha G/(rho r^2))``.  For ``dl << r``
    this is the familiar ``dl / sqrt(E/rho)``; once ``dl`` is comparable to the
    radius the shear-rotation mode takes over and ``dt_max -> r sqrt(rho/(alpha G))``.
    """
    dl = _element_length(length, n_elements, clamp)
    shear = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return 1.0 / math.sqrt(youngs_modulus / (density * dl**2) + _ALPHA_SHEAR * shear / (density * radius**2))


def stable_dt(length: float, n_elements: int, radius: float, youngs_modulus: float, density: float,
              poisson_ratio: float = 0.5, clamp: str = "shifted", safety: float = DT_SAFETY) -> float:
    """``safety * dt_limit_estimate(...)`` -- the default time step."""
    return safety * dt_limit_estimate(length, n_elements, radius, youngs_modulus, density,
                                      poisson_ratio, clamp)


def _quiet_inertia_warning(record: logging.LogRecord) -> bool:
    return "Mass moment of inertia matrix smaller than tolerance" not in record.getMessage()


def _straight_rod(n_elements, start, rod_length, radius, density, youngs_modulus, poisson_ratio):
    return CosseratRod.straight_rod(
        n_elements,
        start,
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        rod_length,
        radius,
        density,
        youngs_modulus=youngs_modulus,
        shear_modulus=youngs_modulus / (2.0 * (1.0 + poisson_ratio)),
    )


def _build(phi, load, n_elements, clamp, length, radius, youngs_modulus, magnetization,
           density, poisson_ratio, dt, damping, damper, filter_order):
    area, inertia = _section(radius)
    b_mag = load * youngs_modulus * inertia / (magnetization * area * length**2)
    field = b_mag * np.array([math.cos(phi), math.sin(phi), 0.0])

    dl = _element_length(length, n_elements, clamp)
    if clamp == "default":
        start, rod_length = np.zeros(3), length
    else:
        start, rod_length = np.array([-0.5 * dl, 0.0, 0.0]), n_elements * dl

    sim = _Simulator()
    # J = rho I dl ~ 1e-14 kg m^2 trips PyElastica's absolute-tolerance sanity
    # warning (harmless: the inverse is well conditioned); silence just that.
    root = logging.getLogger()
    root.addFilter(_quiet_inertia_warning)
    try:
        rod = _straight_rod(
            n_elements, start, rod_length, radius, density, youngs_modulus, poisson_ratio
        )
    finally:
        root.removeFilter(_quiet_inertia_warning)
    sim.append(rod)
    sim.constrain(rod).using(
        OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
    )
    magnet = UniformMagneticTorque(magnetization, field)
    sim.add_forcing_to(rod).using(UniformMagneticTorque, magnetization=magnetization, field=field)
    if damper in ("linear", "both") and damping > 0.0:
        sim.dampen(rod).using(AnalyticalLinearDamper, uniform_damping_constant=damping, time_step=dt)
    if damper in ("laplace", "both"):
        sim.dampen(rod).using(LaplaceDissipationFilter, filter_order=int(filter_order))
    sim.finalize()
    return sim, rod, magnet, field


class _Residual:
    """Dimensionless residuals of the free degrees of freedom (node 0 / element 0 clamped).

    * ``velocity`` = max_i |v_i| / (L omega_c)   (free nodes 1..n)  -- the stop criterion;
    * ``spin``     = max_j |omega_j| / omega_c   (free elements 1..n-1);
    * ``force``    = max_i |F_int,i + F_ext,i| / l_i / (E I / L^3)  (``l_i`` the node's
      lumped length: the unbalanced force per unit length in units of EI/L^3,
      i.e. the resultant per unit *dimensionless* length in units of EI/L^2);
    * ``torque``   = max_j |tau_int,j + tau_ext,j| / dl_j / (E I / L^2).

    Why velocity: the static residuals hit a round-off floor that grows like
    ~n^3, because PyElastica's shear/stretch stiffness (EA / (EI/L^2) = 4 L^2/r^2
    ~ 1.4e4 here, times 1/dl per node) amplifies the ~1e-13..1e-12 strain
    round-off: at phi=90 deg, Lambda=5 the force floor is 1.6e-7 (n=50),
    1e-6 (100), 5e-6 (200), 3e-5 (400) and the torque/spin floors reach
    ~1e-6 / 3e-7 at n=400, so ``tol = 1e-6`` would never be met.  The nodal
    speed keeps decaying (<1e-9 at n=400) and, near critical damping of the
    first mode, ``velocity ~ omega_1/omega_c * |x - x_eq| / L``.
    """

    def __init__(self, rod, magnet, length, youngs_modulus, inertia, omega_c):
        dl = np.asarray(rod.rest_lengths, dtype=np.float64)
        lumped = np.zeros(dl.size + 1)
        lumped[:-1] += 0.5 * dl
        lumped[1:] += 0.5 * dl
        ei = youngs_modulus * inertia
        self.rod, self.magnet = rod, magnet
        self.f_scale = (length**3 / ei) / lumped[1:]
        self.t_scale = (length**2 / ei) / dl[1:]
        self.v_scale = 1.0 / (length * omega_c)
        self.w_scale = 1.0 / omega_c
        self.ext_t = np.zeros((3, dl.size))

    def velocity(self) -> float:
        v = self.rod.velocity_collection[:, 1:]
        return float(np.sqrt(np.max(np.einsum("ij,ij->j", v, v)))) * self.v_scale

    def all(self, time: float) -> dict:
        """All four residuals (one extra internal-force evaluation)."""
        rod = self.rod
        rod.compute_internal_forces_and_torques(np.float64(time))
        self.ext_t[:] = 0.0
        self.magnet.add_torque_to(rod, self.ext_t)
        f = rod.internal_forces[:, 1:] + rod.external_forces[:, 1:]
        t = rod.internal_torques[:, 1:] + self.ext_t[:, 1:]
        w = rod.omega_collection[:, 1:]
        return {
            "velocity": self.velocity(),
            "spin": float(np.sqrt(np.max(np.einsum("ij,ij->j", w, w)))) * self.w_scale,
            "force": float(np.max(np.sqrt(np.einsum("ij,ij->j", f, f)) * self.f_scale)),
            "torque": float(np.max(np.sqrt(np.einsum("ij,ij->j", t, t)) * self.t_scale)),
        }

    def __call__(self, time: float, criterion: str = "velocity") -> float:
        if criterion == "velocity":
            return self.velocity()
        return max(self.all(time).values())


def _planar_tip_angle(positions: np.ndarray) -> float:
    """Unwrapped angle (about +z) of the last segment relative to +x."""
    seg = np.diff(positions[:2], axis=1)  # (2, n)
    ref = np.concatenate([[[1.0], [0.0]], seg[:, :-1]], axis=1)
    cross = ref[0] * seg[1] - ref[1] * seg[0]
    dot = ref[0] * seg[0] + ref[1] * seg[1]
    return float(np.sum(np.arctan2(cross, dot)))


_WARMED = False
_DIVERGED = 1e8  # residual above which the run is declared unstable
_CONFIRM = 2  # consecutive checks below tol (guards against a turning point)


def _warmup() -> float:
    """Trigger numba JIT (stepper, forcing, dampers, residual) on a tiny rod."""
    global _WARMED
    t0 = _time.perf_counter()
    if not _WARMED:
        for clamp, damper in (("shifted", "both"), ("default", "linear")):
            sim, rod, magnet, _ = _build(
                math.pi / 2, 1.0, 6, clamp, 0.0246, 0.42e-3, 9.09e5, 144e3, 1000.0, 0.5,
                1e-6, 10.0, damper, 3,
            )
            res = _Residual(rod, magnet, 0.0246, 9.09e5, _section(0.42e-3)[1], 10.0)
            stepper = PositionVerlet()
            t = np.float64(0.0)
            for _ in range(3):
                t = stepper.step(sim, t, np.float64(1e-6))
            res(float(t))
            res.all(float(t))
            _planar_tip_angle(rod.position_collection)
        _WARMED = True
    return _time.perf_counter() - t0


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def solve_pyelastica(
    phi: float,
    load: float,
    n_elements: int,
    *,
    clamp: str = "shifted",
    length: float = 0.0246,
    radius: float = 0.42e-3,
    youngs_modulus: float = 3 * 303e3,
    magnetization: float = 144e3,
    density: float = 1000.0,
    poisson_ratio: float = 0.5,
    dt: float | None = None,
    dt_safety: float = DT_SAFETY,
    damping: float | None = None,
    damping_factor: float = DEFAULT_DAMPING_FACTOR,
    damper: str = "linear",
    filter_order: int = 3,
    max_time: float | None = None,
    tol: float = 1e-6,
    criterion: str = "velocity",
    check_every: int | None = None,
    progress: bool = False,
) -> dict:
    """Damped-dynamics equilibrium of the hard-magnetic cantilever with PyElastica.

    Parameters
    ----------
    phi : float
        Field angle from ``+x`` [rad].
    load : float
        ``Lambda = M |B| A L^2 / (E I)``; ``|B|`` is derived from it.
    n_elements : int
        Number of Cosserat elements (``>= 4``).
    clamp : {"shifted", "default"}
        See module docstring.
    dt : float, optional
        Time step [s]; default ``dt_safety * dt_limit_estimate(...)``, which is
        ``~dt_safety * dl / sqrt(E/rho)`` only while ``dl << r`` (see
        :func:`dt_limit_estimate`).
    damping : float, optional
        ``AnalyticalLinearDamper`` uniform damping constant [1/s]; default
        ``damping_factor * first_mode_estimate(load, omega_c)`` (~critical).
    damper : {"linear", "laplace", "both"}
        ``"laplace"`` uses only ``LaplaceDissipationFilter(filter_order)``.
    max_time : float, optional
        Simulated-time cap [s]; default ``400 / omega_c``.
    tol : float
        Stop when the residual is below ``tol`` at two consecutive checks.
    criterion : {"velocity", "all"}
        ``"velocity"`` (default): residual = max free-node speed / (L omega_c).
        ``"all"``: max of that, the element spin / omega_c and the unbalanced
        force (per length, / (EI/L^3)) and torque (per length, / (EI/L^2))
        densities -- stricter, but stalls on a round-off floor for n >~ 100
        (see :class:`_Residual`).  All four are returned in ``final_residuals``.
    check_every : int, optional
        Steps between residual checks; default ~``0.01 / (omega_c dt)``.
    progress : bool
        Print the residual at every check.

    Returns
    -------
    dict with ``tip_angle`` [rad, +z sense, i.e. toward +y positive],
    ``tip_position_over_L`` (tip at ``s = L`` relative to the clamp point at the
    origin), ``centerline_over_L`` (all nodes, shape ``(n+1, 3)``),
    ``centerline_s_over_L`` (their arc-length from the clamp point; the first
    node is at ``-dl/2`` for the shifted clamp), ``steps``, ``sim_time``,
    ``wall_time_s`` (stepping + checks only, after JIT warm-up),
    ``setup_time_s`` (rod construction + finalize), ``warmup_time_s`` (JIT,
    non-zero only on the first call of the process), ``dt``, ``damping``,
    ``converged`` (criterion met before ``max_time``), ``diverged``,
    ``residual`` (last value of the stop criterion), ``final_residuals``
    (velocity/spin/force/torque at the end), ``criterion``, ``tol``, ``clamp``,
    ``n_elements``, ``field`` [T], ``omega_c``, ``check_every``.
    """
    if clamp not in _CLAMPS:
        raise ValueError(f"clamp must be one of {_CLAMPS}, got {clamp!r}")
    if criterion not in ("velocity", "all"):
        raise ValueError(f"criterion must be 'velocity' or 'all', got {criterion!r}")
    if damper not in ("linear", "laplace", "both"):
        raise ValueError(f"unknown damper {damper!r}")
    n_elements = int(n_elements)
    if n_elements < 4:
        raise ValueError("n_elements must be >= 4")

    warmup_time = _warmup()

    t_setup = _time.perf_counter()
    area, inertia = _section(radius)
    omega_c = characteristic_frequency(length, radius, youngs_modulus, density)
    if dt is None:
        dt = stable_dt(length, n_elements, radius, youngs_modulus, density, poisson_ratio,
                       clamp, dt_safety)
    dt = float(dt)
    if damping is None:
        damping = damping_factor * first_mode_estimate(load, omega_c)
    damping = float(damping)
    if max_time is None:
        max_time = 400.0 / omega_c
    if check_every is None:
        check_every = max(1, int(round(0.01 / (omega_c * dt))))
    check_every = int(check_every)

    sim, rod, magnet, field = _build(
        phi, load, n_elements, clamp, length, radius, youngs_modulus, magnetization,
        density, poisson_ratio, dt, damping, damper, filter_order,
    )
    residual_fn = _Residual(rod, magnet, length, youngs_modulus, inertia, omega_c)
    stepper = PositionVerlet()
    setup_time = _time.perf_counter() - t_setup

    max_steps = int(math.ceil(max_time / dt))
    sim_time = np.float64(0.0)
    dt64 = np.float64(dt)
    steps = 0
    residual = math.inf
    converged = False
    finite = True
    below = 0
    t0 = _time.perf_counter()
    while steps < max_steps:
        n_block = min(check_every, max_steps - steps)
        for _ in range(n_block):
            sim_time = stepper.step(sim, sim_time, dt64)
        steps += n_block
        residual = residual_fn(float(sim_time), criterion)
        if progress:
            print(f"  step {steps:8d}  t={float(sim_time):.4e}  residual={residual:.3e}")
        if not math.isfinite(residual) or residual > _DIVERGED:
            finite = False
            break
        below = below + 1 if residual < tol else 0
        if below >= _CONFIRM:
            converged = True
            break
    wall_time = _time.perf_counter() - t0
    final_residuals = residual_fn.all(float(sim_time)) if finite else {}

    pos = np.array(rod.position_collection, dtype=np.float64)
    dl = float(rod.rest_lengths[0])
    s0 = 0.0 if clamp == "default" else -0.5 * dl
    s = s0 + np.concatenate([[0.0], np.cumsum(rod.rest_lengths)])
    return {
        "tip_angle": _planar_tip_angle(pos) if finite else float("nan"),
        "diverged": not finite,
        "tip_position_over_L": pos[:, -1] / length,
        "centerline_over_L": pos.T / length,
        "centerline_s_over_L": s / length,
        "steps": steps,
        "sim_time": float(sim_time),
        "wall_time_s": wall_time,
        "setup_time_s": setup_time,
        "warmup_time_s": warmup_time,
        "dt": dt,
        "damping": damping,
        "damper": damper,
        "converged": converged,
        "residual": residual,
        "tol": tol,
        "criterion": criterion,
        "final_residuals": final_residuals,
        "clamp": clamp,
        "n_elements": n_elements,
        "field": field,
        "omega_c": omega_c,
        "check_every": check_every,
    }


# --------------------------------------------------------------------------
# reference + self-check (used only by __main__ / tuning helpers)
# --------------------------------------------------------------------------
def _shooting_reference(phi: float, load: float) -> dict:
    """High-accuracy shooting for theta'' + load sin(phi - theta) = 0 (rtol 1e-12).

    Returns the lowest-energy solution among all roots of theta'(1; k) = 0,
    k = theta'(0) in [-|load|-1, |load|+1].
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def rhs(_s, y):
        th, k, _x, _y, _e = y
        return [k, -load * math.sin(phi - th), math.cos(th), math.sin(th),
                0.5 * k * k - load * math.cos(phi - th)]

    def shoot(k0):
        sol = solve_ivp(rhs, (0.0, 1.0), [0.0, k0, 0.0, 0.0, 0.0], method="DOP853",
                        rtol=1e-12, atol=1e-13)
        return sol.y[:, -1]

    kmax = abs(load) + 1.0
    grid = np.linspace(-kmax, kmax, 401)
    vals = [shoot(k)[1] for k in grid]
    best = None
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if fa == 0.0 or fa * fb < 0.0:
            k0 = brentq(lambda k: shoot(k)[1], a, b, xtol=1e-15, rtol=1e-15, maxiter=200)
            end = shoot(k0)
            if best is None or end[4] < best[1][4]:
                best = (k0, end)
    if best is None:
        raise RuntimeError("no shooting root found")
    k0, end = best
    return {"tip_angle": float(end[0]), "tip_position_over_L": np.array([end[2], end[3], 0.0]),
            "theta_prime_0": k0, "energy": float(end[4])}


def _self_check(phi_deg: float = 90.0, load: float = 5.0, ns=(25, 50, 100)) -> list[dict]:
    phi = math.radians(phi_deg)
    ref = _shooting_reference(phi, load)
    print(f"phi = {phi_deg:g} deg, Lambda = {load:g}: reference tip angle "
          f"{math.degrees(ref['tip_angle']):.9f} deg, tip/L = "
          f"({ref['tip_position_over_L'][0]:.9f}, {ref['tip_position_over_L'][1]:.9f})")
    rows = []
    hdr = (f"{'n':>5} {'clamp':>8} {'dt [s]':>10} {'steps':>8} {'wall [s]':>9} "
           f"{'err [deg]':>11} {'|dtip|/L':>10} {'residual':>9} conv")
    print(hdr)
    print("-" * len(hdr))
    for clamp in ("default", "shifted"):
        for n in ns:
            out = solve_pyelastica(phi, load, n, clamp=clamp)
            err = math.degrees(out["tip_angle"] - ref["tip_angle"])
            dtip = float(np.linalg.norm(out["tip_position_over_L"] - ref["tip_position_over_L"]))
            rows.append({"n": n, "clamp": clamp, "err_deg": err, "dtip": dtip, **out})
            print(f"{n:5d} {clamp:>8} {out['dt']:10.3e} {out['steps']:8d} {out['wall_time_s']:9.3f} "
                  f"{err:+11.3e} {dtip:10.3e} {out['residual']:9.2e} {out['converged']}")
    for clamp in ("default", "shifted"):
        r = [row for row in rows if row["clamp"] == clamp]
        orders = [math.log(abs(a["err_deg"]) / abs(b["err_deg"])) / math.log(b["n"] / a["n"])
                  for a, b in zip(r[:-1], r[1:])]
        print(f"observed tip-angle order ({clamp}): " + ", ".join(f"{o:.2f}" for o in orders))
    return rows


if __name__ == "__main__":
    t_start = _time.perf_counter()
    print(f"JIT warm-up: {_warmup():.1f} s")
    _self_check()
    print(f"total: {_time.perf_counter() - t_start:.1f} s")

"""Building a batch of rods: :class:`RodBuilder` collects rods (geometry, material,
magnetisation, boundary conditions) as :class:`RodSpec` records and :meth:`RodBuilder.finalize`
turns them into a :class:`~warp_rods.rod.model.Model` (the device arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .frames import check_frame, transport
from .model import Model
from .sections import CircularSection, RectangularSection
from ..validation import (
    check_device,
    check_finite,
    check_int_at_least,
    check_positive,
    check_range,
    check_vector,
)

#: Default base frame: d1 = +y, d2 = +z, t = +x (columns).
DEFAULT_BASE_FRAME = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

#: PDMS with 20 vol% NdFeB particles (0.8·965 + 0.2·7500 kg/m³).
DEFAULT_DENSITY = 2270.0


def _rotation_from_vector(w: np.ndarray) -> np.ndarray:
    """Rotation matrix exp([w]×) (Rodrigues)."""
    a = float(np.linalg.norm(w))
    if a < 1e-300:
        return np.eye(3)
    k = w / a
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * kx + (1.0 - math.cos(a)) * (kx @ kx)


@dataclass
class RodSpec:
    """One rod as the builder recorded it (SI; per-edge arrays of length N). The model keeps
    these as :attr:`Model.rods` (each rod's ``section``, ``clamped`` and ``pinned`` nodes)."""

    segments: int
    length: float
    rest_positions: np.ndarray  # (N+1, 3) world, at the base pose
    rest_d1: np.ndarray  # (N, 3) material d1 of each rest edge
    base_frame: np.ndarray  # (3, 3)
    stretch: np.ndarray  # (N,) E·A [N]
    bend: np.ndarray  # (N, 2) E·I1, E·I2 [N·m²]
    twist: np.ndarray  # (N,) G·J [N·m²]
    mass_per_length: np.ndarray  # (N,) ρA [kg/m]
    polar_inertia_per_length: np.ndarray  # (N,) ρ(I1+I2) [kg·m]
    area: np.ndarray  # (N,) [m²]
    radius: np.ndarray  # (N,) contact radius [m]: the circle's radius, a rectangle's half-diagonal
    magnetization: np.ndarray  # (N, 3) [A/m] in the material frame (d1, d2, t)
    rest_twist: float  # [rad/m], added to the twist of the rest frames
    clamped: bool
    pinned: list[int] = field(default_factory=list)
    youngs_modulus: float | np.ndarray = 0.0  # [Pa]: a float for a uniform rod, else (N,) per edge
    section: CircularSection | RectangularSection | tuple | None = None  # a tuple of N: per edge


def _per_edge_sections(section, n: int) -> tuple:
    """``section`` (one section, or a sequence of ``n``, one per edge) as a tuple of ``n``."""
    kinds = (CircularSection, RectangularSection)
    if isinstance(section, kinds):
        return (section,) * n
    if isinstance(section, (list, tuple)) and len(section) == n and all(isinstance(x, kinds) for x in section):
        return tuple(section)
    raise ValueError(f"section must be a CircularSection or RectangularSection, or a sequence of {n} of them "
                     f"(one per edge), got {section!r}")


def _per_edge_modulus(youngs_modulus, n: int) -> np.ndarray:
    """Young's modulus as an (n,) array [Pa] from a scalar or a per-edge array; each entry > 0."""
    e = np.asarray(youngs_modulus, dtype=float)
    if e.ndim == 0:
        return np.full(n, check_positive("youngs_modulus", float(e), "Pa"))
    if e.shape != (n,):
        raise ValueError(f"youngs_modulus must be a positive number or an ({n},) array (one per edge) in Pa, "
                         f"got shape {e.shape}")
    bad = np.flatnonzero(~(np.isfinite(e) & (e > 0.0)))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"youngs_modulus[{k}] must be finite and > 0 Pa (valid range (0, inf)), got {e[k]!r}")
    return e.copy()


def _contact_radius(section) -> float:
    """Radius of the smallest circle about the centerline that holds the section [m]."""
    if isinstance(section, CircularSection):
        return float(section.radius)
    return 0.5 * math.hypot(section.width, section.thickness)


class RodBuilder:
    """Collects rods, then :meth:`finalize` builds one batched :class:`Model`.

    All quantities in SI. Example::

        builder = RodBuilder()
        builder.add_rod(length=0.0246, segments=100, section=CircularSection(0.4e-3),
                        youngs_modulus=909e3, magnetization=(0.0, 0.0, 114e3))
        model = builder.finalize(device="cpu")
    """

    def __init__(self) -> None:
        self._rods: list[RodSpec] = []
        self.gravity: np.ndarray | None = None

    @property
    def rod_count(self) -> int:
        return len(self._rods)

    def set_gravity(self, gravity=(0.0, 0.0, -9.81)) -> None:
        """Enable the gravity term with acceleration ``gravity`` [m/s²] (world frame)."""
        self.gravity = check_vector("gravity", gravity)

    def add_rod(
        self,
        *,
        length: float,
        segments: int,
        section: CircularSection | RectangularSection,
        youngs_modulus: float,
        poisson_ratio: float = 0.5,
        density: float = DEFAULT_DENSITY,
        magnetization=(0.0, 0.0, 0.0),
        base_position=None,
        base_frame=None,
        clamped: bool = True,
        rest_curvature=(0.0, 0.0),
        rest_twist: float = 0.0,
        rest_positions=None,
        pinned_nodes=(),
        stretch_scale: float = 1.0,
    ) -> int:
        """Add one rod and return its index.

        Args:
            length: arc length L [m] of the rest centerline.
            segments: number of edges N (N+1 nodes), ≥ 1.
            section: cross-section (area, I1, I2, J): one for the whole rod, or a sequence of N
                sections, one per edge (a graded wire: per-edge stiffness and contact radius).
            youngs_modulus: E [Pa]: a number, or an (N,) array, one per edge (a soft tip on a
                stiff body). Every stiffness of an edge (E·A, E·I1, E·I2, G·J) uses its own E.
            poisson_ratio: ν in (−1, 0.5]; shear modulus G = E/(2(1+ν)). Default 0.5 (incompressible elastomer).
            density: ρ [kg/m³] (inertia of the dynamic solvers and gravity).
            magnetization: remanent magnetisation density [A/m] in the material frame (d1, d2, t):
                a 3-vector for a uniform rod, or an (N, 3) array per edge (zero rows: passive edges).
            base_position: position of node 0 (s = 0) [m], world frame (default: the origin, or
                ``rest_positions[0]``).
            base_frame: 3×3 rotation with columns (d1, d2, t) of the material frame at s = 0
                (default d1 = +y, d2 = +z, t = +x).
            clamped: clamp position and orientation (with twist) at s = 0; otherwise the end is free.
            rest_curvature: natural material curvatures (κ1, κ2) [1/m] about (d1, d2), constant along the rod.
            rest_twist: natural twist rate [rad/m].
            rest_positions: optional (N+1, 3) rest centerline [m] in world coordinates (overrides
                ``length``'s straight or curved construction; ``length`` must equal its arc length).
            pinned_nodes: node indices (0…N) whose positions are fixed.
            stretch_scale: multiplies E·A (1 = physical; < 1 softens stretching, e.g. for explicit baselines).
        """
        length = check_positive("length", length, "m")
        n = check_int_at_least("segments", segments, 1)
        sections = _per_edge_sections(section, n)
        e_mod = _per_edge_modulus(youngs_modulus, n)
        nu = check_range("poisson_ratio", poisson_ratio, -1.0, 0.5, low_open=True)
        rho = check_positive("density", density, "kg/m^3")
        stretch_scale = check_positive("stretch_scale", stretch_scale)
        base = check_vector("base_position", (0.0, 0.0, 0.0) if base_position is None else base_position)
        frame = check_frame("base_frame", DEFAULT_BASE_FRAME if base_frame is None else base_frame)
        kappa = np.asarray(rest_curvature, dtype=float)
        if kappa.shape != (2,):
            raise ValueError(f"rest_curvature must be (kappa1, kappa2) in 1/m, got {rest_curvature!r}")
        check_finite("rest_curvature", kappa)
        check_finite("rest_twist", rest_twist)

        mag = np.asarray(magnetization, dtype=float)
        if mag.shape == (3,):
            mag = np.tile(mag, (n, 1))
        if mag.shape != (n, 3):
            raise ValueError(f"magnetization must be a 3-vector or an ({n}, 3) array in A/m, got shape {mag.shape}")
        check_finite("magnetization", mag)

        h = length / n
        if rest_positions is not None:
            pos = np.asarray(rest_positions, dtype=float)
            if pos.shape != (n + 1, 3):
                raise ValueError(f"rest_positions must have shape ({n + 1}, 3), got {pos.shape}")
            check_finite("rest_positions", pos)
            seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
            if np.any(seg <= 0.0):
                raise ValueError("rest_positions has coincident consecutive nodes (zero-length edge)")
            if abs(seg.sum() - length) > 1e-9 * length:
                raise ValueError(f"length ({length}) must equal the arc length of rest_positions ({seg.sum()})")
            tangents = np.diff(pos, axis=0) / seg[:, None]
            if np.dot(tangents[0], frame[:, 2]) <= -1.0 + 1e-12:
                raise ValueError("rest_positions: the first edge points against base_frame's t; give a base_frame "
                                 "whose third column is the rod's initial direction")
            if n > 1 and np.min(np.einsum("ij,ij->i", tangents[:-1], tangents[1:])) <= -1.0 + 1e-12:
                raise ValueError("rest_positions folds back on itself (two consecutive edges antiparallel)")
            if np.any(kappa) or rest_twist != 0.0:
                raise ValueError("rest_curvature/rest_twist are taken from rest_positions' shape; do not give both")
            if base_position is not None and np.max(np.abs(base - pos[0])) > 1e-12 * max(1.0, np.max(np.abs(pos))):
                raise ValueError(f"base_position {base.tolist()} must equal rest_positions[0] {pos[0].tolist()} "
                                 "(or be omitted)")
            d1 = np.empty((n, 3))
            prev_t, prev_d1 = frame[:, 2], frame[:, 0]
            for j in range(n):
                d1[j] = transport(prev_t, tangents[j], prev_d1)
                prev_t, prev_d1 = tangents[j], d1[j]
        elif not np.any(kappa) and rest_twist == 0.0:
            # straight rod along the base tangent (the common case: no per-edge loop)
            pos = base + np.outer(np.arange(n + 1) * h, frame[:, 2])
            d1 = np.tile(frame[:, 0], (n, 1))
        else:
            # Integrate the frame with constant (κ1, κ2, τ) exactly over each edge; the edge
            # direction is the frame's t at the edge midpoint. The discrete rest strains are
            # then measured on this polygon, so the rest state is stress free by construction.
            w = np.array([kappa[0], kappa[1], float(rest_twist)]) * h
            step = _rotation_from_vector(w)
            half = _rotation_from_vector(0.5 * w)
            pos = np.empty((n + 1, 3))
            d1 = np.empty((n, 3))
            pos[0] = base
            f = frame.copy()
            for j in range(n):
                fm = f @ half
                pos[j + 1] = pos[j] + h * fm[:, 2]
                d1[j] = fm[:, 0]
                f = f @ step
            rest_twist = 0.0  # already in the frames

        pinned = []
        for k in pinned_nodes:
            if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
                raise ValueError(f"pinned_nodes entries must be integer node indices in [0, {n}], got {k!r}")
            pinned.append(int(k))
        pinned = sorted(set(pinned))
        for k in pinned:
            if not 0 <= k <= n:
                raise ValueError(f"pinned_nodes entries must be node indices in [0, {n}], got {k}")

        area = np.array([sec.area for sec in sections])
        i12 = np.array([sec.second_moments for sec in sections])  # (N, 2): I1, I2
        torsion = np.array([sec.torsion_constant for sec in sections])
        g_mod = e_mod / (2.0 * (1.0 + nu))
        uniform_e = bool(np.all(e_mod == e_mod[0]))
        uniform_section = all(sec is sections[0] for sec in sections) or all(sec == sections[0] for sec in sections)
        self._rods.append(
            RodSpec(
                segments=n,
                length=length,
                rest_positions=pos,
                rest_d1=d1,
                base_frame=frame,
                stretch=e_mod * area * stretch_scale,
                bend=e_mod[:, None] * i12,
                twist=g_mod * torsion,
                mass_per_length=rho * area,
                polar_inertia_per_length=rho * i12.sum(axis=1),
                area=area,
                radius=np.array([_contact_radius(sec) for sec in sections]),
                magnetization=mag,
                rest_twist=float(rest_twist),
                clamped=bool(clamped),
                pinned=pinned,
                youngs_modulus=float(e_mod[0]) if uniform_e else e_mod,
                section=sections[0] if uniform_section else sections,
            )
        )
        return len(self._rods) - 1

    def finalize_shards(self, shards: int, device: str = "cpu") -> list[Model]:
        """Split the rods, in order, into ``shards`` models of nearly equal size (for
        :func:`warp_rods.solvers.parallel.relax_parallel`, one CPU thread per shard)."""
        device = check_device(device)
        shards = check_int_at_least("shards", shards, 1)
        if not self._rods:
            raise ValueError("RodBuilder has no rods: call add_rod() first")
        if shards > len(self._rods):
            raise ValueError(f"shards must be in [1, {len(self._rods)}] (the rod count), got {shards}")
        bounds = np.linspace(0, len(self._rods), shards + 1).round().astype(int)
        return [Model(self._rods[a:b], self.gravity, device) for a, b in zip(bounds[:-1], bounds[1:])]

    def finalize(self, device: str = "cpu") -> Model:
        """Build the :class:`Model` on ``device`` (e.g. ``"cpu"``, ``"cuda:0"``)."""
        device = check_device(device)
        if not self._rods:
            raise ValueError("RodBuilder has no rods: call add_rod() first")
        return Model(self._rods, self.gravity, device)




__all__ = ["DEFAULT_BASE_FRAME", "DEFAULT_DENSITY", "RodBuilder", "RodSpec", "check_frame"]

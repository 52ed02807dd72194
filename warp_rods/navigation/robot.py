"""The magnetic guidewire: a long passive body with a soft, magnetised distal segment.

Defaults and their sources (SI units):

* **Diameter 0.6 mm** (radius 0.3 mm): Kim, Parada, Liu & Zhao, "Ferromagnetic soft continuum
  robots", Sci. Robot. 4, eaax7329 (2019) — submillimetre robots of a few hundred µm diameter, a
  hydrogel skin on a polymer body with dispersed NdFeB microparticles.
* **Magnetised tip: 5 mm long, remanent magnetisation 114 kA/m along the axis, Young's modulus
  909 kPa**: the NdFeB–elastomer composite of the same group (Wang, Kim, Guo & Zhao, the
  hard-magnetic elastica this project implements, Sec. 3.1: G = 303 kPa, E = 3G; the paper prints
  M = 144 kA/m, a typo for 114 kA/m: Zhao et al., JMPS 2019, whose samples it uses, print
  |B_r| = 0.143 T, i.e. M = B_r/μ0 = 114 kA/m, which gives the paper's 3.9 mT buckling field;
  Kim et al. 2019 report magnetisations of order 100 kA/m and steer with fields of tens of mT).
  In 20 mT the tip's load Λ = M·B·A·L_tip²/(E·I) = 4·M·B·L_tip²/(E·r²) ≈ 2.8: a bend of several
  tens of degrees, enough to pick a branch.
* **Body: effective Young's modulus 100 MPa** over the full 0.6 mm section (E·I ≈ 6.4e-7 N·m²),
  the bending stiffness of a ≈ 0.12 mm nitinol core (E ≈ 60 GPa) inside the polymer: a body much
  stiffer than the tip, so that pushing transmits force (Kim et al. 2019 add a nitinol core for
  pushability; the ETH mCR simulator's instrument, Dreyfus, Boehler & Nelson 2022, uses 170 MPa
  body / 21 MPa tip). **Distal body: 20 MPa** (a core tapered to ≈ 80 µm) over the 40 mm behind
  the tip, graded linearly to the proximal modulus over the next 20 mm — as neuro guidewires taper
  their core: with the stiff body right behind the tip, the wire cannot follow the 60°-in-6 mm
  bifurcations of the phantom (measured: seed 101's aneurysm is reached with it, missed without).

Discretisation (non-uniform, through ``RodBuilder.add_rod(rest_positions=...)``): edges of
``tip_edge`` (0.5 mm) over the magnetised segment, growing smoothly (ratio ≤ ``growth`` per edge,
default 1.15) up to ``fine_edge`` over the first ``fine_length`` (30 mm) from the tip, then up
to ``max_edge`` proximally. The rod is clamped at its proximal end (node 0); the tip is node N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..rod.builder import DEFAULT_DENSITY, RodBuilder
from ..rod.sections import CircularSection
from ..validation import check_positive, check_range, check_vector

#: Defaults (see the module docstring for the sources).
DEFAULT_RADIUS = 0.3e-3  # m
DEFAULT_TIP_LENGTH = 5.0e-3  # m
DEFAULT_TIP_MODULUS = 909e3  # Pa
DEFAULT_BODY_MODULUS = 100e6  # Pa (effective, nitinol-cored body)
DEFAULT_DISTAL_MODULUS = 20e6  # Pa (the tapered distal body)
DEFAULT_MAGNETIZATION = 114e3  # A/m, axial, tip only (Zhao et al. 2019: |B_r| = 0.143 T)


@dataclass(frozen=True)
class GuidewireSpec:
    """Geometry, material and discretisation of the guidewire (SI).

    Attributes:
        length: total length L [m] (proximal clamp to tip).
        radius: section radius [m] (also the contact radius).
        tip_length: length of the magnetised distal segment [m].
        tip_modulus, body_modulus: Young's moduli [Pa] of the tip and of the (proximal) body.
        distal_modulus, distal_length, taper_length: the body's modulus over ``distal_length``
            behind the tip [Pa, m], graded linearly to ``body_modulus`` over ``taper_length``.
        magnetization: axial remanent magnetisation of the tip [A/m] (the body is passive).
        poisson_ratio: ν (G = E/(2(1+ν))).
        density: ρ [kg/m³] (no gravity in the navigation scenes; kept for completeness).
        tip_edge, fine_edge, max_edge: edge lengths [m] over the tip, the fine distal region,
            and proximally.
        fine_length: length of the fine distal region, measured from the tip [m].
        growth: largest ratio between neighbouring edge lengths.
    """

    length: float
    radius: float = DEFAULT_RADIUS
    tip_length: float = DEFAULT_TIP_LENGTH
    tip_modulus: float = DEFAULT_TIP_MODULUS
    body_modulus: float = DEFAULT_BODY_MODULUS
    distal_modulus: float = DEFAULT_DISTAL_MODULUS
    distal_length: float = 40e-3
    taper_length: float = 20e-3
    magnetization: float = DEFAULT_MAGNETIZATION
    poisson_ratio: float = 0.5
    density: float = DEFAULT_DENSITY
    tip_edge: float = 0.5e-3
    fine_edge: float = 1.0e-3
    fine_length: float = 30e-3
    max_edge: float = 4.0e-3
    growth: float = 1.15

    def __post_init__(self):
        check_positive("length", self.length, "m")
        check_positive("radius", self.radius, "m")
        check_positive("tip_length", self.tip_length, "m")
        if self.tip_length >= self.length:
            raise ValueError(f"tip_length ({self.tip_length} m) must be shorter than the rod length ({self.length} m)")
        check_positive("tip_modulus", self.tip_modulus, "Pa")
        check_positive("body_modulus", self.body_modulus, "Pa")
        check_positive("distal_modulus", self.distal_modulus, "Pa")
        if not (self.distal_length >= 0.0 and self.taper_length >= 0.0):
            raise ValueError(f"distal_length and taper_length must be >= 0 m, got {self.distal_length}, "
                             f"{self.taper_length}")
        if not (math.isfinite(self.magnetization) and self.magnetization >= 0.0):
            raise ValueError(f"magnetization must be >= 0 A/m and finite, got {self.magnetization}")
        check_positive("tip_edge", self.tip_edge, "m")
        check_positive("fine_edge", self.fine_edge, "m")
        check_positive("max_edge", self.max_edge, "m")
        check_positive("fine_length", self.fine_length, "m")
        check_range("growth", self.growth, 1.0, 2.0, low_open=True)
        if not self.tip_edge <= self.fine_edge <= self.max_edge:
            raise ValueError(f"edge lengths must satisfy tip_edge <= fine_edge <= max_edge, got "
                             f"{self.tip_edge}, {self.fine_edge}, {self.max_edge} m")

    @property
    def section(self) -> CircularSection:
        return CircularSection(self.radius)

    def tip_load(self, field: float) -> float:
        """Dimensionless load Λ = M·B·A·L_tip²/(E_tip·I) of the tip in a field of ``field`` [T]."""
        sec = self.section
        return self.magnetization * field * sec.area * self.tip_length**2 / (self.tip_modulus * sec.second_moments[0])


def max_edge_for(route_clearance) -> float:
    """Longest (proximal) edge for a lumen [m]: the median wall clearance along the route, within
    1.5–5 mm. The proximal part of the wire ends up in the vessel too; an edge much longer than
    the lumen radius cuts bends by l²/(8R) (0.4 mm for 4 mm edges on a 5 mm bend), so a slid warm
    start would fail the clearance check and each increment would cost hundreds of iterations."""
    return float(np.clip(np.median(np.asarray(route_clearance, float)), 1.5e-3, 5e-3))


def edge_lengths(spec: GuidewireSpec) -> np.ndarray:
    """Edge lengths [m] from the proximal end (index 0) to the tip, summing to ``spec.length``.

    From the tip backwards: ⌈L_tip/tip_edge⌉ equal edges exactly over the magnetised segment,
    then edges growing by at most ``growth`` per edge toward ``fine_edge`` (within
    ``fine_length`` of the tip) and ``max_edge`` beyond; the proximal remainder is spread evenly
    over edges no longer than ``max_edge`` (and no longer than ``growth``× their neighbour).
    """
    n_tip = max(1, math.ceil(spec.tip_length / spec.tip_edge - 1e-9))
    h_tip = spec.tip_length / n_tip
    edges = [h_tip] * n_tip
    sigma = spec.tip_length  # distance from the tip
    h = h_tip
    while True:
        cap = spec.fine_edge if sigma < spec.fine_length else spec.max_edge
        h = min(h * spec.growth, cap) if h < cap else cap
        remaining = spec.length - sigma
        if remaining <= 0.0:
            break
        if remaining <= h * 1.5 or (h >= spec.max_edge * (1 - 1e-12) and sigma >= spec.fine_length):
            # spread the rest evenly over edges of at most max(h, …)
            count = max(1, math.ceil(remaining / h - 1e-9))
            edges.extend([remaining / count] * count)
            break
        edges.append(h)
        sigma += h
    return np.array(edges[::-1])


def guidewire_rest_positions(spec: GuidewireSpec, base_position, direction) -> np.ndarray:
    """Straight rest centerline (N+1, 3) [m] from ``base_position`` along unit ``direction``."""
    d = check_vector("direction", direction, nonzero=True)
    d = d / np.linalg.norm(d)
    s = np.concatenate([[0.0], np.cumsum(edge_lengths(spec))])
    return np.asarray(base_position, float)[None, :] + s[:, None] * d[None, :]


def frame_from_tangent(t) -> np.ndarray:
    """A proper rotation (columns d1, d2, t) with third column ``t`` (d1 chosen ⟂ t, deterministic)."""
    t = np.asarray(t, float)
    t = t / np.linalg.norm(t)
    helper = np.array([0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    d1 = np.cross(helper, t)
    d1 /= np.linalg.norm(d1)
    d2 = np.cross(t, d1)
    return np.column_stack([d1, d2, t])


@dataclass
class Guidewire:
    """A built guidewire: the model, its spec, and which edges are magnetised.

    Attributes:
        model: the :class:`~warp_rods.rod.model.Model` (one rod, clamped at node 0).
        spec: the :class:`GuidewireSpec`.
        edge_lengths: rest edge lengths [m], proximal → tip.
        tip_edges: indices of the magnetised edges (the distal ``tip_length``).
        arc_length: rest arc length of every node from the proximal end [m], (N+1,).
    """

    model: object
    spec: GuidewireSpec
    edge_lengths: np.ndarray
    tip_edges: np.ndarray
    arc_length: np.ndarray

    @property
    def segments(self) -> int:
        return len(self.edge_lengths)

    @property
    def tip_base_node(self) -> int:
        """Node where the magnetised segment starts (the body–tip junction)."""
        return int(self.tip_edges[0])


def build_guidewire(spec: GuidewireSpec, base_position, direction, *, device: str = "cpu") -> Guidewire:
    """Build the guidewire as a straight rod from ``base_position`` [m] along ``direction``
    (node 0 clamped there, tip at ``base_position + length·direction``)."""
    lengths = edge_lengths(spec)
    n = len(lengths)
    d = check_vector("direction", direction, nonzero=True)
    d = d / np.linalg.norm(d)
    pos = guidewire_rest_positions(spec, base_position, d)
    s = np.concatenate([[0.0], np.cumsum(lengths)])
    mid_from_tip = spec.length - 0.5 * (s[:-1] + s[1:])
    tip = np.flatnonzero(mid_from_tip < spec.tip_length)
    mag = np.zeros((n, 3))
    mag[tip, 2] = spec.magnetization
    behind_tip = mid_from_tip - spec.tip_length  # distance of each edge's midpoint behind the tip
    ramp = np.clip((behind_tip - spec.distal_length) / max(spec.taper_length, 1e-300), 0.0, 1.0)
    moduli = spec.distal_modulus + (spec.body_modulus - spec.distal_modulus) * ramp
    moduli[tip] = spec.tip_modulus
    builder = RodBuilder()
    builder.add_rod(length=float(s[-1]), segments=n, section=spec.section, youngs_modulus=moduli,
                          poisson_ratio=spec.poisson_ratio, density=spec.density, magnetization=mag,
                          base_frame=frame_from_tangent(d), clamped=True, rest_positions=pos)
    model = builder.finalize(device=device)
    return Guidewire(model=model, spec=spec, edge_lengths=lengths, tip_edges=tip, arc_length=s)


__all__ = ["GuidewireSpec", "Guidewire", "build_guidewire", "edge_lengths", "max_edge_for", "guidewire_rest_positions",
           "frame_from_tangent", "DEFAULT_RADIUS", "DEFAULT_TIP_LENGTH", "DEFAULT_TIP_MODULUS",
           "DEFAULT_BODY_MODULUS", "DEFAULT_DISTAL_MODULUS", "DEFAULT_MAGNETIZATION"]

"""Ready-made set-ups shared by scenes, benchmarks and tests.

The reference cantilever: clamped at the origin along +x with the material frame d1 = +y,
d2 = +z, t = +x at the base; SI defaults from the paper's material (Sec. 3.1: G = 303 kPa, so
E = 3G = 909 kPa for an incompressible elastomer; M = 114 kA/m: the paper prints 144 kA/m, a typo,
see :data:`DEFAULT_MAGNETIZATION`), L = 24.6 mm and a circular
section of radius 0.4 mm (L/D ≈ 31), or a rectangle (thickness along d1, width along d2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fields import UniformField
from .builder import DEFAULT_DENSITY, RodBuilder
from .sections import CircularSection, RectangularSection
from ..validation import check_nonnegative, check_positive, check_vector

DEFAULT_LENGTH = 0.0246  # m
DEFAULT_RADIUS = 0.4e-3  # m
DEFAULT_SHEAR_MODULUS = 303e3  # Pa (paper, Sec. 3.1)
DEFAULT_YOUNGS_MODULUS = 3.0 * DEFAULT_SHEAR_MODULUS  # Pa, incompressible: E = 3G
DEFAULT_MAGNETIZATION = 114e3  # A/m. The paper (Sec. 3.1) prints M = 144 kA/m, a typo: Zhao et al., JMPS 2019, whose samples it uses,
# print |Br| = 0.143 T, i.e. M = Br/mu0 = 114 kA/m, and 114 kA/m is what gives the paper's own buckling
# field of 3.9 mT (eq. 59 with G = 303 kPa, E = 3G, L/C = 20.5: B_cr = 0.0014678 G/M = 3.90 mT; 144 kA/m
# would give 3.09 mT).


@dataclass(frozen=True)
class CantileverSpec:
    """Geometry and material of a reference cantilever (SI)."""

    length: float = DEFAULT_LENGTH
    segments: int = 100
    radius: float | None = DEFAULT_RADIUS
    width: float | None = None
    thickness: float | None = None
    youngs_modulus: float = DEFAULT_YOUNGS_MODULUS
    poisson_ratio: float = 0.5
    magnetization: float = DEFAULT_MAGNETIZATION
    magnetization_dir: tuple[float, float, float] = (0.0, 0.0, 1.0)
    density: float = DEFAULT_DENSITY

    def section(self):
        if self.width is not None or self.thickness is not None:
            if self.width is None or self.thickness is None:
                raise ValueError("a rectangular section needs both width and thickness (m)")
            return RectangularSection(self.width, self.thickness)
        return CircularSection(self.radius)

    @property
    def bending_stiffness(self) -> float:
        """E·I for bending in the xy-plane (about d2 = +z) [N·m²]."""
        return self.youngs_modulus * self.section().second_moments[1]

    def field_for_load(self, load: float) -> float:
        """|B| [T] giving the dimensionless load Λ = M |B| A L² / (E I)."""
        check_nonnegative("load", load)
        check_positive("magnetization", self.magnetization, "A/m")
        a = self.section().area
        return load * self.bending_stiffness / (self.magnetization * a * self.length**2)

    def load_for_field(self, field: float) -> float:
        """Λ = M |B| A L² / (E I) for a field magnitude [T]."""
        a = self.section().area
        return self.magnetization * field * a * self.length**2 / self.bending_stiffness


def cantilever_model(spec: CantileverSpec, rod_count: int = 1, device: str = "cpu", *, gravity=None,
                     magnetization=None, base_frame=None):
    """Build a model of ``rod_count`` identical reference cantilevers."""
    d = check_vector("magnetization_dir", spec.magnetization_dir, nonzero=True)
    mag = d / np.linalg.norm(d) * spec.magnetization if magnetization is None else magnetization
    b = RodBuilder()
    if gravity is not None:
        b.set_gravity(gravity)
    sec = spec.section()
    for _ in range(rod_count):
        b.add_rod(length=spec.length, segments=spec.segments, section=sec, youngs_modulus=spec.youngs_modulus,
                  poisson_ratio=spec.poisson_ratio, density=spec.density, magnetization=mag, base_frame=base_frame)
    return b.finalize(device)


def planar_field(spec: CantileverSpec, phi, load, device: str = "cpu") -> UniformField:
    """Uniform field(s) in the xy-plane at angle(s) ``phi`` [rad] from +x with load(s) Λ (one per rod)."""
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    load = np.atleast_1d(np.asarray(load, dtype=float))
    phi, load = np.broadcast_arrays(phi, load)
    mags = np.array([spec.field_for_load(l) for l in load])
    b = np.stack([mags * np.cos(phi), mags * np.sin(phi), np.zeros_like(mags)], axis=1)
    return UniformField(b, rod_count=len(b), device=device)


def deg(x: float) -> float:
    return math.degrees(x)

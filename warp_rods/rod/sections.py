"""Cross-sections: area and second moments of area in the material frame (d1, d2).

``I1`` resists bending *about* d1 (curvature component κ·d1), ``I2`` bending about d2, ``J`` is
the torsion constant. All in SI: m² for areas, m⁴ for moments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..validation import check_positive


@dataclass(frozen=True)
class CircularSection:
    """Solid circular section of ``radius`` [m]: I1 = I2 = πr⁴/4, J = πr⁴/2 (exact)."""

    radius: float

    def __post_init__(self):
        check_positive("radius", self.radius, "m")

    @property
    def area(self) -> float:
        return math.pi * self.radius**2

    @property
    def second_moments(self) -> tuple[float, float]:
        i = math.pi * self.radius**4 / 4.0
        return i, i

    @property
    def torsion_constant(self) -> float:
        return math.pi * self.radius**4 / 2.0


@dataclass(frozen=True)
class RectangularSection:
    """Solid rectangle: ``thickness`` [m] along d1, ``width`` [m] along d2.

    With the cantilever convention (d1 = +y at the base) the soft bending of a thin strip
    (thickness < width) is in the plane of t and d1, about d2, with I2 = width·thickness³/12:
    the I = W C³/12 of the paper's eq. 51. The torsion constant uses the Saint-Venant series
    truncated as in Roark's formulas, J = a b³ [1/3 − 0.21 (b/a)(1 − b⁴/(12 a⁴))] with a ≥ b the
    long and short sides (error < 0.5 % for all aspect ratios).
    """

    width: float
    thickness: float

    def __post_init__(self):
        check_positive("width", self.width, "m")
        check_positive("thickness", self.thickness, "m")

    @property
    def area(self) -> float:
        return self.width * self.thickness

    @property
    def second_moments(self) -> tuple[float, float]:
        i1 = self.thickness * self.width**3 / 12.0  # about d1: the d2 extent (width) is the lever
        i2 = self.width * self.thickness**3 / 12.0  # about d2: the d1 extent (thickness) is the lever
        return i1, i2

    @property
    def torsion_constant(self) -> float:
        a, b = max(self.width, self.thickness), min(self.width, self.thickness)
        return a * b**3 * (1.0 / 3.0 - 0.21 * (b / a) * (1.0 - b**4 / (12.0 * a**4)))

"""The rod model: geometry and material (`builder`, `sections`, `presets`), the fixed device arrays
and the per-solve state (`model`), what may change between relaxations (`control`), the DOF layout
(`topology`), frames (`frames`), the kinematics the solvers share (`kinematics`) and the banded
LDLᵀ (`linalg`)."""

from .builder import RodBuilder
from .control import Control
from .model import Model, State
from .sections import CircularSection, RectangularSection

__all__ = ["RodBuilder", "Model", "State", "Control", "CircularSection", "RectangularSection"]

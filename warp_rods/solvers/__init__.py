"""Solvers: implicit damped dynamics (Newton near rest) and an explicit damped baseline."""

from .explicit import SolverExplicit
from .implicit import SolverImplicit
from .parallel import relax_parallel
from .result import CONVERGED, DIVERGED, FAILED, NOT_CONVERGED, SINGULAR, STATUS_NAMES, RelaxResult

__all__ = ["SolverImplicit", "SolverExplicit", "relax_parallel", "RelaxResult", "CONVERGED", "NOT_CONVERGED", "DIVERGED", "FAILED", "SINGULAR", "STATUS_NAMES"]

"""warp_rods: 3D discrete elastic rods on NVIDIA Warp for magnetically steered soft continuum robots.

Model / State / Control / Solver::

    import warp_rods as wr
    b = wr.RodBuilder()
    b.add_rod(length=0.0246, segments=100, section=wr.CircularSection(0.4e-3),
              youngs_modulus=909e3, magnetization=(0, 0, 114e3))
    model = b.finalize("cpu")
    state = model.state()
    control = model.control(wr.UniformField([0.0, 0.01, 0.0], model.rod_count, model.device))
    result = wr.SolverImplicit(model).relax(state, control)

SI units throughout (m, T, A/m, Pa, kg/m³, s). See docs/conventions.md for frames and signs.
"""

import warnings

import warp as wp

# Keep Warp's module-load log off the scenes' output (errors and warnings still show). No kernel
# here uses Warp's autodiff, so its notes about loops that are not differentiable do not apply.
wp.config.log_level = wp.LOG_WARNING
warnings.filterwarnings("ignore", message=".*detected mutated variable.*")

from .fields import UniformField, direction  # noqa: E402
from .rod import CircularSection, Control, Model, RectangularSection, RodBuilder, State  # noqa: E402
from .solvers import CONVERGED, DIVERGED, FAILED, NOT_CONVERGED, RelaxResult, SolverExplicit, SolverImplicit, relax_parallel  # noqa: E402

__all__ = [
    "CircularSection",
    "RectangularSection",
    "RodBuilder",
    "Model",
    "State",
    "Control",
    "UniformField",
    "direction",
    "SolverImplicit",
    "SolverExplicit",
    "relax_parallel",
    "RelaxResult",
    "CONVERGED",
    "NOT_CONVERGED",
    "DIVERGED",
    "FAILED",
]
__version__ = "0.1.0"

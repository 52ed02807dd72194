"""Analytical hard-magnetic elastica (Wang et al., "Hard-magnetic elastica", Secs. 2.3-4).

Pure NumPy/SciPy reference for a planar cantilever, clamped at ``s = 0`` along ``+x``,
axially magnetised, in a uniform field at angle ``phi`` from ``+x``: the tip angle
(eq. 41), tip position (eq. 46), centreline, buckling threshold (eqs. 58-59), uniaxial
stretch (eq. 55), workspace (Fig. 9b) and inverse problem (Fig. 10), plus an independent
``scipy.integrate.solve_bvp`` solution of eq. 33.  Angles are in radians, lengths are
divided by the rod length ``L``, and ``load`` is ``LAMBDA = M B A L^2 / (E I)``.
"""

from .elastica import (
    CRITICAL_LOAD,
    centerline,
    critical_field,
    critical_load,
    critical_mb_over_g_rectangular,
    load_for_tip_angle,
    load_from_mb_over_g,
    load_parameter,
    mb_over_g_from_load,
    phi_integral,
    tip_angle,
    tip_misalignment,
    tip_position,
    tip_position_from_angle,
    uniaxial_stretch,
)
from .reference import BvpReference, solve_bvp_reference
from .workspace import Workspace, inverse, tip_trajectory, workspace_boundary

__all__ = [
    "CRITICAL_LOAD",
    "BvpReference",
    "Workspace",
    "centerline",
    "critical_field",
    "critical_load",
    "critical_mb_over_g_rectangular",
    "inverse",
    "load_for_tip_angle",
    "load_from_mb_over_g",
    "load_parameter",
    "mb_over_g_from_load",
    "phi_integral",
    "solve_bvp_reference",
    "tip_angle",
    "tip_misalignment",
    "tip_position",
    "tip_position_from_angle",
    "tip_trajectory",
    "uniaxial_stretch",
    "workspace_boundary",
]

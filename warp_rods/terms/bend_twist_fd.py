"""The bend–twist term's reference Hessian by central differences of its analytic gradient
(``BendTwistTerm(hessian="finite_difference")``, what ``tests/test_hessians.py`` checks the closed
form against).

A module of its own: Warp builds (and, to hash a module, code-generates) every kernel of a module
it loads, and this one is never launched by a default solve (~65 ms of every process start when it
lived in :mod:`.bend_twist`).
"""

from __future__ import annotations

import warp as wp

from .._types import f64, vec3
from ..rod.topology import NODE_CLAMP, NODE_END
from .bend_twist_hessian import bend_twist_hessian_fd
from .bend_twist_stencil import add_stencil_hessian, gather_stencil, to_intrinsic

wp.set_module_options({"enable_backward": False})


@wp.kernel
def bend_twist_fd_hessian_kernel(
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    node_rod: wp.array(dtype=wp.int32),
    node_edge: wp.array(dtype=wp.int32),
    node_kind: wp.array(dtype=wp.int32),
    node_dof: wp.array(dtype=wp.int32),
    voronoi_length: wp.array(dtype=f64),
    stiffness: wp.array(dtype=vec3),
    rest_strain: wp.array(dtype=vec3),
    active: wp.array(dtype=wp.int32),
    # outputs
    band: wp.array2d(dtype=f64),
):
    """The reference Hessian (central differences of the analytic gradient) added to the band; the
    energy and gradient come from :func:`bend_twist_eval_kernel` (launched with ``hessian`` 0). A
    kernel of its own so that the analytic one carries no FD branch."""
    n = wp.tid()
    kind = node_kind[n]
    if kind == NODE_END:
        return
    rod = node_rod[n]
    if active[rod] == 0:
        return
    q, t0, a10, t1, a11 = gather_stencil(n, rod, kind, node_edge, x, theta, tangent, ref_d1, base_d1, base_tangent)
    vor = voronoi_length[n]
    kmin = int(0)
    vmin = int(0)
    if kind == NODE_CLAMP:
        kmin = 4
        vmin = 3
    h8 = bend_twist_hessian_fd(to_intrinsic(q), t0, a10, t1, a11, ref_twist[n], stiffness[n], rest_strain[n],
                               f64(1.0) / vor, vor, vmin)
    add_stencil_hessian(h8, band, node_dof[n] - 4, kmin)

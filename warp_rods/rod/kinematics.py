"""Kinematics kernels every solver shares: the prescribed base motion, the retraction that forms
a trial state from a step, and the commit of accepted trial states. One thread per rod (base,
retraction) or per node (commit); no allocation, so all are capturable."""

from __future__ import annotations

import warp as wp

from .._types import f64, vec3
from .frames import orthonormalize, parallel_transport, reference_twist
from .linalg import MODE_IDLE
from .topology import NODE_CLAMP

wp.set_module_options({"enable_backward": False})


@wp.func
def frame_matrix(d1: vec3, t: vec3):
    """Rotation with columns (d1, d2 = t × d1, t)."""
    d2 = wp.cross(t, d1)
    return wp.matrix_from_cols(d1, d2, t)


@wp.kernel
def apply_base_kernel(
    base_position: wp.array(dtype=vec3),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    node_prescribed: wp.array(dtype=wp.int32),
    prescribed_x: wp.array(dtype=vec3),
    rod_node_start: wp.array(dtype=wp.int32),
    rod_edge_start: wp.array(dtype=wp.int32),
    rod_clamped: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    node_kind: wp.array(dtype=wp.int32),
    # outputs (the state, updated in place)
    x: wp.array(dtype=vec3),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    state_base_position: wp.array(dtype=vec3),
    state_base_d1: wp.array(dtype=vec3),
    state_base_tangent: wp.array(dtype=vec3),
):
    """Put a rod where the control's boundary conditions say, before relaxing it.

    Clamped rods: if the control's base pose differs from the one the state belongs to, the whole
    rod is carried rigidly (x ↦ R(x − p_old) + p_new, frames rotated by R = F_new F_oldᵀ): the
    warm start of a moved base. Then node 0 goes to the base position and the first edge's frame
    and the reference twists that depend on it are updated. Prescribed nodes go to their values,
    and every edge frame of the rod is then parallel-transported to its new direction.
    """
    rod = wp.tid()
    ns = rod_node_start[rod]
    es = rod_edge_start[rod]
    n = rod_segments[rod]
    prescribed = int(0)
    for k in range(n + 1):
        if node_prescribed[ns + k] != 0:
            prescribed = 1
    if rod_clamped[rod] != 0:
        p_old = state_base_position[rod]
        p_new = base_position[rod]
        same = p_old == p_new and state_base_d1[rod] == base_d1[rod] and state_base_tangent[rod] == base_tangent[rod]
        if not same:
            r = frame_matrix(base_d1[rod], base_tangent[rod]) * wp.transpose(
                frame_matrix(state_base_d1[rod], state_base_tangent[rod]))
            for k in range(n + 1):
                x[ns + k] = r * (x[ns + k] - p_old) + p_new
            for j in range(n):
                tangent[es + j] = wp.normalize(r * tangent[es + j])
                ref_d1[es + j] = orthonormalize(r * ref_d1[es + j], tangent[es + j])
            state_base_position[rod] = p_new
            state_base_d1[rod] = base_d1[rod]
            state_base_tangent[rod] = base_tangent[rod]
        x[ns] = base_position[rod]
    if prescribed != 0:
        for k in range(n + 1):
            if node_prescribed[ns + k] != 0:
                x[ns + k] = prescribed_x[ns + k]
        t_prev = base_tangent[rod]
        a1_prev = base_d1[rod]
        for j in range(n):
            e = es + j
            tn = wp.normalize(x[ns + j + 1] - x[ns + j])
            a1 = orthonormalize(parallel_transport(tangent[e], tn, ref_d1[e]), tn)
            tangent[e] = tn
            ref_d1[e] = a1
            if j > 0 or node_kind[ns] == NODE_CLAMP:
                ref_twist[ns + j] = reference_twist(t_prev, a1_prev, tn, a1, ref_twist[ns + j])
            t_prev = tn
            a1_prev = a1
        return
    if rod_clamped[rod] == 0:
        return
    t_old = tangent[es]
    t_new = wp.normalize(x[ns + 1] - x[ns])
    a1 = orthonormalize(parallel_transport(t_old, t_new, ref_d1[es]), t_new)
    tangent[es] = t_new
    ref_d1[es] = a1
    ref_twist[ns] = reference_twist(base_tangent[rod], base_d1[rod], t_new, a1, ref_twist[ns])
    if n > 1:  # the next node's reference twist depends on edge 0's frame too
        ref_twist[ns + 1] = reference_twist(t_new, a1, tangent[es + 1], ref_d1[es + 1], ref_twist[ns + 1])


@wp.kernel
def retraction_mode_kernel(
    dof_fixed: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    retraction: int,
    # outputs
    linear_update: wp.array(dtype=wp.int32),
):
    """Position update of each rod from its fixed DOFs now: 0 the retraction chained from a fixed
    node 0, 1 the plain update (a node beyond 0 is held, and the chain would move it, or
    ``retraction`` is off), 2 the retraction re-centred (no node held)."""
    rod = wp.tid()
    ds = rod_dof_start[rod]
    n = rod_segments[rod]
    held_later = int(0)
    for k in range(1, n + 1):
        if dof_fixed[ds + 4 * k] != 0:
            held_later = 1
    mode = int(0)
    if retraction == 0 or held_later != 0:
        mode = 1
    elif dof_fixed[ds] == 0:
        mode = 2
    linear_update[rod] = mode


@wp.kernel
def retract_kernel(
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
    delta: wp.array(dtype=f64),
    scale: wp.array(dtype=f64),
    mode: wp.array(dtype=wp.int32),
    rod_node_start: wp.array(dtype=wp.int32),
    rod_edge_start: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    node_kind: wp.array(dtype=wp.int32),
    linear_update: wp.array(dtype=wp.int32),
    base_d1: wp.array(dtype=vec3),
    base_tangent: wp.array(dtype=vec3),
    # outputs
    x_out: wp.array(dtype=vec3),
    theta_out: wp.array(dtype=f64),
    tangent_out: wp.array(dtype=vec3),
    ref_d1_out: wp.array(dtype=vec3),
    ref_twist_out: wp.array(dtype=f64),
):
    """Trial state q ⊕ scale·δ per rod: the length-preserving retraction (``linear_update`` 0), the
    plain update x + δ (1), or the retraction re-centred on the plain update's centroid (2);
    reference frames by parallel transport, reference twists recomputed."""
    rod = wp.tid()
    if mode[rod] == MODE_IDLE:
        return
    ns = rod_node_start[rod]
    es = rod_edge_start[rod]
    ds = rod_dof_start[rod]
    n = rod_segments[rod]
    a = scale[rod]
    d0 = vec3(delta[ds], delta[ds + 1], delta[ds + 2]) * a
    xn = x[ns] + d0
    x_out[ns] = xn
    lin = linear_update[rod]
    t_prev = base_tangent[rod]
    a1_prev = base_d1[rod]
    for j in range(n):
        e = es + j
        dj = ds + 4 * j
        xa = x[ns + j]
        xb = x[ns + j + 1]
        db = vec3(delta[dj + 4], delta[dj + 5], delta[dj + 6]) * a
        xb_lin = xb + db
        xnew = xb_lin
        ev = xb - xa
        l = wp.length(ev)
        t = tangent[e]
        if lin != 1:
            de = db - vec3(delta[dj], delta[dj + 1], delta[dj + 2]) * a
            lnew = l + wp.dot(t, de)
            if lnew < f64(0.5) * l:
                lnew = wp.length(ev + de)  # far from the linear regime: plain update
            xnew = xn + wp.normalize(ev + de) * lnew
        x_out[ns + j + 1] = xnew
        tn = wp.normalize(xnew - xn)
        a1n = orthonormalize(parallel_transport(t, tn, ref_d1[e]), tn)
        tangent_out[e] = tn
        ref_d1_out[e] = a1n
        theta_out[e] = theta[e] + a * delta[dj + 3]
        node = ns + j
        if j > 0 or node_kind[node] == NODE_CLAMP:
            ref_twist_out[node] = reference_twist(t_prev, a1_prev, tn, a1n, ref_twist[node])
        else:
            ref_twist_out[node] = ref_twist[node]
        t_prev = tn
        a1_prev = a1n
        xn = xnew
    ref_twist_out[ns + n] = ref_twist[ns + n]
    if lin == 2:
        # a rod with no fixed DOF: the chain from node 0 turns a large linearised rotation into a
        # spurious translation; put the centroid where the linear update puts it
        shift = vec3()
        for k in range(n + 1):
            dk = ds + 4 * k
            shift = shift + x[ns + k] + vec3(delta[dk], delta[dk + 1], delta[dk + 2]) * a - x_out[ns + k]
        shift = shift / f64(n + 1)
        for k in range(n + 1):
            x_out[ns + k] = x_out[ns + k] + shift


@wp.kernel
def commit_kernel(
    accepted: wp.array(dtype=wp.int32),
    node_rod: wp.array(dtype=wp.int32),
    node_edge: wp.array(dtype=wp.int32),
    x_in: wp.array(dtype=vec3),
    theta_in: wp.array(dtype=f64),
    tangent_in: wp.array(dtype=vec3),
    ref_d1_in: wp.array(dtype=vec3),
    ref_twist_in: wp.array(dtype=f64),
    # outputs
    x: wp.array(dtype=vec3),
    theta: wp.array(dtype=f64),
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
):
    """Copy the trial state into the state for rods whose step was accepted."""
    n = wp.tid()
    rod = node_rod[n]
    if accepted[rod] == 0:
        return
    x[n] = x_in[n]
    ref_twist[n] = ref_twist_in[n]
    e = node_edge[n]
    if e >= 0:
        theta[e] = theta_in[e]
        tangent[e] = tangent_in[e]
        ref_d1[e] = ref_d1_in[e]


@wp.kernel
def fill_kernel(a: wp.array(dtype=f64), value: f64):
    a[wp.tid()] = value


__all__ = ["apply_base_kernel", "commit_kernel", "fill_kernel", "frame_matrix", "retract_kernel", "retraction_mode_kernel"]

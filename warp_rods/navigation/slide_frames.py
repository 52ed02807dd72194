"""The slid warm start's frames on the device: after the insertion writes the slid node positions
into a state, every edge's reference frame is parallel-transported from its old tangent to its new
one and the reference twists are recomputed (docs/conventions.md: time-parallel transport; the
reference twist at node 0 against the clamp frame). One thread per rod, one launch, no host copy
of the frames: the same formulas the host version used, in float64."""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64, vec3
from ..rod.frames import orthonormalize, parallel_transport, reference_twist
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})


@wp.kernel
def slide_frames_kernel(
    x: wp.array(dtype=vec3),
    rod_node_start: wp.array(dtype=wp.int32),
    rod_edge_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    clamp_tangent: vec3,
    clamp_d1: vec3,
    # outputs (the state's frames, updated in place)
    tangent: wp.array(dtype=vec3),
    ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64),
):
    """Edge j: t ← (x_{j+1} − x_j)/|…|, a1 ← a1 transported from the old t to the new one
    (orthonormalised); node j < N: the reference twist from edge j − 1's (new) frame to edge j's,
    unwrapped next to its old value, node 0 from the clamp frame (t, d1); the last node's is kept."""
    rod = wp.tid()
    ns = rod_node_start[rod]
    es = rod_edge_start[rod]
    n = rod_segments[rod]
    t_prev = clamp_tangent
    a1_prev = clamp_d1
    for j in range(n):
        e = es + j
        tn = wp.normalize(x[ns + j + 1] - x[ns + j])
        a1 = orthonormalize(parallel_transport(tangent[e], tn, ref_d1[e]), tn)
        ref_twist[ns + j] = reference_twist(t_prev, a1_prev, tn, a1, ref_twist[ns + j])
        tangent[e] = tn
        ref_d1[e] = a1
        t_prev = tn
        a1_prev = a1


def slide_frames(model, state, frame: np.ndarray) -> None:
    """Update ``state``'s tangents, reference frames and twists to its (new) node positions, the
    clamp's frame ``frame`` (columns d1, d2, t) for node 0's twist."""
    f = np.asarray(frame, float)
    key = tuple(f[:, 2]) + tuple(f[:, 0])
    clamp = _CLAMP.get(key)
    if clamp is None:
        # the same vec3 objects for the same frame: ``launch`` replays a recorded launch only for
        # arguments it has seen (objects by identity)
        clamp = _CLAMP[key] = (vec3(*f[:, 2]), vec3(*f[:, 0]))
        if len(_CLAMP) > 64:
            _CLAMP.pop(next(iter(_CLAMP)))
    launch(slide_frames_kernel, dim=model.rod_count, device=model.device,
           inputs=[state.x, model.rod_node_start, model.rod_edge_start, model.rod_segments, *clamp],
           outputs=[state.tangent, state.ref_d1, state.ref_twist])


_CLAMP: dict = {}  # clamp frame (t, d1) → its vec3 pair


__all__ = ["slide_frames", "slide_frames_kernel"]

"""Helpers shared by the tests (imported as `_helpers`; pytest puts tests/ on sys.path)."""

import math

import numpy as np
import warp_rods as wr
from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field


def relax_planar(spec, phis, loads, **solver_kw):
    """Relax one batched model holding one reference cantilever per (φ, Λ) pair."""
    phis = np.atleast_1d(phis).astype(float)
    loads = np.atleast_1d(loads).astype(float)
    phis, loads = np.broadcast_arrays(phis, loads)
    model = cantilever_model(spec, rod_count=len(phis))
    control = model.control(planar_field(spec, phis, loads))
    state = model.state()
    result = wr.SolverImplicit(model, **solver_kw).relax(state, control)
    return model, state, control, result


def tip_data(model, state, spec):
    """Planar tip angle [rad] (from +x) and tip position / L for every rod."""
    x = state.x.numpy()
    t = state.tangent.numpy()
    ns = model.rod_node_start.numpy()
    es = model.rod_edge_start.numpy()
    seg = model.rod_segments_np
    tips = np.array([x[ns[r] + seg[r]] for r in range(model.rod_count)]) / spec.length
    tt = np.array([t[es[r] + seg[r] - 1] for r in range(model.rod_count)])
    return np.arctan2(tt[:, 1], tt[:, 0]), tips


__all__ = ["relax_planar", "tip_data", "math"]

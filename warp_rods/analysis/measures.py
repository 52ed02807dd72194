"""Quantities measured on a relaxed state (NumPy, host side): centerlines, tip pose, frames,
strains and the reaction the clamp exerts."""

from __future__ import annotations

import math

import numpy as np

from ..terms import default_terms
from ..terms.bend_twist import compute_strains


def centerline(model, state, rod: int = 0) -> np.ndarray:
    """Node positions of ``rod`` [m], shape (N+1, 3)."""
    return state.x.numpy()[model.rod_slice(rod)].copy()


def material_frames(model, state, rod: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame material directors (d1, d2, t) of every edge of ``rod``, each (N, 3)."""
    sl = model.edge_slice(rod)
    t = state.tangent.numpy()[sl]
    a1 = state.ref_d1.numpy()[sl]
    th = state.theta.numpy()[sl][:, None]
    a2 = np.cross(t, a1)
    d1 = np.cos(th) * a1 + np.sin(th) * a2
    d2 = np.cos(th) * a2 - np.sin(th) * a1
    return d1, d2, t


def tip_frame(model, state, rod: int = 0) -> dict[str, list[float]]:
    """Material frame {d1, d2, t} of the last edge (world vectors)."""
    d1, d2, t = material_frames(model, state, rod)
    return {"d1": d1[-1].tolist(), "d2": d2[-1].tolist(), "t": t[-1].tolist()}


def tip_angle(model, state, control=None, rod: int = 0) -> float:
    """Angle between the base tangent (clamp frame t at s = 0) and the last edge's tangent [rad], in [0, π].

    With θ'(L) = 0 at a free end the last edge's direction differs from θ(L) by O(h²).
    """
    if control is not None:
        t0 = control.base_tangent.numpy()[rod]
    else:
        t0 = model.base_frame_np[rod][:, 2]
    t1 = state.tangent.numpy()[model.edge_slice(rod)][-1]
    return math.atan2(float(np.linalg.norm(np.cross(t0, t1))), float(np.dot(t0, t1)))


def planar_tip_angle(model, state, rod: int = 0) -> float:
    """Signed angle of the tip tangent in the xy-plane, measured from +x [rad], in (−π, π]."""
    t1 = state.tangent.numpy()[model.edge_slice(rod)][-1]
    return math.atan2(float(t1[1]), float(t1[0]))


def tip_position(model, state, rod: int = 0) -> np.ndarray:
    """Position of the last node (s = L) [m]."""
    return state.x.numpy()[model.rod_slice(rod)][-1].copy()


def strains(model, state, control) -> np.ndarray:
    """(κ1, κ2, τ) per node, integrated over each node's Voronoi length (dimensionless, rad)."""
    import warp as wp

    from .._types import vec3

    out = wp.zeros(model.node_count, dtype=vec3, device=model.device)
    compute_strains(model, state, control, out)
    return out.numpy().copy()


def max_axial_strain(model, state) -> float:
    """Largest |ℓ/ℓ̄ − 1| over all edges (dimensionless)."""
    x = state.x.numpy()
    a = model.topology.edge_node
    l = np.linalg.norm(x[a + 1] - x[a], axis=1)
    return float(np.max(np.abs(l / model.rest_length.numpy() - 1.0)))


def base_reaction(model, state, control, terms=None, rod: int = 0) -> dict[str, list[float]]:
    """Force [N] and moment [N·m] (about the base point, world frame) the clamp exerts on the rod.

    At equilibrium the clamp balances every other load, so the reaction is minus the total
    applied external load: R = −Σ_i f_i^ext and M = −Σ_i (x_i − x_0) × f_i^ext − Σ_j τ_j^ext t_j
    (moments about the base), with the external nodal forces and twisting moments taken from the
    gradient of the non-elastic terms (magnetic, gravity).
    """
    from .checks import evaluate

    terms = default_terms(model, control) if terms is None else terms
    ext = [t for t in terms if not t.internal]
    x = centerline(model, state, rod)
    n = model.rod_segments_np[rod]
    ds = int(model.rod_dof_start.numpy()[rod])
    if not ext:
        return {"force": [0.0, 0.0, 0.0], "moment": [0.0, 0.0, 0.0]}
    _, g, _ = evaluate(model, state, control, ext, hessian=False)
    g = g[ds : ds + 4 * n + 3]
    f = -np.array([g[4 * k : 4 * k + 3] for k in range(n + 1)])  # external nodal forces
    tq = -g[3::4][:n]  # external twisting moments about each edge tangent
    _, _, t = material_frames(model, state, rod)
    force = -f.sum(axis=0)
    moment = -(np.cross(x - x[0], f).sum(axis=0) + (tq[:, None] * t).sum(axis=0))
    return {"force": force.tolist(), "moment": moment.tolist()}

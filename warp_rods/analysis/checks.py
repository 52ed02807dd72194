"""Diagnostics and validation helpers (host side, used by the tests; handy when adding a new term
or field): dense total energy, gradient and Hessian of small models as NumPy arrays, their
finite-difference checks, and independent references for fields (magpylib, central differences)."""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import BAND, f64
from ..rod.linalg import MODE_STEP
from ..rod.kinematics import retract_kernel
from ..terms import Assembly, default_terms


def evaluate(model, state, control, terms=None, *, hessian: bool = True):
    """Return (energy per rod, gradient (dof_count,), dense Hessian (dof_count, dof_count) or None)."""
    terms = default_terms(model, control) if terms is None else terms
    out = Assembly(model)
    out.zero()
    active = wp.ones(model.rod_count, dtype=wp.int32, device=model.device)
    for t in terms:
        t.begin_step(model, state, control, active)  # lagged quantities taken at this state
    for t in terms:
        t.evaluate(model, state, control, out, active, hessian)
    e = out.energy.numpy().copy()
    g = out.grad.numpy().copy()
    if not hessian:
        return e, g, None
    band = out.band.numpy()
    n = model.dof_count
    h = np.zeros((n, n))
    for k in range(BAND + 1):
        rows = np.arange(k, n)
        h[rows, rows - k] = band[k:, k]
        h[rows - k, rows] = band[k:, k]
    return e, g, h


def energy(model, state, control, terms=None) -> np.ndarray:
    """Energy per rod [J] (energy-only kernels)."""
    terms = default_terms(model, control) if terms is None else terms
    e = wp.zeros(model.rod_count, dtype=f64, device=model.device)
    ea = wp.zeros(model.rod_count, dtype=f64, device=model.device)
    active = wp.ones(model.rod_count, dtype=wp.int32, device=model.device)
    for t in terms:
        t.energy(model, state, control, e, ea, active)
    return e.numpy().copy()


def displaced(model, state, control, delta: np.ndarray):
    """A new state q + δ (plain update; reference frames parallel-transported), δ of shape (dof_count,)."""
    out = model.state()
    out.assign(state)
    dev = model.device
    d = wp.array(np.asarray(delta, dtype=float), dtype=f64, device=dev)
    rc = model.rod_count
    wp.launch(
        retract_kernel,
        dim=rc,
        inputs=[state.x, state.theta, state.tangent, state.ref_d1, state.ref_twist, d,
                wp.ones(rc, dtype=f64, device=dev), wp.full(rc, int(MODE_STEP), dtype=wp.int32, device=dev),
                model.rod_node_start, model.rod_edge_start, model.rod_dof_start, model.rod_segments, model.node_kind,
                wp.ones(rc, dtype=wp.int32, device=dev), control.base_d1, control.base_tangent],
        outputs=[out.x, out.theta, out.tangent, out.ref_d1, out.ref_twist],
        device=dev,
    )
    return out


def finite_difference_gradient(model, state, control, terms=None, *, step: float = 1e-6, dofs=None) -> np.ndarray:
    """Central differences of the total energy (summed over rods) along each DOF.

    ``step`` is relative to the mean rest edge length for positions and in radians for twists.
    """
    n = model.dof_count
    h_len = float(np.mean(model.rest_length.numpy()))
    dofs = range(n) if dofs is None else dofs
    fixed = model.dof_fixed_np
    g = np.zeros(n)
    for k in dofs:
        if fixed[k]:
            continue
        is_twist = (k - _rod_dof_start(model, k)) % 4 == 3
        h = step if is_twist else step * h_len
        d = np.zeros(n)
        d[k] = h
        ep = energy(model, displaced(model, state, control, d), control, terms).sum()
        em = energy(model, displaced(model, state, control, -d), control, terms).sum()
        g[k] = (ep - em) / (2.0 * h)
    return g


def _rod_dof_start(model, dof: int) -> int:
    starts = model.rod_dof_start.numpy()
    return int(starts[np.searchsorted(starts, dof, side="right") - 1])


# -- fields ---------------------------------------------------------------------------------------
def magpylib_B(field, points, rod: int = 0) -> np.ndarray:
    """Reference B [T] at world ``points`` (n, 3) from magpylib, part by part (any field of
    :mod:`warp_rods.fields`; a part without a magpylib source contributes its uniform ``values``)."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    total = np.zeros((len(pts), 3))
    for part in field.parts:
        src = part.magpylib(rod)
        if src is None:
            total += np.tile(part.values[rod], (len(pts), 1))
        else:
            total += np.asarray(src.getB(pts), dtype=float).reshape(len(pts), 3)
    return total


def finite_difference_jacobian(func, points, step: float) -> np.ndarray:
    """Central differences G[i, j] ≈ (f_i(x + h e_j) − f_i(x − h e_j))/(2h) of a vector function
    ``func`` (n, 3) → (n, 3) at ``points`` (n, 3), e.g. ∇B of a reference field [T/m]."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    g = np.empty((len(pts), 3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = step
        g[:, :, j] = (func(pts + d) - func(pts - d)) / (2.0 * step)
    return g

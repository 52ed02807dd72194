"""The closed loop's H⁻¹ ∂g/∂p on the tip's rows only.

The closed-loop controller needs dq*/dp = −H⁻¹ ∂g/∂p only at the last two nodes (the tip's
position and tangent, :func:`~warp_rods.design.sensitivity.tip_jacobian`). With the banded factor
H = L D Lᵀ (:func:`~warp_rods.design.sensitivity.factor_solve_kernel`'s storage), the forward
solve of a right-hand side that is zero before row j0 (∂g/∂B lives on the magnetised tip) is
zero there too, and the back substitution reaches the last rows first: the solve runs from j0
forward and the last ``rows`` backward, with exactly the arithmetic of the full solve on them
(the skipped terms are products with exact zeros), so those rows are bitwise the full solve's.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import BAND, f64
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})


@wp.kernel
def tip_rows_solve_kernel(
    factor: wp.array2d(dtype=f64),
    rhs: wp.array2d(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    first: wp.array(dtype=wp.int32),
    rows: int,
    columns: int,
    # outputs
    work: wp.array2d(dtype=f64),
    out: wp.array2d(dtype=f64),
):
    """out[rod·rows + k, c] = (A⁻¹ rhs)[n − rows + k, c] for rod's A = L diag(d) Lᵀ, n its DOF
    count, given rhs[s + j, c] = 0 for j < first[rod] (fixed DOFs: identity rows, zero result)."""
    rod = wp.tid()
    s = rod_dof_start[rod]
    n = 4 * rod_segments[rod] + 3
    j0 = wp.min(first[rod], n - rows)
    for c in range(columns):
        for j in range(j0, n):
            acc = f64(0.0)
            if fixed[s + j] == 0:
                acc = rhs[s + j, c]
            for k in range(wp.max(j0, j - BAND), j):
                acc = acc - factor[s + j, j - k] * work[s + k, c]
            work[s + j, c] = acc
        for j in range(j0, n):
            work[s + j, c] = work[s + j, c] / factor[s + j, 0]
        i = n - 1
        while i >= n - rows:
            acc = work[s + i, c]
            i1 = wp.min(n - 1, i + BAND)
            for j in range(i + 1, i1 + 1):
                acc = acc - factor[s + j, j - i] * work[s + j, c]
            if fixed[s + i] != 0:
                acc = f64(0.0)
            work[s + i, c] = acc
            out[rod * rows + i - (n - rows), c] = acc
            i = i - 1


class TipSolve:
    """−H⁻¹ rhs on the last ``rows`` DOFs of every rod with ``solver``'s factor (buffers kept)."""

    def __init__(self, solver, rows: int = 7):
        self.solver = solver
        self.rows = int(rows)
        self._buffers = None

    def __call__(self, control, rhs: np.ndarray) -> np.ndarray:
        """dq (dof_count, P): −H⁻¹ rhs with the fixed rows of ``rhs`` dropped, on the last ``rows``
        DOFs of each rod (zero elsewhere: not computed). ValueError where the factor is not
        positive definite (as :func:`~warp_rods.design.sensitivity.factor_solve`)."""
        sv = self.solver
        m = sv.model
        neg = sv.negative_pivots.numpy()
        if np.any(neg != 0):
            raise ValueError(f"the Hessian factor has {int(neg.max())} non-positive pivot(s) (rod "
                             f"{int(np.flatnonzero(neg)[0])}): the equilibrium is not strictly stable, dq/dp is undefined")
        fixed = control.dof_fixed.numpy().astype(bool)
        b = np.array(rhs, dtype=float, copy=True).reshape(m.dof_count, -1)
        b[fixed] = 0.0
        p = b.shape[1]
        start = m.topology.dof_start
        seg = m.rod_segments_np
        nz = np.flatnonzero(np.any(b != 0.0, axis=1))
        first = np.empty(m.rod_count, dtype=np.int32)
        for r in range(m.rod_count):
            s, n = int(start[r]), 4 * int(seg[r]) + 3
            k = nz[(nz >= s) & (nz < s + n)]
            first[r] = k[0] - s if len(k) else n
        if self._buffers is None or self._buffers[0].shape != b.shape:
            dev = m.device
            self._buffers = (wp.zeros(b.shape, dtype=f64, device=dev), wp.zeros(b.shape, dtype=f64, device=dev),
                             wp.zeros((m.rod_count * self.rows, p), dtype=f64, device=dev),
                             wp.zeros(m.rod_count, dtype=wp.int32, device=dev))
        rhs_w, work, out, first_w = self._buffers
        rhs_w.assign(b)
        first_w.assign(first)
        launch(tip_rows_solve_kernel, dim=m.rod_count, device=m.device,
               inputs=[sv.factor, rhs_w, control.dof_fixed, m.rod_dof_start, m.rod_segments, first_w, self.rows, p],
               outputs=[work, out])
        o = out.numpy()
        dq = np.zeros_like(b)
        for r in range(m.rod_count):
            s, n = int(start[r]), 4 * int(seg[r]) + 3
            dq[s + n - self.rows : s + n] = -o[r * self.rows : (r + 1) * self.rows]
        return dq


__all__ = ["TipSolve", "tip_rows_solve_kernel"]

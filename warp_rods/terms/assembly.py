"""Per-rod accumulation buffers: energy, gradient and the lower band of the Hessian."""

from __future__ import annotations

import warp as wp

from .._types import BAND, f64
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})


@wp.func
def add_band(band: wp.array2d(dtype=f64), row: int, col: int, value: f64):
    """Add ``value`` to A[row, col] (row ≥ col) of a symmetric matrix stored as its lower band."""
    wp.atomic_add(band, row, row - col, value)


@wp.kernel
def _zero_1d(a: wp.array(dtype=f64)):
    a[wp.tid()] = f64(0.0)


@wp.kernel
def _zero_2d(a: wp.array2d(dtype=f64)):
    i, j = wp.tid()
    a[i, j] = f64(0.0)


@wp.kernel
def _zero_assembly(grad: wp.array(dtype=f64), band: wp.array2d(dtype=f64), energy: wp.array(dtype=f64),
                   energy_abs: wp.array(dtype=f64), hessian: int, active: wp.array(dtype=wp.int32),
                   dof_rod: wp.array(dtype=wp.int32), only_active: int):
    """One launch for all of an assembly's buffers: thread d clears DOF d's gradient entry and band
    row, and rod d's energies (rods ≤ DOFs); with ``only_active``, rods whose ``active`` is 0 keep
    their (unread) buffers: a batch whose rods have mostly converged writes only what it uses."""
    d = wp.tid()
    if d < energy.shape[0]:
        if only_active == 0 or active[d] != 0:
            energy[d] = f64(0.0)
            energy_abs[d] = f64(0.0)
    if only_active != 0:
        if active[dof_rod[d]] == 0:
            return
    grad[d] = f64(0.0)
    if hessian != 0:
        for k in range(BAND + 1):
            band[d, k] = f64(0.0)


def zero(a: wp.array) -> None:
    """Zero a float64 array with a kernel launch (unlike a memset, it is recorded by graph capture)."""
    if a.ndim == 1:
        launch(_zero_1d, dim=a.shape[0], inputs=[a], device=a.device)
    else:
        launch(_zero_2d, dim=a.shape, inputs=[a], device=a.device)


class Assembly:
    """Buffers the energy terms write into.

    Attributes:
        grad: ∂E/∂q, shape (dof_count,) [N for positions, N·m for twists].
        band: lower band of ∂²E/∂q², shape (dof_count, BAND+1): band[r, k] = H[r, r−k].
        energy: E per rod [J]; energy_abs: Σ|E_term| per rod (round-off scale of E) [J].
    """

    def __init__(self, model):
        dev = model.device
        self.grad = wp.zeros(model.dof_count, dtype=f64, device=dev)
        self.band = wp.zeros((model.dof_count, BAND + 1), dtype=f64, device=dev)
        self.energy = wp.zeros(model.rod_count, dtype=f64, device=dev)
        self.energy_abs = wp.zeros(model.rod_count, dtype=f64, device=dev)
        self._dof_rod = model.dof_rod
        self._all = wp.ones(model.rod_count, dtype=wp.int32, device=dev)

    def zero(self, hessian: bool = True, active: wp.array | None = None) -> None:
        """Clear the buffers (only those of rods with ``active`` ≠ 0 when ``active`` is given)."""
        only = active is not None
        launch(_zero_assembly, dim=self.grad.shape[0],
                  inputs=[self.grad, self.band, self.energy, self.energy_abs, int(hessian),
                          active if only else self._all, self._dof_rod, int(only)], device=self.grad.device)

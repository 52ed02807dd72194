"""Result of a relaxation: per-rod status codes and the report."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RUNNING = 0
CONVERGED = 1
NOT_CONVERGED = 2
DIVERGED = 3
FAILED = 4
#: Stopped by the iteration cap at a state whose residual is within tolerance while its Newton
#: decrement is not: the Hessian is nearly singular there (a bifurcation point) and the iteration
#: converges only linearly. Not converged.
SINGULAR = 5

STATUS_NAMES = {
    RUNNING: "running",
    CONVERGED: "converged",
    NOT_CONVERGED: "not converged",
    DIVERGED: "diverged",
    FAILED: "failed",
    SINGULAR: "not converged (singular Hessian)",
}


@dataclass
class RelaxResult:
    """Per-rod outcome of a relaxation (arrays of length rod_count).

    Attributes:
        status_codes: CONVERGED (1), NOT_CONVERGED (2: iteration cap), DIVERGED (3: non-finite
            state), FAILED (4: the step could not be made to decrease the energy), SINGULAR (5: the
            cap stopped a rod within the residual tolerance but not the Newton-decrement one, at a
            nearly singular Hessian).
        iterations: pseudo-time steps taken per rod.
        residual: largest generalised force at the returned state, dimensionless (E·I/L², E·I/L).
        energy: total energy per rod [J].
        tolerance: the residual tolerance used per rod (the requested one, or the round-off floor).
        escapes: steps taken along negative curvature (leaving unstable equilibria).
        solve_time_s: wall time of the relaxation [s].
    """

    status_codes: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    energy: np.ndarray
    tolerance: np.ndarray
    escapes: np.ndarray
    solve_time_s: float

    @property
    def converged(self) -> bool:
        """True when every rod converged."""
        return bool(np.all(self.status_codes == CONVERGED))

    @property
    def status(self) -> list[str]:
        return [STATUS_NAMES[int(c)] for c in self.status_codes]

    def summary(self) -> str:
        n = len(self.status_codes)
        ok = int(np.count_nonzero(self.status_codes == CONVERGED))
        return (
            f"{ok}/{n} converged, iterations max {int(self.iterations.max())}, "
            f"residual max {float(np.max(self.residual)):.3e}, time {self.solve_time_s * 1e3:.2f} ms"
        )

    def raise_if_failed(self) -> None:
        if not self.converged:
            bad = np.flatnonzero(self.status_codes != CONVERGED)
            k = int(bad[0])
            raise RuntimeError(
                f"relaxation did not converge for {len(bad)} rod(s); rod {k}: {self.status[k]}, "
                f"residual {self.residual[k]:.3e} > tolerance {self.tolerance[k]:.1e} after {self.iterations[k]} iterations"
            )

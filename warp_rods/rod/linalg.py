"""Banded symmetric solves inside Warp: one thread per rod, no host round trip.

The per-rod Hessian in the interleaved DOF order has half-bandwidth ``BAND`` = 10. The kernel
factors A = H + μ D (D the solver's diagonal metric, per DOF: ``Model.dof_damping``) as L·diag(d)·Lᵀ in band storage
(O(n·BAND²) per rod), counts negative pivots (the inertia of A, by Sylvester's law), and solves
A δ = −g. Rows and columns of fixed DOFs (clamp, pins) are replaced by the identity.

When asked to *probe* (μ = 0 at a stationary point) and a negative pivot d_k appears, it returns
instead the direction v = L⁻ᵀ e_k, for which vᵀ H v = d_k < 0: a direction of negative curvature,
used to leave unstable equilibria (e.g. the straight rod in an antiparallel field above Λ_cr).
"""

from __future__ import annotations

import warp as wp

from .._types import BAND, f64

wp.set_module_options({"enable_backward": False})

#: The factorisation's window of previous rows of L (rows 1…BAND back; row 0 unused).
RowWindow = wp.types.matrix(shape=(BAND + 1, BAND + 1), dtype=wp.float64)
BandRow = wp.types.vector(length=BAND + 1, dtype=wp.float64)

#: Modes of one rod in one iteration of the implicit solver.
MODE_IDLE = wp.constant(0)  # rod not active
MODE_STEP = wp.constant(1)  # damped Newton step with A = H + μD
MODE_PROBE = wp.constant(2)  # stationary: factor H itself to test stability


@wp.func
def shifted_entry(
    band: wp.array2d(dtype=f64), fixed: wp.array(dtype=wp.int32), r: int, c: int, shift: f64
):
    """A[r, c] (r ≥ c, c ≥ r − BAND) of H + shift·diag with fixed rows/columns set to identity."""
    if fixed[r] != 0 or fixed[c] != 0:
        if r == c:
            return f64(1.0)
        return f64(0.0)
    v = band[r, r - c]
    if r == c:
        v = v + shift
    return v


@wp.kernel
def ldlt_solve_kernel(
    band: wp.array2d(dtype=f64),
    grad: wp.array(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    damping: wp.array(dtype=f64),
    mode: wp.array(dtype=wp.int32),
    mu: wp.array(dtype=f64),
    # outputs
    factor: wp.array2d(dtype=f64),
    delta: wp.array(dtype=f64),
    negative_pivots: wp.array(dtype=wp.int32),
    most_negative: wp.array(dtype=wp.int32),
    g_dot_delta: wp.array(dtype=f64),
    delta_d_delta: wp.array(dtype=f64),
):
    rod = wp.tid()
    m = mode[rod]
    if m == MODE_IDLE:
        return
    s = rod_dof_start[rod]
    n = 4 * rod_segments[rod] + 3
    shift = f64(0.0)  # μ in a damped step (the metric D is per DOF), 0 in a probe
    if m == MODE_STEP:
        shift = mu[rod]
    neg = int(0)
    kneg = int(-1)
    dmin = f64(0.0)
    # The previous BAND rows of L live in a local window that shifts by one row per row:
    # win[m, p] = L[j−m, j−m−p] (p ≥ 1), win[m, 0] = d_{j−m}. Every index below is a constant of
    # the unrolled loops (BAND is fixed), so the inner products run on registers/stack slots
    # instead of three 2D array loads each; the factor array is written once per entry (solves).
    win = RowWindow()
    ywin = BandRow()  # ywin[b] = y_{j−b} of the forward substitution
    for j in range(n):
        r = s + j
        sh = shift * damping[r]
        # row j of L: L[j, j−a] = (A[j, j−a] − Σ_{b>a} (L[j, j−b] d_{j−b}) L[j−a, j−b]) / d_{j−a}
        u = BandRow()  # u[b] = L[j, j−b] d_{j−b}
        lrow = BandRow()  # lrow[b] = L[j, j−b]
        for t in range(wp.static(BAND)):
            if wp.static(BAND - t) <= j:
                acc = shifted_entry(band, fixed, r, r - wp.static(BAND - t), sh)
                for c in range(wp.static(t)):
                    if wp.static(BAND - t + 1 + c) <= j:
                        acc = acc - u[wp.static(BAND - t + 1 + c)] * win[wp.static(BAND - t), wp.static(1 + c)]
                u[wp.static(BAND - t)] = acc
                lja = acc / win[wp.static(BAND - t), 0]
                lrow[wp.static(BAND - t)] = lja
                factor[r, wp.static(BAND - t)] = lja
        aj = shifted_entry(band, fixed, r, r, sh)
        dj = aj
        for t in range(wp.static(BAND)):
            if wp.static(t + 1) <= j:
                dj = dj - lrow[wp.static(t + 1)] * u[wp.static(t + 1)]
        if not (dj > f64(1.0e-13) * wp.abs(aj)):
            neg = neg + 1
            if kneg < 0 or dj < dmin:
                kneg = j
                dmin = dj
            if not (dj < f64(0.0)):
                dj = f64(-1.0e-300)  # exactly singular: keep going, report it as non-positive
        factor[r, 0] = dj
        # forward substitution for this row: y_j = −g_j − Σ_b L[j, j−b] y_{j−b}; δ_j ← y_j / d_j
        yj = f64(0.0)
        if fixed[r] == 0:
            yj = -grad[r]
        for t in range(wp.static(BAND)):
            if wp.static(t + 1) <= j:
                yj = yj - lrow[wp.static(t + 1)] * ywin[wp.static(t + 1)]
        delta[r] = yj / dj
        for t in range(wp.static(BAND - 1)):
            ywin[wp.static(BAND - t)] = ywin[wp.static(BAND - t - 1)]
        ywin[1] = yj
        for t in range(wp.static(BAND - 1)):
            for p in range(wp.static(BAND + 1)):
                win[wp.static(BAND - t), wp.static(p)] = win[wp.static(BAND - t - 1), wp.static(p)]
        win[1, 0] = dj
        for t in range(wp.static(BAND)):
            win[1, wp.static(t + 1)] = lrow[wp.static(t + 1)]
    negative_pivots[rod] = neg
    most_negative[rod] = kneg

    if m == MODE_PROBE and neg > 0:
        # direction of negative curvature v = L^{-T} e_k
        for j in range(n):
            delta[s + j] = f64(0.0)
        delta[s + kneg] = f64(1.0)
        i = kneg - 1
        while i >= 0:
            acc = f64(0.0)
            i1 = wp.min(kneg, i + BAND)
            for j in range(i + 1, i1 + 1):
                acc = acc - factor[s + j, j - i] * delta[s + j]
            if fixed[s + i] != 0:
                acc = f64(0.0)
            delta[s + i] = acc
            i = i - 1
    else:
        # forward solve L y = −g and z = D⁻¹y: done row by row in the factorisation above
        # backward: Lᵀ δ = z
        i = n - 1
        while i >= 0:
            acc = delta[s + i]
            i1 = wp.min(n - 1, i + BAND)
            for j in range(i + 1, i1 + 1):
                acc = acc - factor[s + j, j - i] * delta[s + j]
            delta[s + i] = acc
            i = i - 1
    gd = f64(0.0)
    dd = f64(0.0)
    for j in range(n):
        if fixed[s + j] == 0:
            dj = delta[s + j]
            gd = gd + grad[s + j] * dj
            dd = dd + damping[s + j] * dj * dj
        else:
            delta[s + j] = f64(0.0)
    g_dot_delta[rod] = gd
    delta_d_delta[rod] = dd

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

#: The factorisation's ring of the previous BAND rows: ring[slot, 0] = d of the row in ``slot``,
#: ring[slot, p] = L[row, row − p] (p = 1 … BAND − 1: row j needs L[j − a, j − b] for 1 ≤ a < b ≤ BAND).
RowRing = wp.types.matrix(shape=(BAND, BAND), dtype=wp.float64)
BandRow = wp.types.vector(length=BAND + 1, dtype=wp.float64)
RingVec = wp.types.vector(length=BAND, dtype=wp.float64)
RingInt = wp.types.vector(length=BAND, dtype=wp.int32)

#: Modes of one rod in one iteration of the implicit solver.
MODE_IDLE = wp.constant(0)  # rod not active
MODE_STEP = wp.constant(1)  # damped Newton step with A = H + μD
MODE_PROBE = wp.constant(2)  # stationary: factor H itself to test stability


@wp.func
def factor_forward(band: wp.array2d(dtype=f64), grad: wp.array(dtype=f64), fixed: wp.array(dtype=wp.int32),
                   damping: wp.array(dtype=f64), factor: wp.array2d(dtype=f64), delta: wp.array(dtype=f64),
                   s: int, n: int, shift: f64):
    """Factor A = H + shift·D of the rod whose DOFs start at ``s`` (``n`` of them) into ``factor``
    (factor[r, 0] = d_r, factor[r, b] = L[r, r − b]) and forward-solve L y = −g, δ = D⁻¹y into
    ``delta``. Returns (non-positive pivots, index of the most negative one or −1)."""
    neg = int(0)
    kneg = int(-1)
    dmin = f64(0.0)
    # The previous BAND rows of L live in a ring indexed by row mod BAND; the row loop is unrolled
    # by BAND (static phase ph = j mod BAND), so every ring slot and band column below is a constant
    # (registers/stack slots, no copies: the window that shifted by one row per row moved ~110
    # values a row, most of the kernel). Rows before the rod's first are phantoms with L = 0,
    # d = 1, y = 0, which makes every term they enter vanish without a branch.
    ring = RowRing()
    for t in range(wp.static(BAND)):
        ring[t, 0] = f64(1.0)
    yring = RingVec()  # y_{j−b} of the forward substitution, same slots
    fring = RingInt()  # fixed flags of those rows (fixed rows/columns are the identity)
    jb = int(0)
    while jb < n:
        for ph in range(wp.static(BAND)):
            j = jb + ph
            if j < n:
                r = s + j
                fr = fixed[r]
                sh = shift * damping[r]
                # row j of L: L[j, j−a] = (A[j, j−a] − Σ_{b>a} (L[j, j−b] d_{j−b}) L[j−a, j−b]) / d_{j−a}
                u = BandRow()  # u[b] = L[j, j−b] d_{j−b}
                lrow = BandRow()  # lrow[b] = L[j, j−b]
                for t in range(wp.static(BAND)):
                    # a = BAND − t (farthest first); the row j − a sits in slot (ph − a) mod BAND
                    acc = f64(0.0)
                    if wp.static(BAND - t) <= j and fr == 0 and fring[wp.static((ph + t) % BAND)] == 0:
                        acc = band[r, wp.static(BAND - t)]
                    # the sum from the farthest column in, so that only its last term waits for
                    # u[a + 1], computed just before (nearest first made every entry's whole sum one
                    # dependency chain after the previous entry: ~45 dependent multiply-adds a row)
                    for c in range(wp.static(t)):
                        acc = acc - u[wp.static(BAND - c)] * ring[wp.static((ph + t) % BAND), wp.static(t - c)]
                    u[wp.static(BAND - t)] = acc
                    lja = acc / ring[wp.static((ph + t) % BAND), 0]
                    lrow[wp.static(BAND - t)] = lja
                    factor[r, wp.static(BAND - t)] = lja
                aj = f64(1.0)
                if fr == 0:
                    aj = band[r, 0] + sh
                dj = aj
                for t in range(wp.static(BAND)):  # farthest first, as above
                    dj = dj - lrow[wp.static(BAND - t)] * u[wp.static(BAND - t)]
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
                if fr == 0:
                    yj = -grad[r]
                for t in range(wp.static(BAND)):  # y_{j−b}, b = BAND … 1 (slot (ph − b) mod BAND)
                    yj = yj - lrow[wp.static(BAND - t)] * yring[wp.static((ph + t) % BAND)]
                delta[r] = yj / dj
                # row j into its slot (that of row j − BAND, no longer needed)
                ring[wp.static(ph), 0] = dj
                for t in range(wp.static(BAND - 1)):
                    ring[wp.static(ph), wp.static(t + 1)] = lrow[wp.static(t + 1)]
                yring[wp.static(ph)] = yj
                fring[wp.static(ph)] = fr
        jb = jb + wp.static(BAND)
    return neg, kneg


@wp.func
def finish_solve(grad: wp.array(dtype=f64), fixed: wp.array(dtype=wp.int32), damping: wp.array(dtype=f64),
                 factor: wp.array2d(dtype=f64), delta: wp.array(dtype=f64), s: int, n: int, escape: int,
                 kneg: int):
    """After :func:`factor_forward`: δ = L⁻ᵀ D⁻¹ L⁻¹(−g), or with ``escape`` the negative-curvature
    direction L⁻ᵀ e_kneg; fixed DOFs zeroed. Returns (g·δ, δᵀDδ)."""
    if escape != 0:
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
        # backward: Lᵀ δ = z, δ_i = z_i − Σ_k L[i+k, i] δ_{i+k}, the later δ in a ring (slot
        # (n − 1 − i) mod BAND, unrolled like the factorisation; rows past the rod's last: δ = 0)
        dring = RingVec()
        mb = int(0)
        while mb < n:
            for ph in range(wp.static(BAND)):
                mi = mb + ph
                if mi < n:
                    i = n - 1 - mi
                    acc = delta[s + i]
                    for k in range(wp.static(BAND)):  # δ_{i+b}, b = BAND … 1: the latest last
                        if wp.static(BAND - k) <= mi:
                            acc = acc - factor[s + i + wp.static(BAND - k), wp.static(BAND - k)] * dring[wp.static((ph + k) % BAND)]
                    delta[s + i] = acc
                    dring[wp.static(ph)] = acc
            mb = mb + wp.static(BAND)
    gd = f64(0.0)
    dd = f64(0.0)
    for j in range(n):
        if fixed[s + j] == 0:
            dj = delta[s + j]
            gd = gd + grad[s + j] * dj
            dd = dd + damping[s + j] * dj * dj
        else:
            delta[s + j] = f64(0.0)
    return gd, dd


@wp.kernel
def ldlt_step_kernel(
    band: wp.array2d(dtype=f64),
    grad: wp.array(dtype=f64),
    fixed: wp.array(dtype=wp.int32),
    rod_dof_start: wp.array(dtype=wp.int32),
    rod_segments: wp.array(dtype=wp.int32),
    damping: wp.array(dtype=f64),
    mode: wp.array(dtype=wp.int32),
    definite: wp.array(dtype=wp.int32),
    mu_max: f64,
    # outputs (μ and ν updated in place)
    mu: wp.array(dtype=f64),
    nu: wp.array(dtype=f64),
    factor: wp.array2d(dtype=f64),
    delta: wp.array(dtype=f64),
    negative_pivots: wp.array(dtype=wp.int32),
    most_negative: wp.array(dtype=wp.int32),
    g_dot_delta: wp.array(dtype=f64),
    delta_d_delta: wp.array(dtype=f64),
):
    """Per rod: factor H + μD (``MODE_STEP``) or H (``MODE_PROBE``: the stability probe, also
    :func:`warp_rods.design.sensitivity.refactor`) in place of the band, LDLᵀ, and solve for δ
    (along negative curvature at a probe with a negative pivot). In a step, a rod whose step must be a
    minimiser of its model (``definite`` ≠ 0: an indefinite H + μD would be rejected) raises μ
    until H + μD is positive definite, by the rule a rejected step follows (μ ← μν, ν ← 2ν, no
    further than ``mu_max``), here instead of one whole iteration per rejection: the same
    accepted step, without an evaluation and a line-search energy per rejected factorisation."""
    rod = wp.tid()
    m = mode[rod]
    if m == MODE_IDLE:
        return
    s = rod_dof_start[rod]
    n = 4 * rod_segments[rod] + 3
    shift = f64(0.0)
    if m == MODE_STEP:
        shift = mu[rod]
    neg, kneg = factor_forward(band, grad, fixed, damping, factor, delta, s, n, shift)
    if m == MODE_STEP and definite[rod] != 0:
        while neg > 0 and shift * nu[rod] <= mu_max:
            shift = shift * nu[rod]
            nu[rod] = nu[rod] * f64(2.0)
            neg, kneg = factor_forward(band, grad, fixed, damping, factor, delta, s, n, shift)
        mu[rod] = shift
    negative_pivots[rod] = neg
    most_negative[rod] = kneg
    escape = int(0)
    if m == MODE_PROBE and neg > 0:
        escape = 1
    gd, dd = finish_solve(grad, fixed, damping, factor, delta, s, n, escape, kneg)
    g_dot_delta[rod] = gd
    delta_d_delta[rod] = dd

"""Per-DOF scales of a rod from its local stiffness: what the residual is divided by, the implicit
solver's damping metric, the round-off floor and the default barrier stiffness (host side, NumPy).

A rod whose stiffness varies along it (a soft magnetic tip on a stiff body: E·I differs 100×)
has no single force scale: E·I_min/L² of the whole rod measures the body's forces in units of the
tip's stiffness over the body's length. Each DOF is therefore scaled by the stiffness of its own
part of the rod over that part's length:

* **Run**: edge e's run is the longest contiguous stretch of edges around e whose bending
  stiffness b = min(E·I1, E·I2) stays within a factor ``RUN_RATIO`` of b_e; its arc length is the
  run length ℓ_e [m]. A uniform rod is one run of length L.
* A node takes the softer of its adjacent edges (b, ℓ) (the end nodes their one edge); its
  length h̄ is the mean of its adjacent rest edge lengths.
* Twist DOFs have their own runs: the stretch around edge e whose torsional stiffness G·J stays
  within ``RUN_RATIO`` of the edge's, of length ℓ_t,e (L for a uniform rod).
* Residual (dimensionless): force on a node over b/ℓ² [N], twisting moment on an edge over its
  own G·J/ℓ_t [N·m] (never the tip's bending over the whole rod: that mis-scaled a graded wire's
  twist by L/L_tip). For a uniform rod: E·I_min/L² and G·J/L.
* Damping metric (the implicit solver's D): b·h̄/ℓ⁴ per position DOF, G·J·h/ℓ_t² per twist DOF (a
  lumped-mass-like metric relative to each run's softest modes; uniform rod: E·I·h/L⁴, G·J·h/L²).
* Energy scale of the rod (the Newton-decrement test): the softest run's min_e b_e/ℓ_e [J]
  (E·I_min/L for a uniform rod).
* Round-off floor: one ulp of the absolute positions, ε·(|x_0| + L), moves a node's bending force
  by ~ε(|x_0| + L)·b/h̄³ and the stretching force by ~ε(|x_0| + L)·E·A/h̄: in the node's units
  ε(|x_0| + L)·ℓ²·max(1/h̄³, E·A/(b·h̄)), the largest over the rod (uniform rod:
  ε(1 + |x_0|/L)·max(N³, ratio·N) as before).
* Barrier line stiffness b/ℓ³ [N/m per m of rod] per edge, and its largest over the rod: the contact
  term's default κ = 100·(b/ℓ³)/ĝ (uniform rod: 100·E·I/(L³ĝ)), set by the stiffest part relative
  to its own length (for the guidewire the 5 mm tip, whatever the wire's length).
"""

from __future__ import annotations

import numpy as np

#: Edges belong to one run while their bending stiffness is within this factor of the edge's own.
RUN_RATIO = 2.0


def run_lengths(b: np.ndarray, le: np.ndarray, length: float) -> np.ndarray:
    """Run length ℓ_e [m] of every edge for the per-edge stiffness ``b`` (N,) (see the module
    docstring); ``length`` (the rod's L) for a rod that is one run, so that a uniform rod's scales
    are exactly E·I/L², G·J/L."""
    n = len(b)
    if np.all(b <= RUN_RATIO * b.min()) and np.all(b >= b.max() / RUN_RATIO):
        return np.full(n, float(length))
    out = np.empty(n)
    for e in range(n):
        lo, hi = b[e] / RUN_RATIO, b[e] * RUN_RATIO
        a = e
        while a > 0 and lo <= b[a - 1] <= hi:
            a -= 1
        z = e
        while z < n - 1 and lo <= b[z + 1] <= hi:
            z += 1
        out[e] = le[a : z + 1].sum()
    return out


def rod_scales(bend: np.ndarray, twist: np.ndarray, stretch: np.ndarray, le: np.ndarray, length: float,
               h_nominal: float | None = None):
    """Scales of one rod with N edges (arrays (N,): ``bend`` (N, 2) E·I1, E·I2 [N·m²], ``twist``
    G·J [N·m²], ``stretch`` E·A [N], ``le`` rest edge lengths [m]).

    Returns a dict: ``force`` (N+1,) [N], ``moment`` (N,) [N·m], ``damping_position`` (N+1,)
    [N/m], ``damping_twist`` (N,) [N·m], ``energy`` [J] the softest run's b/ℓ, ``floor`` [1/m]: max
    over nodes of ℓ²·max(1/h̄³, E·A/(b·h̄)), which times ε·(|x_0| + L) is the round-off floor of the
    residual, ``edge_line_stiffness`` (N,) b/ℓ³ [N/m²] and its maximum ``line_stiffness``, ``run``
    and ``twist_run`` the run lengths [m]. ``h_nominal``: the edge length used
    for a rod that is one run of equal edges (L/N: the uniform rod's documented metric, exactly).
    """
    b = bend.min(axis=1)
    n = len(b)
    run = run_lengths(b, le, length)
    # node n: the softer adjacent edge (end nodes: their one edge)
    left = np.concatenate([[0], np.arange(n)])  # edge before node k (node 0: edge 0)
    right = np.concatenate([np.arange(n), [n - 1]])  # edge after node k (node N: edge N−1)
    pick = np.where(b[left] <= b[right], left, right)
    bn, ln = b[pick], run[pick]
    hbar = 0.5 * (le[left] + le[right])
    h_edge = le.copy()
    if h_nominal is not None and np.all(np.abs(le - h_nominal) <= 1e-9 * h_nominal):
        hbar = np.full(n + 1, float(h_nominal))
        h_edge = np.full(n, float(h_nominal))
    twist_run = run_lengths(twist, le, length)
    force = bn / ln**2
    moment = twist / twist_run
    damping_position = bn * hbar / ln**4
    damping_twist = twist * h_edge / twist_run**2
    ea = np.maximum(stretch[left], stretch[right])
    floor = float(np.max(ln**2 * np.maximum(1.0 / hbar**3, ea / (bn * hbar))))
    edge_line = b / run**3
    return dict(force=force, moment=moment, damping_position=damping_position, damping_twist=damping_twist,
                energy=float(np.min(b / run)), floor=floor, edge_line_stiffness=edge_line,
                line_stiffness=float(np.max(edge_line)), run=run, twist_run=twist_run)


__all__ = ["RUN_RATIO", "run_lengths", "rod_scales"]

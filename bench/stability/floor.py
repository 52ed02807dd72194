"""The round-off floor: the residual noise Newton's method reaches after converging, against the
floor the solver uses (:attr:`warp_rods.SolverImplicit.tolerance_floor`)."""

from __future__ import annotations

import numpy as np

from .common import EPS, LOAD_REF, PHI_REF, stiff_spec, warp_rods_module

#: (N, stiffness ratio, Λ) of the floor measurement (φ = 135°, L = 0.1 m).
FLOOR_GRID = [(100, 1e4, 10.0), (100, 1e6, 10.0), (100, 1e7, 10.0), (100, 1e8, 10.0), (100, 1e4, 1e3),
              (500, 1e4, 10.0), (500, 1e6, 10.0), (500, 1e8, 10.0), (1000, 1e4, 10.0), (2000, 1e2, 10.0),
              (2000, 1e4, 10.0), (2000, 1e6, 10.0), (2000, 1e7, 10.0), (2000, 1e8, 10.0), (2000, 1e4, 1e3)]
FLOOR_GRID_QUICK = [(100, 1e8, 10.0), (500, 1e4, 10.0), (2000, 1e4, 10.0)]


def measure_floor(segments: int, ratio: float, load: float = LOAD_REF, device: str = "cpu", *,
                  steps: int = 30) -> dict:
    """Residual noise reached by Newton's method at the converged state (tolerance and floor disabled).

    Phase 1 relaxes to residual 1e-4 (inside Newton's basin); phase 2 continues with tolerance 1e-300
    and floor_factor 1e-300 for ``steps`` iterations and records the residual of each iterate: its
    minimum (what luck can reach) and median (the typical noise a tolerance must sit above).
    """
    wr = warp_rods_module()
    from warp_rods.rod.presets import cantilever_model, planar_field

    spec = stiff_spec(ratio, segments)
    model = cantilever_model(spec, device=device)
    control = model.control(planar_field(spec, PHI_REF, load, device))
    state = model.state()
    r1 = wr.SolverImplicit(model, tolerance=1e-4, max_iterations=2000).relax(state, control)
    floor_used = float(wr.SolverImplicit(model).tolerance_floor[0])  # what the solver actually uses
    solver = wr.SolverImplicit(model, tolerance=1e-300, floor_factor=1e-300, use_graph=False)
    solver.prepare(state, control)
    hist = []
    for _ in range(steps):
        solver.step(state, control)
        hist.append(float(solver.residual.numpy()[0]))
        if solver.status.numpy()[0] != 0:
            break
    h = np.array(hist[5:] if len(hist) > 10 else hist)
    ratio_m = float(model.rod_stiffness_ratio_np[0])
    n = segments
    return {
        "segments": n,
        "stiffness_ratio": ratio_m,
        "load": load,
        "phase1_status": r1.status[0],
        "noise_min": float(h.min()),
        "noise_median": float(np.median(h)),
        "solver_floor": floor_used,
        "eps_N3": EPS * n**3,
        "eps_ratio_N": EPS * ratio_m * n,
        "proposed_floor": proposed_floor(n, ratio_m),
    }


def proposed_floor(segments: int, ratio: float, floor_factor: float = 10.0) -> float:
    """Proposed floor ``floor_factor·ε·max(N³, ratio·N)``.

    Positions are stored absolutely, so ulp(x) ≈ ε·L; the bending force on a node changes by
    E·I/h³·ε·L per ulp (E·I·ε·N³/L², i.e. ε·N³ in units of E·I/L²) and the stretching force by
    E·A/h·ε·L (ratio·ε·N). Measured coefficients: 0.3-0.9.
    """
    return floor_factor * EPS * max(segments**3, ratio * segments)

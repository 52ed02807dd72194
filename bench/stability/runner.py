"""Numerical stability matrix: stiff, extreme and adversarial cases, each against an expected outcome.

    python -m bench.stability                        # full matrix (~25 s on 2 CPU cores)
    python -m bench.stability --quick                # CI subset (~5 s)
    python -m bench.stability --json out/stability.json --plot out/stability.png

Every cell relaxes one rod with :class:`warp_rods.SolverImplicit` (a few cells use
:class:`warp_rods.SolverExplicit` for contrast, with a modest step cap) and reports its status
(converged / not converged / diverged / failed), final residual, the tolerance the solver used (the
requested 1e-8 or its round-off floor), iterations, wall time, the largest axial strain
(:func:`warp_rods.analysis.measures.max_axial_strain`) and, where a closed form exists, the tip error against
:mod:`analytic` (or a ``scipy.integrate.solve_bvp`` reference). Each cell states the outcome physics
predicts and why; a cell *passes* when its status is one of the expected ones and every accuracy or
branch check holds. The matrix is printed in full, then ``N passed, M failed``.

The "standard to beat": explicit rod codes blow up or stall on stiff materials (PyElastica #246,
E = 50 GPa; #25, a stiff suture needing dt = 1e-8·dl; #299, a helix under gravity) or settle silently
on the wrong branch. Here stiffness enters the implicit step only through the exact Hessian, so the
iteration count must not grow with E·A·L²/(E·I) or with E.

A second table measures the **round-off floor**: the residual noise Newton's method actually reaches
(tolerance 1e-300, floor disabled) after converging, against the solver's floor
``floor_factor·ε·(1 + |x_0|/L)·max(N³, ratio·N)`` (:class:`warp_rods.solvers.base.RelaxSolver`:
one ulp of the absolute positions moves bending forces by ~ε·N³ and stretching forces by
~ε·ratio·N, in units of E·I/L², per unit of 1 + |x_0|/L).

Cases are data in :mod:`bench.stability.cases` (:data:`CASES`; ``quick=True`` marks the CI subset)
so tests can import them: ``run_case(case, device)`` returns the cell as a dict with ``passed``.
"""

from __future__ import annotations

import sys
import time

from .cases import CASES, KNOWN_ISSUES, QUICK_CASES, Case
from .common import TOL
from .floor import FLOOR_GRID, FLOOR_GRID_QUICK, measure_floor
from .report import plot, print_floors, print_matrix


def run_case(case: Case, device: str = "cpu") -> dict:
    """Run one cell; returns its measurements with ``expected``, ``reason`` and ``passed``."""
    t0 = time.perf_counter()
    try:
        cell = case.run(device)
    except Exception as exc:  # a crash is an outcome too: reported, never hidden
        cell = {"status": f"error: {type(exc).__name__}: {exc}", "residual": float("nan"),
                "tolerance": float("nan"), "iterations": 0, "escapes": 0, "wall_s": float("nan"),
                "max_axial_strain": float("nan"), "tip_error_deg": None, "tip_error_L": None, "checks": [],
                "extra": {}}
    status_ok = cell["status"] in case.expected
    checks_ok = all(c["ok"] for c in cell["checks"])
    cell.update(name=case.name, group=case.group, solver=case.solver, expected=list(case.expected),
                reason=case.reason, status_ok=status_ok, checks_ok=checks_ok, passed=status_ok and checks_ok,
                known_issue=KNOWN_ISSUES.get(case.name), case_s=time.perf_counter() - t0)
    return cell


def main(argv=None) -> int:
    from scenes.common import create_parser, plot_path, write_json

    p = create_parser(__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="the CI subset only")
    p.add_argument("--no-floor", action="store_true", help="skip the round-off floor measurement")
    args = p.parse_args(argv)
    from warp_rods.validation import check_device

    device = check_device(args.device)
    cases = QUICK_CASES if args.quick else CASES
    t0 = time.perf_counter()
    cells = []
    for case in cases:
        cells.append(run_case(case, device))
        if not args.quiet:
            c = cells[-1]
            print(f"  {c['name']:<24s} {c['status']:<14s} {'PASS' if c['passed'] else 'FAIL'}  ({c['case_s']:.2f} s)",
                  file=sys.stderr)
    floors = []
    if not args.no_floor:
        for n, ratio, load in (FLOOR_GRID_QUICK if args.quick else FLOOR_GRID):
            floors.append(measure_floor(n, ratio, load, device))
    elapsed = time.perf_counter() - t0
    print(f"stability matrix ({'quick' if args.quick else 'full'}, device {device}, tolerance {TOL:g})")
    print_matrix(cells)
    if floors:
        print()
        print("round-off floor: residual noise reached after convergence [E·I/L²] (φ = 135°, L = 0.1 m)")
        print_floors(floors)
    n_pass = sum(c["passed"] for c in cells)
    n_fail = len(cells) - n_pass
    known = sum(1 for c in cells if not c["passed"] and c.get("known_issue"))
    print()
    print(f"{n_pass} passed, {n_fail} failed ({known} of them known core issues) of {len(cells)} cells "
          f"in {elapsed:.1f} s")
    from bench.common import machine_info

    write_json(args.json, {"device": device, "machine": machine_info(), "quick": args.quick,
                           "tolerance_requested": TOL, "cells": cells,
                           "floors": floors, "passed": n_pass, "failed": n_fail, "elapsed_s": elapsed})
    path = plot_path(args.plot, "stability_matrix.png")
    if path:
        plot(path, cells, floors)
    return 0 if n_fail == 0 else 1

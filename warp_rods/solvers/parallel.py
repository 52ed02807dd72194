"""Relax several independent batches at once, one CPU thread each.

Warp's CPU kernels are single-threaded, but a launch (and a graph replay) releases Python's GIL,
so independent models relaxed from different threads run on different cores: on the 2-core CI
machine two 512-rod shards relax in 1.07 s instead of 2.25 s one after the other. Split a large
batch into as many shards as there are cores (:meth:`warp_rods.rod.builder.RodBuilder.finalize_shards`
or one builder per shard) and give each its own solver.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

from .result import RelaxResult


def relax_parallel(jobs, *, threads: int | None = None, **relax_kwargs) -> list[RelaxResult]:
    """Relax ``jobs`` — a sequence of ``(solver, state, control)`` on distinct models — in a pool of
    ``threads`` (default: one per job, at most the CPU count). Returns the results in order.

    The solvers' graphs are captured here first, one after the other, so that no capture runs in
    a worker thread; the relaxations themselves only replay graphs.
    """
    jobs = list(jobs)
    if not jobs:
        return []
    models = {id(solver.model) for solver, _, _ in jobs}
    if len(models) != len(jobs):
        raise ValueError("relax_parallel needs one model per job: jobs sharing a model would race on its buffers")
    for solver, state, control in jobs:
        if not hasattr(solver, "capture"):
            raise ValueError(f"{type(solver).__name__} cannot record its graph up front; relax_parallel takes "
                             "SolverImplicit and SolverExplicit")
        solver.capture(state, control)
    n = threads or min(len(jobs), os.cpu_count() or 1)
    if n <= 1:
        return [solver.relax(state, control, **relax_kwargs) for solver, state, control in jobs]
    with ThreadPoolExecutor(max_workers=n) as pool:
        futures = [pool.submit(solver.relax, state, control, **relax_kwargs) for solver, state, control in jobs]
        return [f.result() for f in futures]

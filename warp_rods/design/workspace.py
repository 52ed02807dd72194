"""Workspace maps by simulation: where can the tip go for a set of controls?

A *sweep* is a picklable description (NumPy arrays and frozen dataclasses, no Warp arrays) of
many reference cantilevers (clamped at the origin along +x, :class:`~warp_rods.rod.presets.CantileverSpec`)
that differ only in the control they see:

* :class:`UniformSweep` — a uniform field, one direction per rod (unit vectors, world frame),
  each rod stepped through an increasing list of loads Λ = M|B|A L²/(E I) (``planar_sweep``:
  φ × Λ in the xy-plane; ``sphere_sweep``: directions on the sphere × Λ, any magnetisation).
  Every recorded load is a sample: n_directions × n_loads samples from n_directions rods.
* :class:`MagnetSweep` — a finite magnet (:class:`~warp_rods.fields.Cylinder` / ``Cuboid``),
  one pose (position, axis) per rod; one sample per rod.

**Continuation (which equilibrium is reported).** Every rod starts straight and the load is
ramped up in steps, each relaxation warm-started from the previous one: the load scale s ∈ (0, 1]
multiplies the rod's remanent magnetisation M (U = −Σ V m·B is bilinear in M and B, so this is
exactly the field ramp B → s·B, for any field kind). Uniform sweeps ramp through their own load
grid (with extra unrecorded steps where consecutive loads differ by more than ``max_load_step``);
magnet sweeps through ``ramp_steps`` equal steps. Each rod therefore follows the stable branch
that leaves the straight state, as the physical robot does when the field ramps up. Where the
problem is bistable — fields near antiparallel (φ ≳ 150°) at large Λ, where a rod bent the other
way is also stable (the hysteresis of ``scenes.rotating_field``) — that second branch is *not*
reported. Exactly antiparallel (φ = 180°) is a symmetric bifurcation: above Λ_cr = π²/4 the
solver leaves the straight saddle along negative curvature; :func:`planar_sweep` reports the
δy ≥ 0 branch (mirroring the solver's choice when it picked the other one, the two are mirror
images).

**Scale-out.** A sweep is split into shards of consecutive rods (what
:meth:`~warp_rods.rod.builder.RodBuilder.finalize_shards` makes); each shard is one Dask task,
:func:`run_shard`, which builds its own model from the description (:class:`ShardRun`). :func:`run_sweep` runs the
tasks in-process on Dask's threaded scheduler (default), on a ``distributed.LocalCluster``
(``workers=K``), or on a running cluster (``scheduler=ADDRESS``). The per-rod arithmetic does not
depend on which rods share a shard or where it runs, so the results are bit-for-bit identical
whichever way a sweep ran (for the same shard count and for any other). A lost worker's shard is
recomputed by Dask.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np

from ..fields import Cuboid, Cylinder, check_magnet_clearance, rotation_from_axis, workspace_bounds
from ..rod.presets import CantileverSpec
from ..validation import check_finite, check_int_at_least, check_positive
from .workspace_map import WorkspaceMap, merge_shards, sweep_key

#: The reference cantilever's base (clamped at the origin along +x).
ROD_BASE = (0.0, 0.0, 0.0)
#: A magnet's interpolation grid covers the sphere of radius (1 + margin)·L around the base.
REACH_MARGIN = 0.05


def _unit_rows(name: str, v) -> np.ndarray:
    a = np.atleast_2d(np.asarray(v, dtype=float))
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (n, 3) array, got shape {np.shape(v)}")
    check_finite(name, a)
    norm = np.linalg.norm(a, axis=1)
    if np.any(norm == 0.0):
        raise ValueError(f"{name} must have nonzero rows (row {int(np.flatnonzero(norm == 0.0)[0])} is zero)")
    return a / norm[:, None]


def _loads(loads) -> np.ndarray:
    lam = np.atleast_1d(np.asarray(loads, dtype=float))
    if lam.ndim != 1 or lam.size == 0:
        raise ValueError(f"loads must be a non-empty 1-D list of loads Lambda > 0, got {loads!r}")
    check_finite("loads", lam)
    if np.any(lam <= 0.0) or np.any(np.diff(lam) <= 0.0):
        raise ValueError(f"loads must be > 0 and strictly increasing, got {np.array2string(lam, threshold=8)}")
    return lam


def continuation_loads(loads, max_load_step: float = 1.0, max_load_ratio: float = 0.5) -> np.ndarray:
    """The loads a continuation from 0 visits to pass through ``loads`` (increasing): extra loads
    wherever the step would exceed max(max_load_step, max_load_ratio·Λ). The branch a rod ends
    on can depend on the load path where the problem is bistable, so every solve that claims
    "the branch from straight" (sweeps, the inverse's check) uses this one schedule."""
    out, prev = [], 0.0
    for lam in np.atleast_1d(np.asarray(loads, dtype=float)):
        while lam - prev > max(max_load_step, max_load_ratio * prev) * (1.0 + 1e-9):
            prev = prev + max(max_load_step, max_load_ratio * prev)
            out.append(prev)
        out.append(float(lam))
        prev = float(lam)
    return np.array(out)


@dataclass(frozen=True)
class UniformSweep:
    """Rods in uniform fields: rod r sees direction ``directions[r]`` at every load of ``loads``.

    Attributes:
        spec: the cantilever (geometry, material, magnetisation direction in the material frame).
        directions: (n, 3) unit field directions, world frame.
        loads: (K,) increasing loads Λ > 0 recorded per rod (|B| = spec.field_for_load(Λ) [T]).
        max_load_step, max_load_ratio: the largest Λ increase between two warm-started
            relaxations is max(max_load_step, max_load_ratio·Λ) (extra steps are inserted, not
            recorded): fine steps through the buckling range Λ ~ Λ_cr, geometric ones beyond.
        mirror_antiparallel: report the δy ≥ 0 branch for fields exactly along −x (planar maps).
        tolerance, max_iterations: of :class:`~warp_rods.solvers.SolverImplicit`.
    """

    spec: CantileverSpec
    directions: np.ndarray
    loads: np.ndarray
    max_load_step: float = 1.0
    max_load_ratio: float = 0.5
    mirror_antiparallel: bool = False
    tolerance: float = 1e-8
    max_iterations: int = 500
    kind: str = "uniform"

    @property
    def rod_count(self) -> int:
        return len(self.directions)

    @property
    def sample_count(self) -> int:
        return self.rod_count * len(self.loads)

    def levels(self) -> tuple[np.ndarray, np.ndarray]:
        """Load scales s = Λ/Λ_max of the continuation and which of them are recorded."""
        lam = continuation_loads(self.loads, self.max_load_step, self.max_load_ratio)
        return lam / float(self.loads[-1]), np.isin(lam, self.loads)

    def field_vectors(self) -> np.ndarray:
        """(n, 3) field at the largest load [T], world frame."""
        return self.directions * self.spec.field_for_load(float(self.loads[-1]))

    def make_field(self, start: int, stop: int, device: str):
        from ..fields import UniformField

        return UniformField(self.field_vectors()[start:stop], stop - start, device)


@dataclass(frozen=True)
class MagnetSweep:
    """Rods each facing one pose of a finite magnet (one sample per rod).

    Attributes:
        spec: the cantilever.
        magnet: :class:`~warp_rods.fields.Cylinder` or :class:`~warp_rods.fields.Cuboid`.
        positions: (n, 3) magnet centres [m], world frame.
        axes: (n, 3) unit magnetisation directions of the magnet, world frame (rotations[:, :, 2]).
        rotations: (n, 3, 3) local → world rotations of the magnet.
        ramp_steps: equal load steps of the continuation (s = k/ramp_steps).
        spacing: grid spacing of the magnet's sampled field [m]; ``bounds`` the grid box in the
            magnet frame, covering the rod's reach for *every* pose of the sweep (so that every
            shard builds the same grid).
    """

    spec: CantileverSpec
    magnet: Cylinder | Cuboid
    positions: np.ndarray
    axes: np.ndarray
    spacing: float
    bounds: np.ndarray
    rotations: np.ndarray | None = None
    ramp_steps: int = 6
    tolerance: float = 1e-8
    max_iterations: int = 500
    kind: str = "magnet"

    @property
    def rod_count(self) -> int:
        return len(self.positions)

    @property
    def sample_count(self) -> int:
        return self.rod_count

    def levels(self) -> tuple[np.ndarray, np.ndarray]:
        k = np.arange(1, self.ramp_steps + 1)
        rec = np.zeros(self.ramp_steps, dtype=bool)
        rec[-1] = True
        return k / self.ramp_steps, rec

    def make_field(self, start: int, stop: int, device: str):
        from ..fields import MagnetField

        return MagnetField(self.magnet, self.positions[start:stop], self.rotations[start:stop], bounds=self.bounds,
                           spacing=self.spacing, rod_count=stop - start, device=device)


def planar_sweep(spec: CantileverSpec, phi_deg, loads, **options) -> UniformSweep:
    """φ × Λ grid in the xy-plane (Fig. 9): field angles ``phi_deg`` [deg] from +x in (0, 180]."""
    phi = np.atleast_1d(np.asarray(phi_deg, dtype=float))
    check_finite("phi_deg", phi)
    if phi.size == 0 or np.any(phi <= 0.0) or np.any(phi > 180.0):
        raise ValueError(f"phi_deg must be a non-empty list of angles in (0, 180] degrees, got {phi_deg!r}")
    rad = np.radians(phi)
    dirs = np.column_stack([np.cos(rad), np.sin(rad), np.zeros_like(rad)])
    dirs[phi == 180.0] = (-1.0, 0.0, 0.0)
    return UniformSweep(spec, dirs, _loads(loads), mirror_antiparallel=True, **options)


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` nearly uniform unit vectors on the sphere (golden-angle spiral about the rod axis
    +x, from near +x to near −x; neither pole itself is a sample)."""
    n = check_int_at_least("direction count", count, 1)
    k = np.arange(n) + 0.5
    c = 1.0 - 2.0 * k / n  # cos of the angle from +x
    s = np.sqrt(np.maximum(0.0, 1.0 - c * c))
    psi = math.pi * (3.0 - math.sqrt(5.0)) * k
    return np.column_stack([c, s * np.cos(psi), s * np.sin(psi)])


def sphere_sweep(spec: CantileverSpec, directions, loads, **options) -> UniformSweep:
    """Field directions on the sphere (an (n, 3) array, or a count for :func:`fibonacci_sphere`) × loads."""
    if np.ndim(directions) == 0:
        directions = fibonacci_sphere(int(directions))
    return UniformSweep(spec, _unit_rows("directions", directions), _loads(loads), **options)


def magnet_sweep(spec: CantileverSpec, magnet, positions, axes=None, *, rotations=None, spacing: float | None = None,
                 ramp_steps: int = 6, **options) -> MagnetSweep:
    """One rod per magnet pose: ``positions`` (n, 3) [m] and either ``axes`` ((n, 3) or (3,)
    world magnetisation directions, minimal rotation from local z) or ``rotations`` (n, 3, 3),
    local → world.

    Raises ``ValueError`` when a pose puts the magnet (its bounding box) within the rod's reach
    (L around the base), or when the poses are so different that no single sampling box around
    the rod's reach (in the magnet frame) stays clear of the magnet: poses on a shell around the
    base with the same rotation relative to the radial direction share a tiny box. The spacing
    defaults to a fifth of the smallest gap between magnet and reach, within [L/60, L/10].
    """
    if not isinstance(magnet, (Cylinder, Cuboid)):
        raise ValueError(f"magnet must be a Cylinder or a Cuboid, got {magnet!r}")
    pos = np.atleast_2d(np.asarray(positions, dtype=float))
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] == 0:
        raise ValueError(f"positions must be a non-empty (n, 3) array in m, got shape {np.shape(positions)}")
    check_finite("positions", pos)
    if (axes is None) == (rotations is None):
        raise ValueError("give the magnet's axes or its rotations (exactly one)")
    if rotations is None:
        ax = np.asarray(axes, dtype=float)
        if ax.shape == (3,):
            ax = np.tile(ax, (len(pos), 1))
        ax = _unit_rows("axes", ax)
        if len(ax) != len(pos):
            raise ValueError(f"axes must have one row per position ({len(pos)}), got {len(ax)}")
        rot = np.array([rotation_from_axis(a) for a in ax])
    else:
        rot = np.asarray(rotations, dtype=float)
        if rot.shape != (len(pos), 3, 3):
            raise ValueError(f"rotations must have shape ({len(pos)}, 3, 3), got {rot.shape}")
        check_finite("rotations", rot)
        err = np.abs(np.einsum("nji,njk->nik", rot, rot) - np.eye(3)).max(axis=(1, 2))
        if np.any(err > 1e-9) or np.any(np.linalg.det(rot) < 0.0):
            raise ValueError(f"rotations must be proper rotation matrices (row {int(np.argmax(err))} is not)")
    ramp_steps = check_int_at_least("ramp_steps", ramp_steps, 1)
    reach = (1.0 + REACH_MARGIN) * spec.length
    gaps = []
    for p, r in zip(pos, rot):
        check_magnet_clearance(magnet, p, r, ROD_BASE, reach)
        local = r.T @ (np.asarray(ROD_BASE) - p)
        gaps.append(float(np.linalg.norm(np.maximum(np.abs(local) - magnet.half_extent, 0.0))) - reach)
    if spacing is None:
        spacing = float(np.clip(min(gaps) / 5.0, spec.length / 60.0, spec.length / 10.0))
    spacing = check_positive("spacing", spacing, "m")
    bounds = workspace_bounds(ROD_BASE, reach, pos, rotation=rot)
    pad = 2.0 * spacing  # the field's own padding of the sampled box
    if np.all(bounds[:, 0] - pad <= magnet.half_extent) and np.all(bounds[:, 1] + pad >= -magnet.half_extent):
        raise ValueError("the magnet poses are too different for one sampled field: the box holding the rod's reach "
                         f"in the magnet frame, {np.round(bounds, 5).tolist()} m, overlaps the magnet; split the "
                         "sweep by orientation or use poses on a shell around the base")
    return MagnetSweep(spec, magnet, pos, rot[:, :, 2].copy(), spacing, bounds, rotations=rot,
                       ramp_steps=ramp_steps, **options)


def kernel_cache_root() -> str:
    """This process's Warp kernel cache root (what ``WARP_CACHE_PATH`` names; Warp appends its
    version to it), initialising Warp if needed."""
    import warp as wp

    wp.init()
    resolved = os.path.realpath(str(wp.config.kernel_cache_dir))
    if os.path.basename(resolved) == wp.config.version:
        return os.path.dirname(resolved)
    return resolved


def _use_kernel_cache(root: str | None) -> None:
    """Make this process build into and load from the kernel cache under ``root`` (a worker
    must use the same cache as the process that submitted the sweep)."""
    if not root:
        return
    import warp as wp

    os.environ["WARP_CACHE_PATH"] = root
    want = os.path.join(os.path.realpath(root), wp.config.version)
    current = wp.config.kernel_cache_dir
    if current is None:
        wp.config.kernel_cache_dir = root  # read by wp.init(), which appends the version
    elif os.path.realpath(str(current)) != want:
        wp.config.kernel_cache_dir = want  # already initialised: module loads read the config


class ShardRun:
    """Rods ``start:stop`` of ``sweep``, built (model, field, solver) and ready to :meth:`run`.

    Building here rather than shipping arrays is what lets the same shard run in a thread, a
    worker process or on a remote worker. ``use_graph``: record the solver's Warp graph now (a CPU
    capture is process-wide: record every shard's graph before any shard runs in another thread,
    as :func:`run_sweep` does, or run without one).
    """

    def __init__(self, sweep, start: int, stop: int, *, use_graph: bool = False, kernel_cache: str | None = None):
        _use_kernel_cache(kernel_cache)
        from ..rod.presets import cantilever_model
        from ..solvers import SolverImplicit
        from ..terms import default_terms

        if not 0 <= start < stop <= sweep.rod_count:
            raise ValueError(f"shard range must satisfy 0 <= start < stop <= {sweep.rod_count}, got {start}:{stop}")
        t0 = time.perf_counter()
        self.sweep, self.start, self.stop = sweep, start, stop
        self.model = model = cantilever_model(sweep.spec, rod_count=stop - start, device="cpu")
        self.control = model.control(sweep.make_field(start, stop, model.device))
        self.solver = SolverImplicit(model, default_terms(model, self.control), tolerance=sweep.tolerance,
                                     max_iterations=sweep.max_iterations, use_graph=use_graph)
        self.state = model.state()
        if use_graph:
            self.solver.capture(self.state, self.control)
        self.setup_time_s = time.perf_counter() - t0

    def run(self) -> dict:
        """Relax through the continuation; NumPy results per recorded sample (rod-major):
        ``tip`` [m], ``tangent`` (unit tip tangent), ``load_scale``, ``status`` (worst along the
        continuation), ``iterations`` (summed over the continuation), ``residual``."""
        t0 = time.perf_counter()
        model, solver, state, control = self.model, self.solver, self.state, self.control
        mag0 = model.magnetization.numpy().copy()
        levels, record = self.sweep.levels()
        n = self.stop - self.start
        tip_node = model.topology.node_start + model.rod_segments_np
        tip_edge = model.topology.edge_start + model.rod_segments_np - 1
        rows = {k: [] for k in ("tip", "tangent", "load_scale", "status", "iterations", "residual")}
        iterations = np.zeros(n, dtype=np.int64)
        worst = np.ones(n, dtype=np.int32)  # worst status met along the continuation
        try:
            for s, rec in zip(levels, record):
                model.magnetization.assign(mag0 * s)
                res = solver.relax(state, control)
                iterations += res.iterations
                worst = np.maximum(worst, res.status_codes)
                if rec:
                    rows["tip"].append(state.x.numpy()[tip_node].copy())
                    rows["tangent"].append(state.tangent.numpy()[tip_edge].copy())
                    rows["load_scale"].append(np.full(n, s))
                    rows["status"].append(worst.copy())
                    rows["iterations"].append(iterations.copy())
                    rows["residual"].append(res.residual.copy())
        finally:
            model.magnetization.assign(mag0)
        out = {k: np.stack(v, axis=1).reshape(n * len(v), *np.shape(v[0])[1:]) for k, v in rows.items()}
        out["rod"] = np.repeat(np.arange(self.start, self.stop), int(record.sum()))
        out["wall_time_s"] = time.perf_counter() - t0 + self.setup_time_s
        return out


def run_shard(sweep, start: int, stop: int, *, use_graph: bool = False, kernel_cache: str | None = None) -> dict:
    """Build and run rods ``start:stop`` of ``sweep`` (:class:`ShardRun`): the Dask task."""
    return ShardRun(sweep, start, stop, use_graph=use_graph, kernel_cache=kernel_cache).run()


def shard_bounds(rod_count: int, shards: int) -> list[tuple[int, int]]:
    """Consecutive, nearly equal rod ranges (as :meth:`RodBuilder.finalize_shards` splits)."""
    shards = check_int_at_least("shards", shards, 1)
    if shards > rod_count:
        raise ValueError(f"shards must be in [1, {rod_count}] (the sweep's rod count), got {shards}")
    b = np.linspace(0, rod_count, shards + 1).round().astype(int)
    return list(zip(b[:-1].tolist(), b[1:].tolist()))


def run_sweep(sweep, *, shards: int | None = None, workers: int | None = None, scheduler: str | None = None,
              client=None, timeout: float = 10.0, task=None) -> WorkspaceMap:
    """Run ``sweep`` as Dask tasks, one per shard, and merge the samples in rod order.

    Args:
        shards: number of shards (default: ``workers``, or the CPU count; at most the rod count).
        workers: start a ``distributed.LocalCluster`` of this many single-threaded worker
            processes for this call (closed afterwards).
        scheduler: address of a running Dask scheduler (e.g. ``tcp://10.0.0.5:8786``); a
            scheduler that does not answer within ``timeout`` [s] raises ``ValueError``.
        client: an existing ``distributed.Client`` to submit to.
        task: the function computing one shard (default :func:`run_shard`; same signature): a
            wrapper can add logging or fault injection.

    Without ``workers``/``scheduler``/``client`` the tasks run in this process on Dask's threaded
    scheduler (Warp's CPU launches release the GIL, so shards use the cores in parallel).
    """
    import dask
    import warp as wp

    given = [workers is not None, scheduler is not None, client is not None]
    if sum(given) > 1:
        raise ValueError("give at most one of workers, scheduler and client")
    if workers is not None:
        workers = check_int_at_least("workers", workers, 1)
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"scheduler must be an address such as 'tcp://host:8786', got {scheduler!r}")
    timeout = check_positive("timeout", timeout, "s")
    task = run_shard if task is None else task
    n_shards = shards if shards is not None else min(sweep.rod_count, workers or os.cpu_count() or 1)
    ranges = shard_bounds(sweep.rod_count, n_shards)
    cache = kernel_cache_root()
    distributed_run = any(given)
    t0 = time.perf_counter()
    if not distributed_run:
        if task is run_shard:
            # threads of one process: record every shard's graph here, before any runs (a CPU
            # capture is process-wide), then the threads only replay them (as relax_parallel does)
            runners = [ShardRun(sweep, a, b, use_graph=True, kernel_cache=cache) for a, b in ranges]
            tasks = [dask.delayed(r.run, pure=False)() for r in runners]
        else:
            tasks = [dask.delayed(task, pure=False)(sweep, a, b, use_graph=False, kernel_cache=cache) for a, b in ranges]
        parts = dask.compute(*tasks, scheduler="threads", num_workers=min(len(tasks), os.cpu_count() or 1))
        return merge_shards(sweep, list(parts), time.perf_counter() - t0, "threads")
    # a worker process with one thread may record and replay graphs inside its task
    tasks = [dask.delayed(task, pure=False)(sweep, a, b, use_graph=True, kernel_cache=cache) for a, b in ranges]
    from distributed import Client, LocalCluster

    cluster = own_client = None
    try:
        if workers is not None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            own_client = Client(cluster)
            label = f"local-cluster ({workers} workers)"
        elif scheduler is not None:
            try:
                own_client = Client(scheduler, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"scheduler {scheduler!r} did not answer within {timeout:g} s: {exc}") from None
            label = scheduler
        else:
            label = "client"
        c = own_client or client
        use_graph = all(v.get("nthreads", 1) == 1 for v in c.scheduler_info().get("workers", {}).values())
        if not use_graph:
            tasks = [dask.delayed(task, pure=False)(sweep, a, b, use_graph=False, kernel_cache=cache)
                     for a, b in ranges]
        t0 = time.perf_counter()
        parts = c.gather(c.compute(tasks))
        return merge_shards(sweep, list(parts), time.perf_counter() - t0, label)
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()


__all__ = ["UniformSweep", "MagnetSweep", "WorkspaceMap", "planar_sweep", "sphere_sweep", "magnet_sweep",
           "fibonacci_sphere", "continuation_loads", "ShardRun", "run_shard", "run_sweep", "kernel_cache_root", "shard_bounds", "sweep_key", "ROD_BASE"]

"""The samples of a workspace sweep (:class:`WorkspaceMap`), their cache key and the merge of
shard results (see :mod:`warp_rods.design.workspace`)."""

from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import numpy as np


@dataclass
class WorkspaceMap:
    """Samples of a sweep: what the tip did for every control (rows: samples, rod-major).

    Attributes:
        sweep: the description that produced it.
        tip_over_L: (S, 3) tip positions / L (base at the origin).
        tangent: (S, 3) unit tip tangents.
        rod: (S,) index of the rod (direction or pose) of each sample.
        load: (S,) Λ (uniform sweeps: the load of the sample; magnet sweeps: NaN).
        field_T: (S, 3) uniform field [T] (NaN for magnet sweeps).
        status: (S,) worst solver status along the continuation (1 = converged throughout).
        iterations: (S,) pseudo-time steps summed over the continuation up to the sample.
        wall_time_s: time of :func:`run_sweep`; shard_times_s: per shard (inside the task).
        execution: how it ran ("threads", "local-cluster", or the scheduler address).
    """

    sweep: object
    tip_over_L: np.ndarray
    tangent: np.ndarray
    rod: np.ndarray
    load: np.ndarray
    field_T: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    wall_time_s: float = 0.0
    shard_times_s: list = dc_field(default_factory=list)
    execution: str = "threads"
    mirrored: np.ndarray | None = None

    @property
    def sample_count(self) -> int:
        return len(self.rod)

    @property
    def converged(self) -> bool:
        return bool(np.all(self.status == 1))

    def controls(self, k: int) -> dict:
        """The control that produced sample ``k`` (SI, world frame)."""
        sw = self.sweep
        r = int(self.rod[k])
        if sw.kind == "uniform":
            b = self.field_T[k]
            return {"field_T": b.tolist(), "field_direction": sw.directions[r].tolist(), "load": float(self.load[k])}
        return {"magnet_position_m": sw.positions[r].tolist(), "magnet_axis": sw.axes[r].tolist()}

    def nearest(self, target_over_L, *, direction=None, direction_weight: float = 0.0) -> int:
        """Index of the converged sample whose tip is closest to ``target_over_L`` (plus
        ``direction_weight``·|t − direction| when a tip direction is asked for)."""
        t = np.asarray(target_over_L, dtype=float)
        d = np.linalg.norm(self.tip_over_L - t, axis=1)
        if direction is not None:
            d = d + direction_weight * np.linalg.norm(self.tangent - np.asarray(direction, float), axis=1)
        d = np.where(self.status == 1, d, np.inf)
        return int(np.argmin(d))

    def grid(self, name: str) -> np.ndarray:
        """A per-sample array reshaped to (rods, loads) (uniform sweeps)."""
        return getattr(self, name).reshape(self.sweep.rod_count, -1, *getattr(self, name).shape[1:])

    def save(self, path: str) -> None:
        """Write the samples (and the sweep's arrays) to an ``.npz`` file."""
        np.savez_compressed(path, tip_over_L=self.tip_over_L, tangent=self.tangent, rod=self.rod, load=self.load,
                            field_T=self.field_T, status=self.status, iterations=self.iterations,
                            key=np.frombuffer(sweep_key(self.sweep).encode(), dtype=np.uint8))

    @staticmethod
    def load_file(path: str, sweep) -> "WorkspaceMap | None":
        """The map saved at ``path`` if it was made by an identical ``sweep``, else None."""
        try:
            with np.load(path) as z:
                if bytes(z["key"]).decode() != sweep_key(sweep):
                    return None
                return WorkspaceMap(sweep, z["tip_over_L"], z["tangent"], z["rod"], z["load"], z["field_T"],
                                    z["status"], z["iterations"], execution="cache")
        except (OSError, KeyError, ValueError):
            return None


def sweep_key(sweep) -> str:
    """A digest of everything that determines a sweep's results (cache key)."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(vars(sweep)):
        v = getattr(sweep, name)
        h.update(name.encode())
        h.update(np.ascontiguousarray(v).tobytes() if isinstance(v, np.ndarray) else repr(v).encode())
    return h.hexdigest()


def merge_shards(sweep, parts: list[dict], wall: float, execution: str) -> WorkspaceMap:
    """One :class:`WorkspaceMap` from the shards' results (in rod order)."""
    cat = {k: np.concatenate([p[k] for p in parts]) for k in ("tip", "tangent", "load_scale", "status", "iterations",
                                                                "rod")}
    L = sweep.spec.length
    tips = cat["tip"] / L
    tangent = cat["tangent"]
    rod = cat["rod"]
    mirrored = None
    if sweep.kind == "uniform":
        lam_max = float(sweep.loads[-1])
        load = cat["load_scale"] * lam_max
        field_t = sweep.directions[rod] * np.array([sweep.spec.field_for_load(v) for v in load])[:, None]
        if sweep.mirror_antiparallel:
            anti = np.all(sweep.directions[rod] == (-1.0, 0.0, 0.0), axis=1)
            mirrored = anti & (tips[:, 1] < 0.0)
            tips[mirrored, 1] *= -1.0
            tangent[mirrored, 1] *= -1.0
    else:
        load = np.full(len(rod), np.nan)
        field_t = np.full((len(rod), 3), np.nan)
    return WorkspaceMap(sweep, tips, tangent, rod, load, field_t, cat["status"], cat["iterations"], wall,
                        [float(p["wall_time_s"]) for p in parts], execution, mirrored)


__all__ = ["WorkspaceMap", "merge_shards", "sweep_key"]

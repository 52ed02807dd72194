"""Shared helpers of the benchmark scripts: machine description, timing, output."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable

import numpy as np


def machine_info() -> dict:
    """CPU model, core count, memory and library versions (printed with every benchmark)."""
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpu_count": os.cpu_count()}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
        with open("/proc/meminfo", encoding="utf-8") as f:
            info["memory_kB"] = int(f.readline().split()[1])
    except OSError:
        pass
    import warp as wp

    info["warp"] = wp.config.version
    info["numpy"] = np.__version__
    return info


def best_time(fn: Callable[[], object], repeats: int = 3, min_seconds: float = 0.0) -> tuple[float, object]:
    """Smallest wall time of ``repeats`` calls (after the caller's warm-up) and the last result;
    with ``min_seconds``, calls go on until that much time has passed as well (as ``timeit``'s
    autorange does): on this shared VM the machine slows down in bursts of ~0.1–0.5 s, which 15
    calls of a 1 ms solve all fall into (N = 100: 0.96–1.49 ms between runs of the same code)."""
    best, out = float("inf"), None
    start = time.perf_counter()
    done = 0
    while done < max(1, repeats) or time.perf_counter() - start < min_seconds:
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        done += 1
    return best, out


def warp_bytes(*objects) -> int:
    """Bytes held in Warp arrays that are attributes of ``objects`` (model, state, solver, …)."""
    import warp as wp

    seen, total = set(), 0
    for obj in objects:
        for v in vars(obj).values():
            items = v if isinstance(v, (list, tuple)) else [v]
            for a in items:
                if hasattr(a, "__dict__") and not isinstance(a, wp.array) and a is not obj:
                    for w in vars(a).values():
                        if isinstance(w, wp.array) and id(w) not in seen:
                            seen.add(id(w))
                            total += w.capacity
                if isinstance(a, wp.array) and id(a) not in seen:
                    seen.add(id(a))
                    total += a.capacity
    return total


def write_json(path: str, data: dict) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2, default=float)
        f.write("\n")
    print(f"wrote {path}")

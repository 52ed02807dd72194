"""``launch``: ``wp.launch`` that replays a recorded command for a call it has seen before.

``wp.launch`` packs every argument again on each call (~60 µs of Python for a contact kernel's
25 arguments; ~40 launches per navigation increment run outside the solver's captured graph).
Here a launch is recorded once (``record_cmd=True``) per kernel, dimension and arguments (arrays by
identity, kept alive with the record; scalars by value) and replayed (~1/3 of the overhead).
Same kernel, same arguments, same result. Inside a graph capture it is plain ``wp.launch``.
"""

from __future__ import annotations

from collections import OrderedDict

import warp as wp

try:  # the capture in progress (CPU graphs record launches through it)
    from warp._src import context as _ctx
except ImportError:  # pragma: no cover
    _ctx = None

#: Recorded launches kept (least recently used dropped first).
CACHE_SIZE = 512
_cache: OrderedDict = OrderedDict()


def _key(v):
    if isinstance(v, (bool, int, float, str)):
        return (type(v), v)
    value = getattr(v, "value", None)
    if value is not None and type(v).__module__.startswith("warp"):
        return (type(v), value)  # a warp scalar (wp.float64(...))
    return (None, id(v))


def _capturing() -> bool:
    rt = getattr(_ctx, "runtime", None) if _ctx is not None else None
    return rt is None or getattr(rt, "_apic_capture", None) is not None or len(getattr(rt, "captures", ()) or ()) > 0


def launch(kernel, dim, inputs=(), outputs=(), device=None) -> None:
    """``wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)``, replayed."""
    if _capturing():
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)
        return
    key = (id(kernel), dim if not isinstance(dim, list) else tuple(dim), str(device),
           tuple(_key(v) for v in inputs), tuple(_key(v) for v in outputs))
    hit = _cache.get(key)
    if hit is None:
        cmd = wp.launch(kernel, dim=dim, inputs=list(inputs), outputs=list(outputs), device=device, record_cmd=True)
        hit = (cmd, kernel, tuple(inputs), tuple(outputs))  # the arguments kept alive: ids stay theirs
        _cache[key] = hit
        if len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    hit[0].launch()


__all__ = ["launch"]

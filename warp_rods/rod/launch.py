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

try:  # the capture in progress (CPU graphs record launches through it); Warp's scalar types
    from warp._src import context as _ctx
    from warp._src import types as _wtypes
except ImportError:  # pragma: no cover
    _ctx = _wtypes = None

#: Recorded launches kept (least recently used dropped first).
CACHE_SIZE = 512
_cache: OrderedDict = OrderedDict()


_KIND: dict = {}  # type → 0 Python scalar (by value), 1 Warp scalar (by .value), 2 object (by identity)


def _kind(t) -> int:
    if t in (bool, int, float, str):
        return 0
    scalars = getattr(_wtypes, "scalar_types", ()) if _wtypes is not None else ()
    if t in scalars:
        return 1
    return 2


def _key(v):
    t = type(v)
    k = _KIND.get(t)
    if k is None:
        k = _KIND[t] = _kind(t)
    if k == 2:
        return id(v)
    return (t, v if k == 0 else v.value)


def _capturing() -> bool:
    rt = getattr(_ctx, "runtime", None) if _ctx is not None else None
    return rt is None or getattr(rt, "_apic_capture", None) is not None or len(getattr(rt, "captures", ()) or ()) > 0


def launch(kernel, dim, inputs=(), outputs=(), device=None) -> None:
    """``wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)``, replayed."""
    if _capturing():
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)
        return
    key = (id(kernel), dim if not isinstance(dim, list) else tuple(dim), str(device),
           tuple(map(_key, inputs)), tuple(map(_key, outputs)))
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

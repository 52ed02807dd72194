"""User-style vessel meshes for tests and checks: what users bring, generated deterministically.

Each function returns ``(vertices, faces, info)``: vertices in the requested ``units`` ("mm", "cm" or
"m"), faces (F,3) int64, and ``info`` with the places a user would type, in the same units:
``inlet`` (a point at the inlet), ``inlet_dir`` (into the lumen), ``targets`` {name: point}. No face
is flagged as a cap: a closed end is a wall, an open end a boundary loop, as in a user's file.

* :func:`capped_phantom`: the procedural phantom, watertight (its flat inlet/outlet discs kept as wall).
* :func:`arch_descending`: an aortic arch open only at its descending aorta (branch ends closed), metres.
* :func:`coarse_arch`: an open aortic arch, ~1,200 triangles, edges ~10 mm, 6 openings, iliac to carotid.
* :func:`nonplanar_outlet_tube`: a bent tube whose outlet is a saddle (30 % of its radius off plane).
* :func:`blind_tube`: a tube open at one end only (a single opening).
* :func:`fine_phantom`: the phantom subdivided to >= 300k triangles (load and route timing).
"""

from __future__ import annotations

import numpy as np

from .repair import UNITS

_MM = 1e-3


def _in(units: str, mm) -> np.ndarray:
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    return np.asarray(mm, np.float64) * (_MM / UNITS[units])


def capped_phantom(seed: int = 0, units: str = "mm"):
    """The phantom of ``seed`` as a closed surface: the inlet disc is wall, to be cut open at the inlet."""
    from .phantom import make_phantom

    ph = make_phantom(seed)
    end = ph.ends[0]
    info = {"units": units, "inlet": _in(units, end.center / _MM), "inlet_dir": np.asarray(end.normal, float),
            "targets": {k: _in(units, t / _MM) for k, t in ph.targets.items()}}
    return _in(units, ph.vertices / _MM), np.asarray(ph.faces, np.int64), info


def arch_descending(units: str = "m", seed: int = 0):
    """An aortic arch open only at its descending aorta; the root and the branch ends closed."""
    from .anatomy import make_aortic_arch

    v, f, a = make_aortic_arch(seed=seed, arch_only=True, return_info=True, target_back_mm=30.0)
    o = a["ends"]["descending_aorta"]
    info = {"units": units, "inlet": _in(units, o["center"]), "inlet_dir": np.asarray(o["normal"], float),
            "targets": {"right_carotid": _in(units, a["targets"]["brachiocephalic_rcca"]),
                        "left_carotid": _in(units, a["targets"]["left_common_carotid"])}}
    return _in(units, v), np.asarray(f, np.int64), info


def coarse_arch(units: str = "mm", seed: int = 0):
    """An open aortic arch as coarse as simulators ship it: rings of 7 every 16 mm (~1,200 triangles,
    edges ~10 mm), 6 openings (iliacs and supra-aortic branches; the aortic root closed), inward normals."""
    from .anatomy import _OPENINGS, make_aortic_arch

    ends = [n for n in _OPENINGS if n != "aorta"]
    v, f, a = make_aortic_arch(seed=seed, ring_spacing_mm=16.0, ring_segments=7, open_ends=ends,
                               return_info=True, target_back_mm=80.0)
    info = {"units": units, "inlet": _in(units, a["iliac_center"]), "inlet_dir": np.asarray(a["iliac_normal"]),
            "targets": {"right_carotid": _in(units, a["carotid_target"]),
                        "left_carotid": _in(units, a["targets"]["left_common_carotid"])},
            "route_length": a["route_length"] * _MM / UNITS[units]}
    return _in(units, v), np.asarray(f, np.int64), info


def _tube(centerline, radius, sections):
    c = np.asarray(centerline, float)
    t = np.gradient(c, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    u = np.cross(t[0], [0.0, 0.0, 1.0] if abs(t[0, 2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    phi = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    rings, frames = [], []
    for i in range(len(c)):
        u = u - (u @ t[i]) * t[i]
        u /= np.linalg.norm(u)
        w = np.cross(t[i], u)
        frames.append((u.copy(), w, t[i]))
        rings.append(c[i] + radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w))
    faces = []
    for i in range(len(c) - 1):
        for j in range(sections):
            a, b = i * sections + j, i * sections + (j + 1) % sections
            faces += [(a, b, b + sections), (a, b + sections, a + sections)]
    return np.concatenate(rings), np.asarray(faces, np.int64), frames, phi


def nonplanar_outlet_tube(units: str = "mm", saddle: float = 0.3):
    """A quarter-circle tube (radius 2 mm, bend radius 20 mm), open at both ends; its inlet is planar,
    its outlet ring is a saddle displaced axially by ``saddle`` x radius x cos(2 phi)."""
    s = np.linspace(0.0, 0.5 * np.pi, 40)
    c = np.stack([20.0 * np.sin(s), 20.0 * (1 - np.cos(s)), np.zeros_like(s)], 1)
    c = np.concatenate([np.stack([np.linspace(-10.0, 0.0, 10, endpoint=False), np.zeros(10), np.zeros(10)], 1), c])
    r = 2.0
    v, f, frames, phi = _tube(c, r, 24)
    u, w, t = frames[-1]
    v[-24:] += (saddle * r * np.cos(2 * phi))[:, None] * t
    info = {"units": units, "inlet": _in(units, c[0]), "inlet_dir": np.array([1.0, 0.0, 0.0]),
            "targets": {"outlet": _in(units, c[-4])}}
    return _in(units, v), f, info


def blind_tube(units: str = "mm"):
    """A straight tube of radius 2 mm and 40 mm, open at x = 0 only (the far end a flat fan cap: wall)."""
    c = np.stack([np.linspace(0.0, 40.0, 41), np.zeros(41), np.zeros(41)], 1)
    v, f, _, _ = _tube(c, 2.0, 24)
    last = len(v) - 24
    v = np.concatenate([v, c[-1:]])
    cap = [(len(v) - 1, last + (j + 1) % 24, last + j) for j in range(24)]
    f = np.concatenate([f, np.asarray(cap, np.int64)])
    info = {"units": units, "inlet": _in(units, c[0]), "inlet_dir": np.array([1.0, 0.0, 0.0]),
            "targets": {"end": _in(units, c[-6])}}
    return _in(units, v), f, info


def fine_phantom(units: str = "mm", min_faces: int = 300_000):
    """The open phantom (seed 0, discs removed) subdivided (each triangle into 4) to >= ``min_faces``."""
    import trimesh

    from .phantom import make_phantom

    ph = make_phantom(0)
    v, f = ph.vertices / _MM, np.asarray(ph.faces[~ph.cap_faces], np.int64)
    while len(f) < min_faces:
        v, f = trimesh.remesh.subdivide(v, f)
    end = ph.ends[0]
    info = {"units": units, "inlet": _in(units, end.center / _MM), "inlet_dir": np.asarray(end.normal, float),
            "targets": {k: _in(units, t / _MM) for k, t in ph.targets.items()}}
    return _in(units, v), np.asarray(f, np.int64), info


__all__ = ["arch_descending", "blind_tube", "capped_phantom", "coarse_arch", "fine_phantom", "nonplanar_outlet_tube"]

"""A user-style aortic arch: a coarse, OPEN, wrongly wound triangle surface in millimetres.

The test case for meshes as users bring them (segmented from CT or made for phantoms): from an iliac artery up
the abdominal and descending aorta, over the arch, into the supra-aortic branches, ~450 mm of centerline.

Route (stated, as the issue asks): each vessel is a coarse swept tube (rings of 8-12 vertices every ~10 mm,
``sweep.tube_mesh``) along a cubic-spline centerline through anatomical control points (jittered by the seed),
the aortic bifurcation is covered by a sphere of 1.1 x the distal aortic radius, everything is united with
manifold3d into one closed surface, then the flat end discs (the tubes' caps at every inlet/outlet) are
deleted, leaving open boundary loops of 8-12 edges, and finally every face is reversed so that the normals
point INTO the lumen, the wrong way, as many users' meshes do.

Frame (mm): x to the patient's left, y posterior, z cranial; the right iliac opening is near the origin.
Vessels (diameters): iliacs 9 mm, abdominal aorta 15 -> 20 mm, thoracic aorta 22 mm, ascending aorta 25 mm,
brachiocephalic trunk 12 mm continuing as the right common carotid 7.5 mm, right subclavian 8 mm, left common
carotid 7.5 mm, left subclavian 9 mm (adult values, e.g. Gray's Anatomy; the mCR arch of ETH Zurich is similar).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from . import sweep

__all__ = ["make_aortic_arch"]

# centerline control points [mm]; a branch starts on its parent's centerline, nearest to its origin point
_AORTA = [(0, 18, 80), (0, 20, 130), (0, 24, 190), (2, 27, 250), (5, 25, 300), (3, 13, 330), (-3, -2, 338),
          (-9, -16, 330), (-11, -25, 312), (-9, -28, 285)]
_VESSELS = {
    # name: (parent, origin (its nearest parent centerline point starts the branch) or None, control points, radius at start, radius at end,
    #        ring segments)
    "aorta": (None, None, _AORTA, 7.5, 12.5, 12),
    "right_iliac": (None, None, [(-42, 6, 0), (-36, 10, 30), (-20, 14, 60), (0, 18, 80)], 4.5, 4.5, 8),
    "left_iliac": (None, None, [(42, 6, 0), (36, 10, 30), (20, 14, 60), (0, 18, 80)], 4.5, 4.5, 8),
    "brachiocephalic_rcca": ("aorta", (-6, -8, 337), [(-12, -8, 355), (-20, -6, 372), (-24, -4, 395), (-26, 0, 430),
                                             (-27, 2, 470)], 6.0, 3.75, 10),
    "right_subclavian": ("brachiocephalic_rcca", (-20, -6, 372), [(-38, -4, 378), (-55, 0, 380), (-75, 3, 374)],
                         4.0, 4.0, 8),
    "left_common_carotid": ("aorta", (0, 3, 339), [(2, 2, 360), (6, 3, 390), (10, 5, 430), (12, 6, 470)], 3.75, 3.75, 8),
    "left_subclavian": ("aorta", (5, 14, 332), [(12, 16, 350), (25, 20, 368), (45, 22, 375), (68, 25, 370)], 4.5, 4.5, 8),
}
_OPENINGS = ["right_iliac", "left_iliac", "aorta", "brachiocephalic_rcca", "right_subclavian",
             "left_common_carotid", "left_subclavian"]
_RING_SPACING_MM = 10.0
_BIFURCATION_BULGE = 1.1


def _spline(points: np.ndarray, step: float = 0.5) -> np.ndarray:
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.linspace(0.0, chord[-1], int(np.ceil(chord[-1] / step)) + 1)
    return CubicSpline(chord, points, axis=0, bc_type="natural")(s)


def _arc(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _centerlines(seed: int) -> dict[str, dict]:
    """Dense centerlines (0.5 mm steps) [mm] with radius profiles, the seed jittering interior control points."""
    rng = np.random.default_rng(seed)
    lines: dict[str, dict] = {}
    for name, (parent, origin, ctrl, r0, r1, segments) in _VESSELS.items():
        ctrl = np.array(ctrl, dtype=np.float64)
        jitter = rng.normal(0.0, 2.0, ctrl.shape) if seed else np.zeros(ctrl.shape)
        if parent is not None:
            p_line = lines[parent]["points"]
            k = int(np.argmin(np.linalg.norm(p_line - np.asarray(origin, np.float64), axis=1)))
            ctrl = np.concatenate([p_line[k][None], ctrl + jitter])
            start_index = k
        else:
            jitter[-1 if name.endswith("iliac") else 0] = 0.0  # the aortic bifurcation is shared
            if name == "aorta":
                jitter[0] = 0.0
            ctrl = ctrl + jitter
            start_index = None
        pts = _spline(ctrl)
        s = _arc(pts)
        if name == "aorta":  # distal abdominal aorta 15 mm, 20 mm from 60 mm up, 22-25 mm in the chest
            radii = np.interp(s, [0.0, 60.0, 180.0, 0.75 * s[-1], s[-1]], [r0, 10.0, 11.0, 11.5, r1])
        else:
            radii = np.interp(s, [0.0, 0.25 * s[-1], s[-1]], [r0, r0, r1])
        lines[name] = {"points": pts, "radii": radii, "parent": parent, "start_index": start_index,
                       "segments": segments}
    return lines


def _route(lines: dict, target_back_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """The centerline route from the right iliac opening into the right common carotid, and the target point."""
    iliac = lines["right_iliac"]["points"]
    aorta = lines["aorta"]["points"][: lines["brachiocephalic_rcca"]["start_index"] + 1]
    bca = lines["brachiocephalic_rcca"]["points"]
    s = _arc(bca)
    keep = s <= s[-1] - target_back_mm
    route = np.concatenate([iliac, aorta[1:], bca[1:][keep[1:]]])
    return route, route[-1]


def make_aortic_arch(
    path=None, *, seed: int = 0, target_back_mm: float = 60.0, return_info: bool = False,
    ring_spacing_mm: float = _RING_SPACING_MM, ring_segments: int | None = None, open_ends=None,
    arch_only: bool = False,
):
    """A coarse, open, inward-wound aortic arch in millimetres (see the module docstring).

    Args:
        path: when given, the surface is written there as binary STL (millimetres, no sidecar).
        seed: 0 gives the nominal anatomy; other seeds jitter the control points (sigma 2 mm).
        target_back_mm: how far before the right carotid's outlet the carotid target lies, along its centerline.
        ring_spacing_mm, ring_segments: ring spacing along the tubes and vertices per ring (default: 8-12
            by vessel); coarser values give coarser meshes (14 mm and 7: ~1,200 triangles, ~11 mm edges).
        open_ends: names of the ends left open (default all of ``_OPENINGS``; with ``arch_only``, the
            descending aorta ``"descending_aorta"``); the others keep their flat caps (closed ends).
        arch_only: only the thoracic aorta from 200 mm above the bifurcation (the descending aorta, its
            lower end an opening named ``"descending_aorta"``) over the arch, with the supra-aortic branches.
        return_info: also return a dict of landmarks (mm): ``iliac_center``, ``iliac_normal`` (into the
            lumen), ``iliac_radius``, ``carotid_target``, ``route_length`` (centerline length from the iliac
            opening to the target), ``route`` ((M,3) centerline route), ``openings`` (name -> center,
            radius, normal into the lumen), ``centerlines`` (name -> (K,3) points).

    Returns:
        ``(vertices_mm (V,3) float64, faces (F,3) int64)``, or ``(vertices_mm, faces, info)`` with ``return_info``.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"make_aortic_arch: seed={seed!r}, must be a non-negative integer")
    if not 10.0 <= float(target_back_mm) <= 80.0:
        raise ValueError(f"make_aortic_arch: target_back_mm={target_back_mm!r}, must be in [10, 80] mm")
    lines = _centerlines(int(seed))
    bif = lines["aorta"]
    aorta_start = 0
    if arch_only:  # the thoracic aorta only: from 200 mm up (its arc length) over the arch
        aorta_start = int(np.searchsorted(_arc(bif["points"]), 200.0))
        for name in ("right_iliac", "left_iliac"):
            del lines[name]
    parts, openings, ends = [], {}, {}
    for name, line in lines.items():
        pl, rl = line["points"], line["radii"]
        if name == "aorta" and aorta_start:
            pl, rl = pl[aorta_start:], rl[aorta_start:]
        pts, s = sweep.resample_polyline(pl, float(ring_spacing_mm))
        radii = np.interp(s, _arc(pl), rl)
        v, f, _ = sweep.tube_mesh(pts, radii, segments=int(ring_segments or line["segments"]))
        parts.append(sweep.to_manifold(v, f))
        at_start = name.endswith("iliac")  # the iliacs open at their start, the rest at their far end
        k, nb = (0, 1) if at_start else (-1, -2)
        normal = (pts[nb] - pts[k]) / np.linalg.norm(pts[nb] - pts[k])
        ends[name] = {"center": pts[k], "radius": float(radii[k]), "normal": normal}
        if name == "aorta" and arch_only:
            ends["descending_aorta"] = {"center": pts[0], "radius": float(radii[0]),
                                        "normal": (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])}
    if open_ends is None:
        open_ends = ["descending_aorta"] if arch_only else _OPENINGS
    unknown = sorted(set(open_ends) - set(ends))
    if unknown:
        raise ValueError(f"make_aortic_arch: open_ends={list(open_ends)!r}: {unknown} are not ends of this arch "
                         f"(ends: {sorted(ends)})")
    openings = {k: ends[k] for k in open_ends}
    if not arch_only:
        parts.append(sweep.sphere_manifold(bif["points"][0], _BIFURCATION_BULGE * bif["radii"][0], segments=16))
    vertices, faces = sweep.manifold_arrays(sweep.union(parts))
    cap = np.zeros(len(faces), bool)
    for o in openings.values():
        cap |= sweep.planar_cap_mask(vertices, faces, o["center"], o["normal"], o["radius"], tolerance=1e-6)
    faces = faces[~cap][:, ::-1]  # open every end, then wind the normals into the lumen (the users' wrong way)
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    vertices, faces = vertices[used], remap[faces]
    if path is not None:
        import trimesh

        mesh = trimesh.Trimesh(vertices, faces, process=False)
        Path(path).write_bytes(trimesh.exchange.stl.export_stl(mesh))
    if not return_info:
        return vertices, faces
    info = {"units": "mm", "openings": openings, "ends": ends,
            "centerlines": {k: v["points"] for k, v in lines.items()},
            "targets": {name: _target(lines[name]["points"], float(target_back_mm))
                        for name in ("brachiocephalic_rcca", "left_common_carotid", "left_subclavian")}}
    if not arch_only:
        route, target = _route(lines, float(target_back_mm))
        info.update({"iliac_center": ends["right_iliac"]["center"], "iliac_normal": ends["right_iliac"]["normal"],
                     "iliac_radius": ends["right_iliac"]["radius"], "carotid_target": target,
                     "route_length": float(_arc(route)[-1]), "route": route})
    return vertices, faces, info


def _target(points: np.ndarray, back_mm: float) -> np.ndarray:
    """The centerline point ``back_mm`` before the far end of a vessel [mm]."""
    s = _arc(points)
    return points[int(np.searchsorted(s, s[-1] - back_mm))]


def arch_info_json(info: dict) -> str:
    """The landmarks of ``make_aortic_arch(..., return_info=True)`` as JSON (lists in mm)."""
    conv = lambda a: np.asarray(a).tolist() if isinstance(a, np.ndarray) else a  # noqa: E731
    out = {k: conv(v) for k, v in info.items() if k not in ("openings", "ends", "centerlines", "route", "targets")}
    out["openings"] = {k: {kk: conv(vv) for kk, vv in o.items()} for k, o in info["openings"].items()}
    return json.dumps(out, indent=1)

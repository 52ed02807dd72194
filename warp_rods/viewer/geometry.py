"""Geometry for drawing (NumPy only): capped tubes along a centerline, the per-node section axes
and half extents of a model's rods and their split into magnetised / passive runs, and the
initial camera pose that frames a vessel."""

from __future__ import annotations

import math

import numpy as np


def tube_faces(rings: int, sides: int) -> np.ndarray:
    """Faces (F, 3) int32 of a tube of ``rings`` rings of ``sides`` vertices (ring-major), plus two
    cap centres at indices ``rings·sides`` (start) and ``rings·sides + 1`` (end); outward normals."""
    i = np.arange(rings - 1)[:, None]
    j = np.arange(sides)[None, :]
    a = i * sides + j
    b = i * sides + (j + 1) % sides
    side = np.stack([np.stack([a, b, b + sides], -1), np.stack([a, b + sides, a + sides], -1)], axis=2)
    jj = np.arange(sides)
    start, end = rings * sides, rings * sides + 1
    cap0 = np.column_stack([np.full(sides, start), (jj + 1) % sides, jj])
    cap1 = np.column_stack([np.full(sides, end), (rings - 1) * sides + jj, (rings - 1) * sides + (jj + 1) % sides])
    return np.concatenate([side.reshape(-1, 3), cap0, cap1]).astype(np.int32)


def section_offsets(sides: int, box: bool) -> tuple[np.ndarray, np.ndarray]:
    if box:
        ang = np.array([0.25, 0.75, 1.25, 1.75]) * np.pi
        return np.sign(np.cos(ang)), np.sign(np.sin(ang))
    ang = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    return np.cos(ang), np.sin(ang)


def tube_vertices(points, d1, d2, half_d1, half_d2, cu: np.ndarray, sv: np.ndarray) -> np.ndarray:
    """Ring vertices (M·K + 2, 3) of a tube (see :func:`tube_faces`): ring i is
    ``points[i] + cu·half_d1[i]·d1[i] + sv·half_d2[i]·d2[i]``; half extents scalars or (M,)."""
    pts = np.asarray(points, float)
    a = np.broadcast_to(np.asarray(half_d1, float), (len(pts),))[:, None, None]
    b = np.broadcast_to(np.asarray(half_d2, float), (len(pts),))[:, None, None]
    ring = pts[:, None, :] + a * cu[None, :, None] * d1[:, None, :] + b * sv[None, :, None] * d2[:, None, :]
    return np.concatenate([ring.reshape(-1, 3), pts[:1], pts[-1:]])


def tube_mesh(points: np.ndarray, d1: np.ndarray, d2: np.ndarray, half_d1, half_d2,
              sides: int = 12, box: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a tube along ``points`` (M, 3) with cross-section axes ``d1``, ``d2``
    (M, 3, unit) and half-extents along them (scalars or (M,)): an ellipse of ``sides`` vertices,
    or a rectangle (``box``: 4 corners). Returns (vertices (M·K + 2, 3), faces (F, 3) int32), ends capped."""
    cu, sv = section_offsets(sides, box)
    verts = tube_vertices(points, d1, d2, half_d1, half_d2, cu, sv)
    return verts, tube_faces(len(points), len(cu))


def node_frames(model, state, rod: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centerline (N+1, 3) and per-node section axes for drawing: the material directors (edge
    frames averaged at interior nodes, the end edges' at the ends) made perpendicular to the
    centerline's node tangent, so that tube rings stay square to the drawn centerline."""
    from ..analysis.measures import centerline, material_frames

    x = centerline(model, state, rod)
    d1, _, _ = material_frames(model, state, rod)
    n1 = np.concatenate([d1[:1], 0.5 * (d1[:-1] + d1[1:]), d1[-1:]])
    t = np.gradient(x, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    n1 -= t * np.einsum("ij,ij->i", n1, t)[:, None]
    n1 /= np.linalg.norm(n1, axis=1)[:, None]
    return x, n1, np.cross(t, n1)


def rod_geometry(model, rod: int, sides: int) -> dict:
    """Per-node half extents [m] of ``rod``'s section along d1, d2 (from public stiffness arrays:
    I/A = E·I/(E·A), so a circle's r² = 4·I/A, a rectangle's thickness² = 12·I2/A along d1 and
    width² = 12·I1/A along d2) and its colour groups: runs of magnetised / passive edges, each a
    tube over nodes [i, j), with the faces of the group's concatenated tubes."""
    nodes, edges = model.rod_slice(rod), model.edge_slice(rod)
    n = edges.stop - edges.start
    ea = model.stretch_stiffness.numpy()[edges]
    ei = model.bend_twist_stiffness.numpy()[nodes][:, :2].copy()  # unset (zero) at free ends
    ei[0], ei[-1] = (ei[1], ei[-2]) if n >= 2 else (ei[0], ei[0])
    ea_node = np.concatenate([ea[:1], 0.5 * (ea[:-1] + ea[1:]), ea[-1:]])
    radius = model.edge_radius.numpy()[edges]
    r_node = np.concatenate([radius[:1], 0.5 * (radius[:-1] + radius[1:]), radius[-1:]])
    box = n >= 2 and not np.allclose(ei[:, 0], ei[:, 1], rtol=1e-9, atol=0.0)
    if box:
        a, b = 0.5 * np.sqrt(12.0 * ei[:, 1] / ea_node), 0.5 * np.sqrt(12.0 * ei[:, 0] / ea_node)
    else:
        a = b = r_node
    magnetic = np.linalg.norm(model.magnetization.numpy()[edges], axis=1) > 0.0
    cu, sv = section_offsets(4, True)
    groups: dict = {}
    start = 0
    for e in range(1, n + 1):
        if e == n or magnetic[e] != magnetic[start]:
            groups.setdefault("magnetic" if magnetic[start] else "passive", []).append((start, e + 1))
            start = e
    k = 4 if box else sides
    out = {}
    for kind, ranges in groups.items():
        offsets = np.cumsum([0] + [(j - i) * k + 2 for i, j in ranges])
        faces = np.concatenate([tube_faces(j - i, k) + o for (i, j), o in zip(ranges, offsets)])
        out[kind] = (ranges, faces.astype(np.uint32))
    return {"a": a, "b": b, "box": box, "cu": cu, "sv": sv, "groups": out}



def magnet_halves(half, box: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A cylinder (or, ``box``, a cuboid) of half sizes ``half`` (3,) along local x, y, z, as its
    north (z > 0) and south halves: {"north" | "south": (vertices, faces)} in its local frame."""
    cu, sv = section_offsets(32, box)
    d1, d2 = np.tile([1.0, 0.0, 0.0], (2, 1)), np.tile([0.0, 1.0, 0.0], (2, 1))
    out = {}
    for name, z0, z1 in (("north", 0.0, half[2]), ("south", -half[2], 0.0)):
        pts = np.array([[0.0, 0.0, z0], [0.0, 0.0, z1]])
        out[name] = (tube_vertices(pts, d1, d2, half[0], half[1], cu, sv), tube_faces(2, len(cu)))
    return out


def camera_pose(shape, fit, center, fov: float, aspect: float = 1.5, usable: float = 0.75):
    """Camera (look-at point, unit offset direction ``view``, distance d) showing the points ``fit``
    (M, 3) with an 8 % margin in the left ``usable`` fraction of an ``aspect`` (width/height) view
    of vertical field of view ``fov`` [rad], z up. The view looks across the smallest principal
    axis of ``shape`` (face-on to a vessel), tilted down a little (or across its second axis when
    it lies flat); without ``shape``, from front-right-above. Every point satisfies
    |lateral offset| <= tan(half fov)·depth."""
    view = np.array([0.35, -1.0, 0.7])
    if shape is not None and len(shape) >= 3:
        _, _, vt = np.linalg.svd(shape - shape.mean(0), full_matrices=False)
        normal = vt[2] * (1.0 if vt[2] @ [0.0, -0.3, 1.0] >= 0 else -1.0)  # face-on, from above / the front
        if abs(normal[2]) > 0.8:  # lying flat: tilt across the second axis, the main one stays horizontal
            tilt = -vt[1] * (1.0 if vt[1][1] >= 0 else -1.0)
        else:  # standing: look a little down on it
            tilt = np.array([0.0, 0.0, 1.0])
        view = normal + 0.35 * tilt
    view = view / np.linalg.norm(view)
    right = np.cross(-view, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-6 else np.array([1.0, 0.0, 0.0])
    up = np.cross(right, -view)
    tan_v = math.tan(0.5 * fov)
    tan_h = tan_v * aspect
    q = np.asarray(fit, float) - center
    xr, yu, zt = q @ right, q @ up, q @ view
    cx, cy = 0.5 * (xr.max() + xr.min()), 0.5 * (yu.max() + yu.min())
    d = 1.08 * float(np.max(np.maximum(zt + np.abs(xr - cx) / (usable * tan_h), zt + np.abs(yu - cy) / tan_v)))
    look = center + cx * right + cy * up + (1.0 - usable) * d * tan_h * right  # centred in the usable part
    return look, view, d


def nice_step(x: float) -> float:
    """1, 2 or 5 × 10^k nearest below ``x``."""
    e = 10.0 ** math.floor(math.log10(x))
    return max(m * e for m in (1.0, 2.0, 5.0) if m * e <= x * (1 + 1e-12))


def quaternion_wxyz(r: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation matrix (scipy's robust conversion, 180° rotations included)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(r, float)).as_quat()
    return float(w), float(x), float(y), float(z)


__all__ = ["camera_pose", "magnet_halves", "nice_step", "node_frames", "quaternion_wxyz", "rod_geometry", "section_offsets", "tube_faces", "tube_mesh", "tube_vertices"]

"""A small navigation scene for the viewer tests (NumPy only): a bent tube of a vessel, a rod with a
magnetised tip along its centerline, and the initial camera's projection to pixels."""

from __future__ import annotations

import numpy as np

from warp_rods import RodBuilder
from warp_rods.rod.sections import CircularSection
from warp_rods.viewer import tube_mesh

LUMEN_RADIUS = 3e-3  # m
ROD_RADIUS = 0.3e-3  # m


def bent_centerline(bend_radius=30e-3, straight=30e-3, ds=1e-3) -> np.ndarray:
    """Straight along +x, a quarter turn of ``bend_radius`` to +y, straight again [m]."""
    s1 = np.arange(0.0, straight, ds)
    a = np.arange(0.0, 0.5 * np.pi, ds / bend_radius)
    s3 = np.arange(0.0, straight + 0.5 * ds, ds)
    z1, za, z3 = np.zeros_like(s1), np.zeros_like(a), np.zeros_like(s3)
    return np.concatenate([np.column_stack([s1 - straight, z1 - bend_radius, z1]),
                           np.column_stack([bend_radius * np.sin(a), -bend_radius * np.cos(a), za]),
                           np.column_stack([z3 + bend_radius, s3, z3])])


def bent_tube(center: np.ndarray, radius: float, sides: int = 24):
    """Vessel surface around ``center``: (vertices, faces, cap flags) — the two end caps flagged."""
    t = np.gradient(center, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    n1 = np.tile([0.0, 0.0, 1.0], (len(center), 1))
    v, f = tube_mesh(center, n1, np.cross(t, n1), radius, radius, sides=sides)
    caps = np.zeros(len(f), bool)
    caps[-2 * sides:] = True  # tube_faces puts the 2·sides cap triangles last
    return v, f, caps


def along(center: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s`` [m] along the polyline ``center``."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(center, axis=0), axis=1))])
    return np.column_stack([np.interp(s, arc, center[:, k]) for k in range(3)])


def rod_model(center, length=50e-3, segments=50, magnetic_edges=8):
    pos = along(center, np.linspace(0.0, length, segments + 1))
    length = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
    mag = np.zeros((segments, 3))
    mag[-magnetic_edges:] = (0.0, 0.0, 100e3)
    t = (pos[1] - pos[0]) / np.linalg.norm(pos[1] - pos[0])
    d1 = np.cross(t, [0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.cross(t, [1.0, 0.0, 0.0])
    d1 /= np.linalg.norm(d1)
    builder = RodBuilder()
    builder.add_rod(length=length, segments=segments, section=CircularSection(ROD_RADIUS), youngs_modulus=1e6,
                    magnetization=mag, rest_positions=pos, base_frame=np.column_stack([d1, np.cross(t, d1), t]))
    return builder.finalize(), pos


def place_rod(model, state, pos) -> None:
    """What a scene's solver would do: write node positions and consistent edge frames (the test
    plays the scene; the viewer only reads the state)."""
    t = np.diff(pos, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    d1 = np.tile([0.0, 0.0, 1.0], (len(t), 1))
    d1 -= t * np.einsum("ij,ij->i", d1, t)[:, None]
    d1 /= np.linalg.norm(d1, axis=1)[:, None]
    state.x.assign(pos)
    state.tangent.assign(t)
    state.ref_d1.assign(d1)
    state.theta.zero_()


def project(viewer, points_m: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (M, 2) of world points [m] under the viewer's initial camera (perspective,
    vertical field of view, z up), and pixels per display unit at each point's depth."""
    cam = viewer.server.initial_camera
    pos, look = np.asarray(cam.position, float), np.asarray(cam.look_at, float)
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    d = np.asarray(points_m, float) * viewer.scale - pos
    depth = d @ fwd
    focal = 0.5 * height / np.tan(0.5 * cam.fov)
    px = 0.5 * width + focal * (d @ right) / depth
    py = 0.5 * height - focal * (d @ up) / depth
    return np.column_stack([px, py]), focal / depth

"""Closed, outward-oriented test lumens (metres) for the contact tests and bench, and a minimal
adapter with the attributes of :class:`warp_rods.vessels.Lumen` that the contact term uses."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_rods._types import vec3


class MeshLumen:
    """Minimal stand-in for ``warp_rods.vessels.Lumen`` (vertices [m], faces with normals out of the
    lumen, cap_faces flags) with ``warp_mesh(device)`` and ``warp_arrays(device)``."""

    def __init__(self, vertices, faces, cap_faces=None, name="test"):
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int32)
        self.cap_faces = np.zeros(len(self.faces), bool) if cap_faces is None else np.asarray(cap_faces, bool)
        self.name = name
        self._cache = {}

    def _arrays(self, device):
        key = str(wp.get_device(device))
        if key not in self._cache:
            p32 = wp.array(self.vertices.astype(np.float32), dtype=wp.vec3, device=device)
            idx = wp.array(self.faces.reshape(-1), dtype=wp.int32, device=device)
            self._cache[key] = (wp.Mesh(points=p32, indices=idx, support_winding_number=True),
                                wp.array(self.vertices, dtype=vec3, device=device), idx,
                                wp.array(self.cap_faces.astype(np.int32), dtype=wp.int32, device=device))
        return self._cache[key]

    def warp_mesh(self, device="cpu"):
        return self._arrays(device)[0]

    def warp_arrays(self, device="cpu"):
        return self._arrays(device)[1:]

    @property
    def bounds(self):
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def volume(self) -> float:
        v = self.vertices[self.faces]
        return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def tube(radius, x0, x1, *, sections=32, rings=40, caps_are_openings=True) -> MeshLumen:
    """Straight closed tube of ``radius`` along x from x0 to x1 [m]; the end discs are cap faces
    (openings) unless ``caps_are_openings`` is False (then they are walls)."""
    ang = 2 * np.pi * np.arange(sections) / sections
    xs = np.linspace(x0, x1, rings + 1)
    ring = np.stack([np.zeros(sections), radius * np.cos(ang), radius * np.sin(ang)], axis=1)
    verts = [ring + [x, 0.0, 0.0] for x in xs]
    v = np.concatenate(verts + [np.array([[x0, 0, 0], [x1, 0, 0]])])
    c0, c1 = len(v) - 2, len(v) - 1
    faces, cap = [], []
    for i in range(rings):
        for j in range(sections):
            a, b = i * sections + j, i * sections + (j + 1) % sections
            c, d = a + sections, b + sections
            faces += [[a, b, d], [a, d, c]]
            cap += [False, False]
    last = rings * sections
    for j in range(sections):
        jn = (j + 1) % sections
        faces.append([c0, jn, j])
        faces.append([c1, last + j, last + jn])
        cap += [caps_are_openings] * 2
    lumen = MeshLumen(v, np.array(faces), np.array(cap))
    return _outward(lumen)


def box(lo, hi, *, holes=()) -> MeshLumen:
    """Closed box lumen from corner ``lo`` to ``hi`` [m]; each entry of ``holes`` (lo, hi) is a
    closed box obstacle inside it (its faces point into the obstacle, out of the lumen)."""
    import trimesh

    parts_v, parts_f, off = [], [], 0
    for k, (a, b) in enumerate([(lo, hi), *holes]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        m = trimesh.creation.box(extents=b - a)
        m.apply_translation(0.5 * (a + b))
        f = m.faces if k == 0 else m.faces[:, ::-1]
        parts_v.append(m.vertices)
        parts_f.append(f + off)
        off += len(m.vertices)
    return MeshLumen(np.concatenate(parts_v), np.concatenate(parts_f))  # oriented per part above


def _outward(lumen: MeshLumen) -> MeshLumen:
    if lumen.volume() < 0.0:
        lumen.faces = lumen.faces[:, ::-1].copy()
    return lumen


def floor(x0, x1, y0, y1, nx, ny, z=0.0) -> MeshLumen:
    """An open flat floor z = ``z`` over [x0, x1] × [y0, y1] [m] in nx × ny cells, each split into
    two triangles along alternating diagonals (interior vertex valences 4 and 8), normals −z: the
    lumen is the half-space above it (no caps; its rim is an open boundary)."""
    xs, ys = np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
    faces = []
    for i in range(nx):
        for j in range(ny):
            a, b = i * (ny + 1) + j, i * (ny + 1) + j + 1
            c, d = a + ny + 1, b + ny + 1
            if (i + j) % 2 == 0:
                faces += [[a, d, c], [a, b, d]]  # diagonal a–d, clockwise seen from above: normal −z
            else:
                faces += [[a, b, c], [b, d, c]]  # diagonal b–c
    return MeshLumen(v, np.array(faces))

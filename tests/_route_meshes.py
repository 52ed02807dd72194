"""Test lumens for the route planner: swept tubes (straight, bent, stenosed) and a Y bifurcation."""

import numpy as np

from warp_rods.vessels import Lumen


def _frame(t):
    a = np.array([1.0, 0.0, 0.0]) if abs(t[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(t, a)
    u /= np.linalg.norm(u)
    return u, np.cross(t, u)


def swept_tube(centerline, radius, sections=48):
    """Closed tube around ``centerline`` (K, 3) [m], radius scalar or (K,) [m]; fan caps at both ends.

    Returns (vertices, faces, cap_faces) with outward normals.
    """
    c = np.asarray(centerline, float)
    r = np.broadcast_to(np.asarray(radius, float), (len(c),))
    t = np.gradient(c, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    u, _ = _frame(t[0])
    rings = []
    phi = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    for i in range(len(c)):  # parallel transport of u
        u = u - (u @ t[i]) * t[i]
        u /= np.linalg.norm(u)
        v = np.cross(t[i], u)
        rings.append(c[i] + r[i] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v))
    verts = np.concatenate(rings + [c[:1], c[-1:]])
    faces = []
    for i in range(len(c) - 1):
        for j in range(sections):
            a, b = i * sections + j, i * sections + (j + 1) % sections
            faces += [(a, b, b + sections), (a, b + sections, a + sections)]
    n_wall = len(faces)
    s0, s1 = len(verts) - 2, len(verts) - 1
    last = (len(c) - 1) * sections
    for j in range(sections):
        faces.append((s0, (j + 1) % sections, j))
        faces.append((s1, last + j, last + (j + 1) % sections))
    faces = np.array(faces, np.int64)
    cap = np.arange(len(faces)) >= n_wall
    a, b, cc = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, cc)).sum() < 0:
        faces = faces[:, ::-1]
    return verts, faces.astype(np.int32), cap


def y_bifurcation(radius=0.002, stem=0.03, branch=0.03, angle_deg=35.0, sections=48):
    """Y: a stem along +x from the origin, two branches at +-angle in the xy-plane (manifold3d union).

    Returns (vertices, faces, branch_tips): tips (2, 3) [m] are points on the branch axes near their ends
    (index 0: +y branch, 1: -y branch). No caps are flagged (a closed surface).
    """
    import manifold3d as m3

    def tube(p0, p1):
        v, f, _ = swept_tube(np.linspace(p0, p1, 12), radius, sections)
        return m3.Manifold(m3.Mesh(vert_properties=v.astype(np.float32), tri_verts=f.astype(np.uint32)))

    fork = np.array([stem, 0.0, 0.0])
    a = np.deg2rad(angle_deg)
    dirs = [np.array([np.cos(a), np.sin(a), 0.0]), np.array([np.cos(a), -np.sin(a), 0.0])]
    parts = [tube(np.zeros(3), fork + 0.5 * radius * np.array([1.0, 0, 0]))]
    parts += [tube(fork - 0.5 * radius * d, fork + branch * d) for d in dirs]
    u = parts[0] + parts[1] + parts[2]
    mesh = u.to_mesh()
    tips = np.array([fork + (branch - 2 * radius) * d for d in dirs])
    return np.asarray(mesh.vert_properties[:, :3], float), np.asarray(mesh.tri_verts, np.int32), tips


def make_lumen(vertices, faces, cap_faces=None):
    """A ``Lumen`` from arrays in metres (the loader's repair applies)."""
    return Lumen.from_arrays(vertices, faces, units="m", cap_faces=cap_faces)


def side_branch(radius=0.002, stem=0.025, pouch=0.0025, branch=0.025, angle_deg=90.0, sections=32):
    """A stem along +x from the origin to ``stem``, continuing straight as a blind pouch ``pouch``
    long beyond the fork (a dead end in line with the stem), and a side branch of ``branch`` at
    ``angle_deg`` from +x toward +y (manifold3d union; closed surface, no caps flagged).

    Returns (vertices, faces, branch_tip): the tip (3,) [m] is on the branch axis 2 radii before its end.
    """
    import manifold3d as m3

    def tube(p0, p1):
        v, f, _ = swept_tube(np.linspace(p0, p1, 8), radius, sections)
        return m3.Manifold(m3.Mesh(vert_properties=v.astype(np.float32), tri_verts=f.astype(np.uint32)))

    fork = np.array([stem, 0.0, 0.0])
    a = np.deg2rad(angle_deg)
    d = np.array([np.cos(a), np.sin(a), 0.0])
    u = tube(np.zeros(3), fork + np.array([pouch, 0.0, 0.0])) + tube(fork - 0.5 * radius * d, fork + branch * d)
    mesh = u.to_mesh()
    return (np.asarray(mesh.vert_properties[:, :3], float), np.asarray(mesh.tri_verts, np.int32),
            fork + (branch - 2 * radius) * d)

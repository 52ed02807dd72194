"""A vessel lumen: a closed, outward-oriented triangle surface, loaded from a user's STL/OBJ/PLY or built
from arrays, with its openings (inlets/outlets, capped) and Warp point queries.

Units: metres inside the API; a file's units are stated by the caller (``units="mm"``, ``"cm"`` or ``"m"``).
Orientation: face normals point OUT of the lumen (into the wall); an opening's normal points INTO it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import warp as wp

from .._types import vec3
from ._query import lumen_query_kernel, wall_mesh
from .repair import PLANARITY_TOL, UNITS, Opening, repair, signed_volume

#: File formats the loader reads: trimesh for the first three, meshio for the VTK family.
FORMATS = (".stl", ".obj", ".ply", ".vtp", ".vtk", ".vtu")

#: Plausible lumen diameters [m] (a cerebral perforator to an aortic aneurysm), for the scale check.
DIAMETER_RANGE = (0.3e-3, 40e-3)


@dataclass
class LumenQuery:
    """Result of :meth:`Lumen.query` for M points (numpy arrays).

    ``clearance`` (M,) [m]: signed distance to the nearest WALL face (caps excluded), > 0 inside the
    lumen; ``inside`` (M,) bool (side from the capped surface); ``closest`` (M,3) [m]:
    closest wall point; ``normal`` (M,3): unit outward wall normal at the closest point (the direction of
    −∇clearance: from the point to the wall when inside; the face normal on the wall itself);
    ``face`` (M,): index of the closest wall face in ``Lumen.faces``.
    """

    clearance: np.ndarray
    inside: np.ndarray
    closest: np.ndarray
    normal: np.ndarray
    face: np.ndarray


def _units_scale(units) -> float:
    if units is None:
        raise ValueError("units is required: 'mm', 'cm' or 'm' (the units of the mesh coordinates)")
    if units not in UNITS:
        raise ValueError(f"units must be 'mm', 'cm' or 'm' (the units of the mesh coordinates), got {units!r}")
    return UNITS[units]


class Lumen:
    """A closed, consistently outward-oriented triangle surface bounding a vessel lumen.

    Attributes: ``vertices`` (V,3) float64 [m]; ``faces`` (F,3) int32 (normals out of the lumen);
    ``cap_faces`` (F,) bool (triangles closing an opening: not walls); ``openings`` (list of
    :class:`Opening`); ``normals_flipped`` (the input's triangles mostly faced into the lumen);
    ``name``.

    Build with :meth:`from_arrays` or :func:`load_lumen`, which repair and check the surface.
    """

    def __init__(self, vertices, faces, cap_faces, openings, normals_flipped=False, name="lumen", units="m"):
        self.units = str(units)  # the units the mesh came in: how messages and listings write places
        self.cut = None  # a cut.Cut once cut_open made the inlet
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int32)
        self.cap_faces = np.ascontiguousarray(cap_faces, dtype=bool)
        self.openings = list(openings)
        self.normals_flipped = bool(normals_flipped)
        self.name = str(name)
        self._warp = {}

    # ------------------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(cls, vertices, faces, *, units="m", name="lumen", cap_faces=None,
                    planarity_tol=PLANARITY_TOL, check_scale=False) -> "Lumen":
        """A lumen from a vertex array (V,3) in ``units`` and a face array (F,3), repaired like the loader:
        duplicate vertices merged, faces oriented consistently and outward, each planar boundary loop
        capped (flagged in ``cap_faces``). ``cap_faces`` (F,) marks triangles of an already closed
        mesh that close an opening (each connected patch becomes an :class:`Opening`).
        ``check_scale`` applies the loader's plausible-diameter check (off by default: test geometry
        of any size is allowed here)."""
        scale = _units_scale(units)
        try:
            v = np.asarray(vertices, dtype=np.float64) * scale
        except (TypeError, ValueError):
            raise ValueError(f"mesh {name!r}: vertices must be an (V, 3) array of numbers") from None
        r = repair(v, faces, source=f"mesh {name!r}", cap_faces=cap_faces, planarity_tol=planarity_tol, units=units)
        lumen = cls(r.vertices, r.faces, r.cap_faces, r.openings, r.normals_flipped, name, units)
        if check_scale:
            lumen._check_scale(f"mesh {name!r}", units)
        return lumen

    def _check_scale(self, source: str, units: str) -> None:
        d = self.diameter_estimate
        lo, hi = DIAMETER_RANGE
        if lo <= d <= hi:
            return
        s = UNITS[units]
        hint = ""
        fits = [u for u, su in UNITS.items() if u != units and lo <= d / s * su <= hi]
        if fits:  # the file's numbers read in another unit give a vessel-sized lumen (nearest to ~4 mm)
            best = min(fits, key=lambda u: abs(math.log(d / s * UNITS[u] / 4e-3)))
            hint = f": looks like {best} read as {units}: pass units={best!r}"
        raise ValueError(f"{source}: implausible scale for units={units!r}: lumen diameter estimate "
                         f"{d / s:.4g} {units} ({d * 1e3:.4g} mm) is outside {lo * 1e3:g}–{hi * 1e3:g} mm{hint}")

    # ------------------------------------------------------------------------------ geometry
    @property
    def bounds(self) -> np.ndarray:
        """(2,3) [m]: min and max corner of the vertices."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    @property
    def volume(self) -> float:
        """Enclosed volume [m³] (caps included)."""
        return signed_volume(self.vertices, self.faces)

    @property
    def wall_area(self) -> float:
        """Area of the wall faces (caps excluded) [m²]."""
        f = self.faces[~self.cap_faces]
        v = self.vertices
        return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())

    @property
    def diameter_estimate(self) -> float:
        """Lumen diameter estimate [m]: the hydraulic diameter 4·V/A_wall (V enclosed volume, A_wall the
        wall area without caps). Exact for a capped straight cylinder (2r), 4/3·r for a sphere; used for
        the scale check, where a factor of 1000 is what matters."""
        a = self.wall_area
        return 4.0 * self.volume / a if a > 0 else 0.0

    # ------------------------------------------------------------------------------ Warp
    def _warp_cache(self, device):
        dev = wp.get_device(device)
        key = str(dev)
        if key not in self._warp:
            pts32 = wp.array(self.vertices.astype(np.float32), dtype=wp.vec3, device=dev)
            idx = wp.array(self.faces.reshape(-1), dtype=wp.int32, device=dev)
            full = wp.Mesh(points=pts32, indices=idx, support_winding_number=True)
            wall_ids = np.flatnonzero(~self.cap_faces).astype(np.int32)
            if len(wall_ids) == len(self.faces):
                wall = full
            else:
                wall_idx = wp.array(self.faces[wall_ids].reshape(-1), dtype=wp.int32, device=dev)
                wall = wp.Mesh(points=pts32, indices=wall_idx)
            # float64 clearance structures (adjacency, pseudo-normals) of the wall and of the capped surface
            wall_s, wall_bvh, _ = wall_mesh(self.vertices, self.faces[wall_ids], dev)
            full_s, full_bvh, _ = (wall_s, wall_bvh, None) if wall is full else wall_mesh(self.vertices, self.faces, dev)
            self._warp[key] = {
                "wall_query": wall_s,
                "full_query": full_s,
                "_bvh": (wall_bvh, full_bvh),
                "full": full,
                "wall": wall,
                "wall_ids": wp.array(wall_ids, dtype=wp.int32, device=dev),
                "points": wp.array(self.vertices, dtype=vec3, device=dev),
                "faces": idx,
                "is_cap": wp.array(self.cap_faces.astype(np.int32), dtype=wp.int32, device=dev),
            }
        return self._warp[key]

    def warp_mesh(self, device="cpu") -> wp.Mesh:
        """The capped surface as a ``wp.Mesh`` (float32 points, BVH, winding-number support), cached per device."""
        return self._warp_cache(device)["full"]

    def warp_wall_mesh(self, device="cpu") -> tuple[wp.Mesh, wp.array]:
        """The wall faces only as a ``wp.Mesh`` and the map (int32) from its face index to ``faces``."""
        c = self._warp_cache(device)
        return c["wall"], c["wall_ids"]

    def warp_arrays(self, device="cpu"):
        """(points vec3d (V,) [m], faces int32 (F*3,), is_cap int32 (F,)) on ``device``, cached, for float64
        re-evaluation of what the float32 BVH finds (face indices are those of :meth:`warp_mesh`)."""
        c = self._warp_cache(device)
        return c["points"], c["faces"], c["is_cap"]

    def query(self, points, device="cpu") -> LumenQuery:
        """Signed wall clearance, side, closest wall point, outward normal and face for points (M,3) [m]."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim == 1:
            p = p[None]
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must be an (M, 3) array [m], got shape {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError("points must be finite (NaN or infinite coordinates given)")
        m = len(p)
        c = self._warp_cache(device)
        dev = wp.get_device(device)
        pts = wp.array(p, dtype=vec3, device=dev)
        clearance = wp.empty(m, dtype=wp.float64, device=dev)
        inside = wp.empty(m, dtype=wp.int32, device=dev)
        closest = wp.empty(m, dtype=vec3, device=dev)
        normal = wp.empty(m, dtype=vec3, device=dev)
        face = wp.empty(m, dtype=wp.int32, device=dev)
        if m:
            wp.launch(lumen_query_kernel, dim=m, device=dev,
                      inputs=[c["full_query"], c["wall_query"], c["wall_ids"], pts],
                      outputs=[clearance, inside, closest, normal, face])
        return LumenQuery(clearance=clearance.numpy(), inside=inside.numpy().astype(bool), closest=closest.numpy(),
                          normal=normal.numpy(), face=face.numpy())

    # ------------------------------------------------------------------------------ editing
    def extend_opening(self, index: int, length: float, *, rings: int | None = None) -> "Lumen":
        """A new Lumen with a straight prism tube (the opening's loop swept along −normal, i.e. outward)
        of ``length`` [m] attached at opening ``index``, its far end capped: an introducer sheath.
        ``rings``: number of segments along the tube (default: length / mean loop edge, at least 1).
        The extended opening keeps its index; its center moves to the far end."""
        if not isinstance(index, (int, np.integer)) or not 0 <= index < len(self.openings):
            raise ValueError(f"index must be an opening index in 0..{len(self.openings) - 1}, got {index!r}")
        if not (isinstance(length, (int, float, np.floating)) and math.isfinite(length) and length > 0):
            raise ValueError(f"length must be a finite length > 0 [m], got {length!r}")
        op = self.openings[index]
        loop = np.asarray(op.loop)
        x = self.vertices[loop]
        edge = float(np.linalg.norm(np.roll(x, -1, axis=0) - x, axis=1).mean())
        if rings is None:
            rings = max(1, int(math.ceil(length / edge)))
        if not isinstance(rings, (int, np.integer)) or rings < 1:
            raise ValueError(f"rings must be an integer >= 1, got {rings!r}")
        # drop this opening's cap (its faces touch the loop only through the cap centre)
        cap_of = self._cap_faces_of(op)
        keep = np.ones(len(self.faces), dtype=bool)
        keep[cap_of] = False
        faces = self.faces[keep].astype(np.int64)
        caps = self.cap_faces[keep]
        k = len(loop)
        nv = len(self.vertices)
        new_v = [self.vertices]
        rings_idx = [loop]
        for j in range(1, rings + 1):
            new_v.append(x - op.normal[None] * (length * j / rings))
            rings_idx.append(nv + (j - 1) * k + np.arange(k))
        quads = []
        for j in range(rings):
            a, b = rings_idx[j], rings_idx[j + 1]
            a1, b1 = np.roll(a, -1), np.roll(b, -1)
            quads += [np.stack([a, a1, b1], 1), np.stack([a, b1, b], 1)]
        side = np.concatenate(quads)
        v = np.concatenate(new_v)
        f = np.concatenate([faces, side])
        c = np.concatenate([caps, np.zeros(len(side), dtype=bool)])
        # the other openings keep their caps, so the far end is the only open loop: repair caps it
        r = repair(v, f, source=f"lumen {self.name!r} extended at opening {index}", cap_faces=c,
                   planarity_tol=np.inf)
        far_center = op.center - op.normal * length
        ops = []
        for i, o in enumerate(self.openings):
            if i == index:
                new = min(r.openings, key=lambda o: float(np.linalg.norm(o.center - far_center)))
                ops.append(Opening(index=i, center=new.center, radius=new.radius, normal=new.normal, loop=new.loop))
            else:
                ops.append(Opening(index=i, center=o.center.copy(), radius=o.radius, normal=o.normal.copy(),
                                   loop=self._remap_loop(o.loop, r.vertices),
                                   planar=o.planar, deviation=o.deviation))
        out = Lumen(r.vertices, r.faces, r.cap_faces, ops, self.normals_flipped, self.name, self.units)
        out.cut = self.cut
        return out

    def cut_open(self, point, direction) -> tuple["Lumen", Opening]:
        """A new Lumen cut open at ``point`` [m] (inside the lumen, near the end of a vessel) across
        ``direction`` (the insertion direction, into the lumen): the local piece of surface beyond the
        plane through the point normal to the direction is removed and the new planar loop capped as an
        opening (:mod:`warp_rods.vessels.cut`). Returns ``(lumen, new_opening)``; ``lumen.cut`` says what
        was cut. The other openings are kept (renumbered: flagged caps first)."""
        from .cut import cut_open

        src = f"lumen {self.name!r}"
        p = np.asarray(point, np.float64).reshape(-1)
        d = np.asarray(direction, np.float64).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f"point must be 3 finite coordinates [m], got {p.tolist()}")
        if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
            raise ValueError(f"direction must be a nonzero 3-vector, got {d.tolist()}")
        v, f, c, cut = cut_open(self.vertices, self.faces, self.cap_faces, p, d, source=src, units=self.units)
        r = repair(v, f, source=src + " (cut open)", cap_faces=c, planarity_tol=np.inf, units=self.units)
        lumen = Lumen(r.vertices, r.faces, r.cap_faces, r.openings, self.normals_flipped, self.name, self.units)
        new = min(lumen.openings, key=lambda o: float(np.linalg.norm(o.center - cut.point)))
        cut.center, cut.radius = new.center.copy(), new.radius
        lumen.cut = cut
        return lumen, new

    def _cap_faces_of(self, op: Opening) -> np.ndarray:
        """Indices of the cap faces closing opening ``op``: the connected cap patch touching its loop."""
        from .repair import _components

        cap_idx = np.flatnonzero(self.cap_faces)
        if len(cap_idx) == 0:
            return cap_idx
        lab = _components(len(self.vertices), self.faces[cap_idx])
        touches = np.isin(self.faces[cap_idx], np.asarray(op.loop)).any(axis=1)
        return cap_idx[np.isin(lab, np.unique(lab[touches]))]

    def _remap_loop(self, loop, new_vertices):
        """Vertex indices of ``loop`` in a repaired copy (vertices may be renumbered by the merge)."""
        key = {tuple(np.round(p, 15)): i for i, p in enumerate(new_vertices.tolist())}
        return np.array([key[tuple(np.round(p, 15))] for p in self.vertices[np.asarray(loop)].tolist()], dtype=np.int64)

    def __repr__(self) -> str:
        return (f"Lumen({self.name!r}, {len(self.vertices)} vertices, {len(self.faces)} faces "
                f"({int(self.cap_faces.sum())} cap), {len(self.openings)} openings, "
                f"diameter≈{self.diameter_estimate * 1e3:.3g} mm, normals_flipped={self.normals_flipped})")


def read_mesh(path, src: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V,3) in file units, triangles (F,3)) of a mesh file: STL/OBJ/PLY by trimesh, VTP/VTK/VTU by
    meshio (its triangle cells; quads are split in two; other cells ignored)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"{src}: unsupported format {ext!r} (STL, OBJ, PLY, VTP, VTK or VTU)")
    try:
        if ext == ".vtp":  # meshio has no PolyData reader
            from .vtp import read_vtp

            v, f = read_vtp(path)
        elif ext in (".vtk", ".vtu"):
            import meshio  # at the file edge only

            m = meshio.read(path)
            tris = [np.asarray(c.data) for c in m.cells if c.type == "triangle"]
            tris += [np.asarray(c.data)[:, idx] for c in m.cells if c.type == "quad" for idx in ([0, 1, 2], [0, 2, 3])]
            v = np.asarray(m.points, dtype=np.float64)
            f = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
        else:
            import trimesh  # at the file edge only

            mesh = trimesh.load(path, force="mesh", process=False)
            if not isinstance(mesh, trimesh.Trimesh):
                raise ValueError("not a triangle mesh")
            v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    except Exception as e:  # the readers raise many kinds on corrupt input
        raise ValueError(f"{src}: cannot be read as a triangle mesh ({type(e).__name__}: {e})") from None
    if len(f) == 0:
        raise ValueError(f"{src}: holds no triangles (corrupt or empty file)")
    if v.ndim == 2 and v.shape[1] == 2:
        v = np.concatenate([v, np.zeros((len(v), 1))], axis=1)
    return v, f


def load_lumen(path, *, units=None, planarity_tol=PLANARITY_TOL, check_scale=True, name=None) -> Lumen:
    """Load a lumen surface from STL, OBJ, PLY (trimesh) or VTP/VTK/VTU (meshio), in ``units`` ("mm", "cm"
    or "m", required).

    Accepts open meshes (each boundary loop becomes a capped :class:`Opening`; a loop off its plane by
    more than ``planarity_tol`` × radius is flagged ``planar=False``: an outlet, not an inlet), closed
    ones (no openings: cut one with :meth:`Lumen.cut_open`) and inward normals (flipped;
    ``normals_flipped`` says so). Refuses with ``ValueError`` naming the file and the place (mesh
    units): a missing or unreadable file, NaN or zero-area triangles, several disjoint bodies,
    non-manifold edges or vertices, holes that touch/cross, and an implausible scale (diameter
    estimate outside 0.3–40 mm, see :attr:`Lumen.diameter_estimate`; the message names ``units``).
    """
    scale = _units_scale(units)  # no default: None is refused with a message naming units
    path = os.fspath(path)
    src = f"lumen file {path!r}"
    if not os.path.isfile(path):
        raise ValueError(f"{src}: no such file")
    v, f = read_mesh(path, src)
    r = repair(v * scale, f, source=src, planarity_tol=planarity_tol, units=units)
    lumen = Lumen(r.vertices, r.faces, r.cap_faces, r.openings, r.normals_flipped,
                  name or os.path.splitext(os.path.basename(path))[0], units)
    if check_scale:
        lumen._check_scale(src, units)
    return lumen

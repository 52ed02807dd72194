"""Lumens as users have them: units (mm, cm, m) and formats (STL, OBJ, PLY, VTP), openings listed and
chosen by index, closed surfaces cut open at the inlet, non-planar openings as outlets, clear refusals,
and routes on the real anatomies of ``shared/anatomies`` (skipped where that folder is absent)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from warp_rods.navigation.cases import anatomies_dir, list_openings, preset_case, user_case
from warp_rods.vessels import Lumen, load_lumen, plan_route, samples
from warp_rods.vessels.repair import boundary_loops

ANATOMIES = anatomies_dir()
needs_anatomies = pytest.mark.skipif(ANATOMIES is None, reason="shared/anatomies not found")
AORTA = "abdominal_aorta_vmtk_closed.stl"
CAROTID = "carotid_bifurcation_gmsh_cm.stl"
ROD_RADIUS = 0.3e-3


def _vtp(path, v, f, mode):
    """A VTK XML PolyData file as VTK writes it: ascii, inline base64 zlib-compressed (header and data
    encoded apart), or appended raw zlib-compressed (UInt64 headers)."""
    import base64
    import zlib

    arrays = [("Points", None, np.asarray(v, "<f8").reshape(-1), "Float64", 3),
              ("Polys", "connectivity", np.asarray(f, "<i8").reshape(-1), "Int64", 1),
              ("Polys", "offsets", np.arange(3, 3 * len(f) + 1, 3, dtype="<i8"), "Int64", 1)]
    hdr = "UInt64" if mode == "appended" else "UInt32"
    ht = "<u8" if mode == "appended" else "<u4"
    body, tail, off = {"Points": [], "Polys": []}, b"", 0
    for sec, name, a, t, nc in arrays:
        attrs = f'type="{t}" NumberOfComponents="{nc}"' + (f' Name="{name}"' if name else "")
        if mode == "ascii":
            body[sec].append(f'<DataArray {attrs} format="ascii">{" ".join(map(str, a.tolist()))}</DataArray>')
            continue
        raw = a.tobytes()
        comp = zlib.compress(raw)
        head = np.array([1, len(raw), len(raw), len(comp)], ht).tobytes()
        if mode == "binary":
            text = base64.b64encode(head).decode() + base64.b64encode(comp).decode()
            body[sec].append(f'<DataArray {attrs} format="binary">{text}</DataArray>')
        else:
            body[sec].append(f'<DataArray {attrs} format="appended" offset="{off}"/>')
            tail += head + comp
            off += len(head) + len(comp)
    comp_attr = "" if mode == "ascii" else ' compressor="vtkZLibDataCompressor"'
    xml = (f'<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
           f'header_type="{hdr}"{comp_attr}><PolyData><Piece NumberOfPoints="{len(v)}" NumberOfPolys="{len(f)}">'
           f'<Points>{"".join(body["Points"])}</Points><Polys>{"".join(body["Polys"])}</Polys></Piece></PolyData>')
    data = xml.encode()
    if mode == "appended":
        data += b'<AppendedData encoding="raw">_' + tail + b"</AppendedData>"
    path.write_bytes(data + b"</VTKFile>")
    return path


def _write(path, v, f):
    import meshio
    import trimesh

    ext = str(path).rsplit(".", 1)[-1]
    if ext.startswith("vtp"):
        return _vtp(path.with_suffix(".vtp"), v, f, ext[4:] or "ascii")
    if ext in ("vtk", "vtu"):
        meshio.write(str(path), meshio.Mesh(v, [("triangle", f)]))
    else:
        trimesh.Trimesh(v, f, process=False).export(str(path))
    return path


@pytest.mark.parametrize("ext,units", [("stl", "mm"), ("obj", "cm"), ("ply", "m"), ("vtu", "mm"), ("vtk", "cm"),
                                       ("vtp", "mm"), ("vtp_binary", "cm"), ("vtp_appended", "m")])
def test_each_format_and_unit_loads_the_same_lumen(tmp_path, ext, units):
    """The blind tube (radius 2 mm, one opening) written in ``units`` and read back: the same metres to
    float32 round-off of STL (1e-6 relative; the 1e-3/1e-2 factors are exact to 1e-16, so a wrong factor
    is off by 10x) and its one opening of radius 2 mm (the 24-gon's vertices lie on the circle: 1e-6).
    VTU/VTK through meshio; VTP (meshio has no reader) in the three encodings VTK writes."""
    v, f, info = samples.blind_tube(units=units)
    lumen = load_lumen(_write(tmp_path / f"tube.{ext}", v, f), units=units)
    ref = Lumen.from_arrays(*samples.blind_tube(units="m")[:2], units="m")
    assert len(lumen.vertices) == len(ref.vertices) and len(lumen.faces) == len(ref.faces)
    assert np.allclose(np.sort(lumen.vertices, axis=0), np.sort(ref.vertices, axis=0), rtol=0, atol=1e-6 * 0.04)
    assert len(lumen.openings) == 1 and lumen.units == units
    assert lumen.openings[0].radius == pytest.approx(2e-3, rel=1e-6)


def test_scale_check_names_units(tmp_path):
    """A centimetre file read as mm or m is refused with a message naming units and the right one (the
    tube's 4 mm diameter reads as 0.4 mm in mm... inside the range, so the check is on the m reading and
    on a mm file read as cm, 40 mm: out of range only for an aorta; here a 2 m lumen read as cm)."""
    v, f, _ = samples.blind_tube(units="cm")
    path = _write(tmp_path / "cm.stl", v, f)
    with pytest.raises(ValueError, match=r"units='m'.*looks like cm read as m: pass units='cm'"):
        load_lumen(path, units="m")
    with pytest.raises(ValueError, match="units must be 'mm', 'cm' or 'm'"):
        load_lumen(path, units="inch")


def test_non_planar_opening_is_an_outlet_not_an_inlet():
    """The bent tube's saddle outlet (0.3 x radius off plane) loads as an opening flagged planar=False
    (deviation 0.3 to the 24-gon's sampling: 0.28-0.31); the planar inlet is usable and a route reaches
    the outlet; choosing the saddle as inlet is refused in one sentence naming it and where."""
    v, f, info = samples.nonplanar_outlet_tube(units="mm")
    lumen = Lumen.from_arrays(v, f, units="mm", check_scale=True)
    flags = sorted((o.planar, round(o.deviation, 2)) for o in lumen.openings)
    assert [p for p, _ in flags] == [False, True] and 0.28 <= flags[0][1] <= 0.31
    case = user_case("bent", units="mm", inlet=info["inlet"], target=info["targets"]["outlet"], lumen=lumen)
    assert case.inlet.planar
    route = plan_route(case.lumen, case.inlet.center, case.target, rod_radius=ROD_RADIUS)
    assert route.length > 0.03  # 10 mm straight + 31 mm of quarter circle, minus the 4 ring steps
    bent = next(o.index for o in lumen.openings if not o.planar)
    with pytest.raises(ValueError, match=rf"opening #{bent} around \(.*\) mm is not planar .* cannot be the inlet"):
        user_case("bent", units="mm", inlet_opening=bent, target=info["targets"]["outlet"], lumen=lumen)


def test_inlet_opening_by_index_and_refusals():
    """--inlet-opening K picks opening K exactly; an index out of range names inlet_opening and the
    range; an inlet point far from every opening without --inlet-dir says how to cut instead."""
    v, f, info = samples.coarse_arch(units="mm")
    lumen = Lumen.from_arrays(v, f, units="mm", check_scale=True)
    rows = list_openings(lumen)
    assert len(rows) == 6 and all(r["units"] == "mm" and r["planar"] for r in rows)
    k = int(np.argmin([np.linalg.norm(np.array(r["center"]) - info["inlet"]) for r in rows]))
    case = user_case("arch", units="mm", inlet_opening=k, target=info["targets"]["right_carotid"], lumen=lumen)
    assert case.inlet.index == k
    assert np.allclose(case.inlet.center * 1e3, rows[k]["center"])
    with pytest.raises(ValueError, match=r"inlet_opening must be an opening index in 0\.\.5.*got 6"):
        user_case("arch", units="mm", inlet_opening=6, target=info["targets"]["right_carotid"], lumen=lumen)
    with pytest.raises(ValueError, match="from the nearest opening.*pass --inlet-dir"):
        user_case("arch", units="mm", inlet=(0.0, 18.0, 200.0), target=info["targets"]["right_carotid"], lumen=lumen)


def test_capped_phantom_cut_at_its_inlet():
    """The watertight phantom (its discs kept as wall) cut at its inlet centre along the inlet normal:
    one new opening, of the phantom's inlet radius to the facet ratio (a 0.13-edge offset into a swept
    tube: 1 %) and centre within 0.1 mm; the removed piece is the disc and slivers (< 200 faces), not the
    outlets the plane's infinite extension would also cross. Catches a cut that takes the whole plane."""
    v, f, info = samples.capped_phantom(units="mm")
    closed = Lumen.from_arrays(v, f, units="mm")
    assert closed.openings == []
    with pytest.raises(ValueError, match="closed surface.*--inlet-dir"):
        user_case("closed", units="mm", inlet=info["inlet"], target=info["targets"]["aneurysm"], lumen=closed)
    case = user_case("closed", units="mm", inlet=info["inlet"], inlet_dir=info["inlet_dir"],
                     target=info["targets"]["aneurysm"], lumen=closed)
    from warp_rods.vessels import make_phantom

    ref = make_phantom(0).ends[0]
    assert len(case.lumen.openings) == 1
    assert case.inlet.radius == pytest.approx(ref.radius, rel=0.01)
    assert np.linalg.norm(case.inlet.center - ref.center) < 1e-4
    assert case.inlet.normal @ ref.normal > 0.999
    assert 0 < case.lumen.cut.faces_removed < 200
    assert "cut open by the plane through" in case.lumen.cut.describe("mm")


def test_cut_refusals():
    """A point beyond the end (outside the lumen) and a reversed direction are refused in one sentence
    that names the place (mesh units) and what to change."""
    v, f, info = samples.capped_phantom(units="mm")
    closed = Lumen.from_arrays(v, f, units="mm")
    d = np.asarray(info["inlet_dir"])
    outside = info["inlet"] - 5.0 * d  # 5 mm before the inlet disc
    with pytest.raises(ValueError, match=r"inlet point \(.*\) mm .*does not cross the vessel around that point"):
        closed.cut_open(outside * 1e-3, d)
    with pytest.raises(ValueError, match="points out of the vessel.*reverse it"):
        closed.cut_open((info["inlet"] + 3.0 * d) * 1e-3, -d)


def test_arch_variants_and_their_routes():
    """The arch open only at its descending aorta (metres): 1 opening; routes to both carotid targets
    through closed branch ends. The coarse open arch in mm: 1,000-1,500 triangles, mean edge 8-12 mm,
    6 openings, an iliac-to-carotid route of 350-480 mm (centerline 430 mm; the planner cuts corners)."""
    v, f, info = samples.arch_descending(units="m")
    case = user_case("arch_m", units="m", inlet=info["inlet"], inlet_dir=info["inlet_dir"],
                     targets=info["targets"], lumen=Lumen.from_arrays(v, f, units="m", check_scale=True))
    assert len(case.lumen.openings) == 1
    for name, t in case.targets.items():
        r = plan_route(case.lumen, case.inlet.center, t, rod_radius=ROD_RADIUS)
        assert r.min_clearance >= ROD_RADIUS and r.length > 0.1, name
    v, f, info = samples.coarse_arch(units="mm")
    edges = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2)
    assert 1000 <= len(f) <= 1500 and 8.0 <= edges.mean() <= 12.0
    case = user_case("coarse", units="mm", inlet=info["inlet"], target=info["targets"]["right_carotid"],
                     lumen=Lumen.from_arrays(v, f, units="mm", check_scale=True))
    assert len(case.lumen.openings) == 6
    r = plan_route(case.lumen, case.inlet.center, case.target, rod_radius=ROD_RADIUS)
    assert 0.35 <= r.length <= 0.48


@needs_anatomies
def test_closed_aorta_cut_at_an_iliac_end():
    """README: closed, mm; insert at an iliac end along +y. Exactly one new opening there (normal +y to
    1e-3, centre within 1 mm of the inlet point: the plane moves by < 0.6 edge), every other end stays
    closed (the wall has exactly one boundary loop), and routes reach the aorta target from both iliac
    ends (straight-line 74-78 mm: 70-110 mm along the lumen)."""
    path = ANATOMIES / AORTA
    closed = load_lumen(path, units="mm")
    assert closed.openings == []
    target = (223.4, 171.2, 22.9)
    for inlet in ((234.1, 98.1, 28.7), (208.0, 103.2, 33.0)):
        case = user_case(path, units="mm", inlet=inlet, inlet_dir=(0, 1, 0), target=target, lumen=closed)
        assert len(case.lumen.openings) == 1
        op = case.inlet
        assert op.normal @ np.array([0.0, 1.0, 0.0]) > 0.999
        assert abs(op.center[1] * 1e3 - inlet[1]) < 1.0
        wall = case.lumen.faces[~case.lumen.cap_faces]
        assert len(boundary_loops(wall.astype(np.int64), "aorta")) == 1
        r = plan_route(case.lumen, op.center, case.target, rod_radius=ROD_RADIUS)
        assert 0.07 <= r.length <= 0.11, inlet


@needs_anatomies
def test_carotid_openings_in_cm_and_routes(tmp_path):
    """README: centimetres, 3 openings at the stated centres (to 0.01 cm) and radii (to 3 %), the stem's
    inward normal (0.272, 0.160, 0.949) to 1e-2; routes from the stem to both daughter targets
    (README ≈ 33 mm: 25-45 mm). --list-openings --json writes the same rows."""
    from scenes.navigate import main

    out = tmp_path / "openings.json"
    assert main(["--vessel", str(ANATOMIES / CAROTID), "--units", "cm", "--list-openings", "--json", str(out),
                 "--quiet"]) == 0
    rows = json.loads(out.read_text())["openings"]
    readme = {(-8.367, 2.316, 40.777): 0.246, (-7.136, 1.765, 44.750): 0.338, (-8.455, 2.572, 44.760): 0.267}
    assert len(rows) == 3
    for c, r in readme.items():
        row = min(rows, key=lambda o: np.linalg.norm(np.array(o["center"]) - c))
        assert np.linalg.norm(np.array(row["center"]) - c) < 0.01 and row["radius"] == pytest.approx(r, rel=0.03)
    stem = min(rows, key=lambda o: np.linalg.norm(np.array(o["center"]) - (-8.367, 2.316, 40.777)))
    assert np.allclose(stem["normal"], (0.272, 0.160, 0.949), atol=1e-2)
    for target in ("larger_daughter", "smaller_daughter"):
        case = preset_case("carotid_gmsh", target)
        assert case.inlet.index == stem["index"]
        r = plan_route(case.lumen, case.inlet.center, case.target, rod_radius=ROD_RADIUS)
        assert 0.025 <= r.length <= 0.045, target

"""A reader for VTK XML PolyData (``.vtp``: what VMTK, 3D Slicer and ParaView write), which meshio lacks.

Reads ``Points`` and ``Polys`` (polygons fanned into triangles) in every encoding VTK writes:
``ascii``, inline ``binary`` (base64) and ``appended`` (raw or base64), each optionally compressed by
``vtkZLibDataCompressor``, with UInt32 or UInt64 headers in either byte order. NumPy only.
"""

from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ET
import zlib

import numpy as np

_TYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4", "UInt32": "u4",
          "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8"}


def _blocks(raw: bytes, pos: int, header: np.dtype, compressed: bool) -> tuple[bytes, int]:
    """The payload at ``raw[pos:]`` (header + data blocks), and the position after it."""
    h = header.itemsize
    if not compressed:
        n = int(np.frombuffer(raw[pos:pos + h], header)[0])
        return raw[pos + h:pos + h + n], pos + h + n
    nb = int(np.frombuffer(raw[pos:pos + h], header)[0])
    sizes = np.frombuffer(raw[pos + 3 * h:pos + (3 + nb) * h], header).astype(np.int64)
    p = pos + (3 + nb) * h
    out = []
    for s in sizes.tolist():
        out.append(zlib.decompress(raw[p:p + s]))
        p += s
    return b"".join(out), p


def _b64_payload(text: str, header: np.dtype, compressed: bool) -> bytes:
    """Inline base64: VTK encodes the header and the data separately (or together); try both."""
    text = "".join(text.split())
    whole = base64.b64decode(text)
    h = header.itemsize
    if not compressed:
        n = int(np.frombuffer(whole[:h], header)[0])
        if len(whole) >= h + n and len(whole) - (h + n) < 3:
            return whole[h:h + n]
        hl = 4 * ((h + 2) // 3)  # the header alone, padded
        return base64.b64decode(text[hl:])[:int(np.frombuffer(base64.b64decode(text[:hl])[:h], header)[0])]
    nb = int(np.frombuffer(whole[:h], header)[0])
    hl = 4 * (((3 + nb) * h + 2) // 3)
    head = base64.b64decode(text[:hl])
    if len(head) >= (3 + nb) * h:
        try:
            sizes = np.frombuffer(head[3 * h:(3 + nb) * h], header).astype(np.int64)
            data = base64.b64decode(text[hl:])
            out, p = [], 0
            for s in sizes.tolist():
                out.append(zlib.decompress(data[p:p + s]))
                p += s
            return b"".join(out)
        except (zlib.error, ValueError):
            pass
    return _blocks(whole, 0, header, True)[0]


def read_vtp(path) -> tuple[np.ndarray, np.ndarray]:
    """(points (V,3) float64, triangles (F,3) int64) of a ``.vtp`` file; ``ValueError`` when it is not one."""
    data = open(path, "rb").read()
    appended, b64_appended = b"", False
    k = data.find(b"<AppendedData")
    if k >= 0:  # raw bytes are not XML: cut them out before parsing
        start = data.index(b"_", data.index(b">", k)) + 1
        end = data.rfind(b"</AppendedData>")
        enc = re.search(rb'encoding="(\w+)"', data[k:start])
        b64_appended = enc is not None and enc.group(1) == b"base64"
        appended = data[start:end].rstrip() if b64_appended else data[start:end]
        data = data[:k] + b"</VTKFile>"
    root = ET.fromstring(data)
    if root.get("type") != "PolyData":
        raise ValueError(f"not VTK XML PolyData (type={root.get('type')!r})")
    order = "<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
    header = np.dtype(order + _TYPES[root.get("header_type", "UInt32")])
    compressed = root.get("compressor") is not None
    offsets = sorted({int(n.get("offset")) for n in root.iter("DataArray") if n.get("format") == "appended"})

    def array(node):
        dt = np.dtype(order + _TYPES[node.get("type")])
        fmt = node.get("format", "ascii")
        if fmt == "ascii":
            return np.array(node.text.split(), dtype=dt)
        if fmt == "binary":
            return np.frombuffer(_b64_payload(node.text or "", header, compressed), dt)
        off = int(node.get("offset"))
        if not b64_appended:
            return np.frombuffer(_blocks(appended, off, header, compressed)[0], dt)
        nxt = [o for o in offsets if o > off]
        return np.frombuffer(_b64_payload(appended[off:nxt[0] if nxt else None].decode(), header, compressed), dt)

    pieces_v, pieces_f, nv = [], [], 0
    for piece in root.iter("Piece"):
        pts = piece.find("Points/DataArray")
        if pts is None:
            raise ValueError("a Piece has no Points")
        v = array(pts).astype(np.float64).reshape(-1, 3)
        polys = piece.find("Polys")
        if polys is None:
            continue
        arrs = {a.get("Name"): a for a in polys.findall("DataArray")}
        conn = array(arrs["connectivity"]).astype(np.int64)
        offs = array(arrs["offsets"]).astype(np.int64)
        starts = np.concatenate([[0], offs[:-1]])
        tris = []
        for s, e in zip(starts.tolist(), offs.tolist()):
            poly = conn[s:e]
            tris += [(poly[0], poly[j], poly[j + 1]) for j in range(1, len(poly) - 1)]
        pieces_v.append(v)
        pieces_f.append(np.asarray(tris, np.int64).reshape(-1, 3) + nv)
        nv += len(v)
    if not pieces_v:
        raise ValueError("no polygons (Polys) in the file")
    return np.concatenate(pieces_v), np.concatenate(pieces_f)

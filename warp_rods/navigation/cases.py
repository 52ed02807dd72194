"""Navigation cases: a lumen, its inlet opening and a target point (SI), from a procedural phantom
or from a user's own mesh, with the checks a user needs when the input is wrong."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..validation import check_vector


@dataclass
class NavigationCase:
    """What a navigation needs to know about the vessel.

    Attributes:
        lumen: the :class:`warp_rods.vessels.Lumen` [m].
        inlet: its inlet :class:`~warp_rods.vessels.Opening` (normal into the lumen).
        target: target point (3,) [m], inside the lumen.
        target_name: a name for reports.
        targets: every named target of the vessel (phantoms), for a viewer's dropdown.
        name: the vessel's name.
    """

    lumen: object
    inlet: object
    target: np.ndarray
    target_name: str
    targets: dict = field(default_factory=dict)
    name: str = "vessel"


def _describe_openings(lumen, scale: float, unit: str) -> str:
    return "; ".join(f"#{o.index} at ({', '.join(f'{c / scale:.4g}' for c in o.center)}) {unit}, "
                     f"radius {o.radius / scale:.3g} {unit}" for o in lumen.openings)


def check_target(lumen, target, rod_radius: float, *, scale: float = 1.0, unit: str = "m") -> float:
    """Clearance [m] of ``target``; ``ValueError`` naming its distance to the wall when it is outside
    the lumen or closer to the wall than the rod radius."""
    q = lumen.query(np.asarray(target, float)[None])
    c = float(q.clearance[0])
    shown = ", ".join(f"{v / scale:.4g}" for v in target)
    if not bool(q.inside[0]) or c <= 0.0:
        also = "" if unit == "mm" else f" ({abs(c) * 1e3:.3g} mm)"
        raise ValueError(f"target point ({shown}) {unit} is outside the lumen: {abs(c) / scale:.4g} {unit}{also} "
                         "beyond the wall")
    if c <= rod_radius:
        raise ValueError(f"target point ({shown}) {unit} is {c * 1e3:.3g} mm from the wall, less than the rod "
                         f"radius {rod_radius * 1e3:.3g} mm: the tip cannot get there")
    return c


def phantom_case(seed: int = 0, target: str = "aneurysm") -> NavigationCase:
    """The procedural phantom of ``seed`` with its named ``target``."""
    from ..vessels.phantom import make_phantom

    ph = make_phantom(seed)
    if target not in ph.targets:
        raise ValueError(f"target {target!r} is not a target of the phantom (seed {seed}): choose one of "
                         f"{sorted(ph.targets)}")
    return NavigationCase(lumen=ph.lumen, inlet=ph.inlet, target=np.asarray(ph.targets[target], float),
                          target_name=target, targets={k: np.asarray(v, float) for k, v in ph.targets.items()},
                          name=f"phantom seed {seed}")


def list_openings(lumen) -> list[dict]:
    """The lumen's openings in its mesh units: index, centre, radius, inward normal, planar."""
    return [o.describe(lumen.units) for o in lumen.openings]


def _pick_opening(lumen, path, units, scale, inlet, inlet_dir, inlet_opening):
    """(lumen, inlet opening): the opening named by index or nearest to ``inlet``, or a cut at ``inlet``."""
    src = f"lumen file {str(path)!r}"
    d = None
    if inlet_dir is not None:
        d = check_vector("inlet_dir", inlet_dir, nonzero=True)
        d = d / np.linalg.norm(d)
    if inlet_opening is not None:
        n = len(lumen.openings)
        if isinstance(inlet_opening, bool) or not isinstance(inlet_opening, (int, np.integer)) or not 0 <= inlet_opening < n:
            raise ValueError(f"inlet_opening must be an opening index in 0..{n - 1} ({src} has {n} openings), "
                             f"got {inlet_opening!r}")
        op = lumen.openings[int(inlet_opening)]
    elif inlet is None:
        if not lumen.openings:
            raise ValueError(f"{src} is a closed surface (no opening to insert through): pass --inlet X Y Z (a point "
                             "inside the lumen near the vessel's end) and --inlet-dir DX DY DZ (into the lumen) to cut "
                             "it open there")
        raise ValueError(f"{src}: give --inlet X Y Z or --inlet-opening K; the openings are: "
                         f"{_describe_openings(lumen, scale, units)}")
    else:
        p = check_vector("inlet", inlet) * scale
        shown = ", ".join(f"{v:.4g}" for v in np.asarray(inlet, float))
        op = None
        if lumen.openings:
            centers = np.array([o.center for o in lumen.openings])
            dist = np.linalg.norm(centers - p, axis=1)
            k = int(np.argmin(dist))
            if dist[k] <= 3.0 * lumen.openings[k].radius:
                op = lumen.openings[k]
        if op is None:
            if d is None:
                what = (f"is {dist[k] / scale:.4g} {units} from the nearest opening (the openings are: "
                        f"{_describe_openings(lumen, scale, units)})" if lumen.openings else
                        "is on a closed surface (no opening to insert through)")
                raise ValueError(f"inlet point ({shown}) {units} {what}: pass --inlet-dir DX DY DZ (into the lumen) "
                                 "to cut the vessel open by the plane through the inlet point")
            return lumen.cut_open(p, d)
    if not op.planar:
        c = ", ".join(f"{x / scale:.4g}" for x in op.center)
        raise ValueError(f"opening #{op.index} around ({c}) {units} is not planar (deviation {op.deviation:.2f} of its "
                         "radius) and cannot be the inlet: choose a planar opening (--list-openings), or give an "
                         "--inlet point inside the lumen away from it with --inlet-dir to cut the vessel open there")
    if d is not None:
        angle = math.degrees(math.acos(float(np.clip(d @ op.normal, -1.0, 1.0))))
        if angle > 60.0:
            raise ValueError(f"inlet_dir {np.round(d, 4).tolist()} is {angle:.0f} deg from opening #{op.index}'s "
                             f"inward normal {np.round(op.normal, 4).tolist()}: it must point into the lumen")
    return lumen, op


def user_case(path, *, units: str, inlet=None, target=None, inlet_dir=None, inlet_opening=None,
              lumen=None, targets=None) -> NavigationCase:
    """A user's lumen mesh (STL/OBJ/PLY/VTP/VTK in ``units``: mm, cm or m), open or closed.

    The inlet is opening ``inlet_opening`` (an index of :func:`list_openings`), or the opening whose
    centre is nearest to ``inlet`` (within 3 radii), or, where there is none (a closed surface, or a
    point away from the openings) and ``inlet_dir`` is given, a new opening cut by the plane through
    ``inlet`` normal to ``inlet_dir`` (:meth:`warp_rods.vessels.Lumen.cut_open`; ``case.lumen.cut``
    says what was cut). ``inlet_dir``, when given for an existing opening, must point into the lumen
    through it (within 60° of its inward normal). A non-planar opening is an outlet, never the inlet.
    ``inlet``, ``target`` and ``targets`` ({name: point}, the first the target unless ``target`` is
    given) are in the mesh's units. ``lumen``: an already loaded Lumen (then ``path`` only names it).
    """
    from ..vessels import load_lumen
    from ..vessels.lumen import UNITS

    if lumen is None:
        lumen = load_lumen(path, units=units)
    scale = UNITS[units]
    lumen, op = _pick_opening(lumen, path, units, scale, inlet, inlet_dir, inlet_opening)
    named = {k: check_vector(f"target {k}", t) * scale for k, t in (targets or {}).items()}
    if target is not None:
        t, tname = check_vector("target_point", target) * scale, "target point"
        named = {tname: t, **named}
    elif named:
        tname, t = next(iter(named.items()))
    else:
        raise ValueError("target_point is required: a point inside the lumen (mesh units)")
    return NavigationCase(lumen=lumen, inlet=op, target=t, target_name=tname, targets=named, name=str(path))


def anatomies_dir():
    """The shared real anatomies (``$WARP_RODS_ANATOMIES``, else ``shared/anatomies`` beside the
    repository or above it), or None."""
    import os
    from pathlib import Path

    env = os.environ.get("WARP_RODS_ANATOMIES")
    if env:
        return Path(env) if Path(env).is_dir() else None
    for up in Path(__file__).resolve().parents:
        cand = up / "shared" / "anatomies"
        if cand.is_dir():
            return cand
    return None


#: Named cases (``scenes.navigate --case NAME``): real anatomies from ``anatomies_dir()`` (places
#: from its README, mesh units) and generated user-style meshes (``warp_rods.vessels.samples``).
PRESETS = {
    "aorta_vmtk": {"file": "abdominal_aorta_vmtk_closed.stl", "units": "mm", "inlet": (234.1, 98.1, 28.7),
                   "inlet_dir": (0.0, 1.0, 0.0), "targets": {"aorta": (223.4, 171.2, 22.9)}},
    "carotid_gmsh": {"file": "carotid_bifurcation_gmsh_cm.stl", "units": "cm", "inlet": (-8.367, 2.316, 40.777),
                     "targets": {"larger_daughter": (-7.252, 1.926, 44.118),
                                 "smaller_daughter": (-8.299, 2.299, 44.173)}},
    "capped_phantom": {"sample": "capped_phantom", "units": "mm"},
    "arch_descending": {"sample": "arch_descending", "units": "m"},
    "coarse_arch": {"sample": "coarse_arch", "units": "mm"},
    "fine_phantom": {"sample": "fine_phantom", "units": "mm"},
}


def preset_case(name: str, target: str | None = None) -> NavigationCase:
    """The named case of :data:`PRESETS` with its target ``target`` (default: its first)."""
    from ..vessels import Lumen, samples

    if name not in PRESETS:
        raise ValueError(f"case must be one of {sorted(PRESETS)}, got {name!r}")
    pr = PRESETS[name]
    if "file" in pr:
        root = anatomies_dir()
        if root is None or not (root / pr["file"]).is_file():
            raise ValueError(f"case {name!r} needs {pr['file']} in shared/anatomies (set WARP_RODS_ANATOMIES)")
        path, lumen, info = root / pr["file"], None, pr
    else:
        v, f, info = getattr(samples, pr["sample"])(units=pr["units"])
        path, lumen = name, Lumen.from_arrays(v, f, units=pr["units"], name=name, check_scale=True)
    targets = dict(info["targets"])
    if target is not None:
        if target not in targets:
            raise ValueError(f"target {target!r} is not a target of case {name!r}: choose one of {sorted(targets)}")
        targets = {target: targets[target], **targets}
    case = user_case(path, units=pr["units"], inlet=info["inlet"], inlet_dir=info.get("inlet_dir"), lumen=lumen,
                     targets=targets)
    case.name = name
    return case


def plan(case: NavigationCase, rod_radius: float, device: str = "cpu"):
    """The route from the inlet's centre to the target (:func:`warp_rods.vessels.plan_route`)."""
    from ..vessels import plan_route

    return plan_route(case.lumen, np.asarray(case.inlet.center, float), case.target, rod_radius=rod_radius,
                      device=device)


__all__ = ["NavigationCase", "PRESETS", "anatomies_dir", "check_target", "list_openings", "phantom_case", "plan",
           "preset_case", "user_case"]

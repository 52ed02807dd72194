"""What a navigation run records per increment: the control, the wall's forces, the push, the progress.

One row per increment (:func:`increment_row`), SI units, world frame:

* ``inserted`` [m]: the insertion depth (the clamp's displacement from its start);
* the control: ``field`` [T] (uniform source: the commanded B; magnet source: the dipole's field
  at the tip), ``magnet_position`` [m] and ``magnet_axis`` (magnet source, else None);
* ``contact_max``, ``contact_total`` [N]: the largest nodal wall force on the rod and the sum of
  the nodal wall force magnitudes (normal + friction, the contact term's ``contact_forces``);
* ``insertion_force`` [N]: the proximal clamp's reaction along the insertion axis
  (:func:`warp_rods.analysis.base_reaction` · n, positive: the clamp pushes the rod in);
* ``s_tip`` [m], ``tip`` [m], ``heading_error`` [rad], ``mode`` (``"inserting"``/``"retracting"``),
  ``control`` (``"feedforward"``/``"closed loop"``), ``limited``, ``events`` (what happened in it).

A value that was not measured (forces with ``record_forces=False``, the heading error of a
feedforward command) is None, so the JSON stays strict.
"""

from __future__ import annotations

import math

import numpy as np


def wall_forces(insertion) -> tuple[float, float]:
    """(largest nodal wall force, sum of nodal wall force magnitudes) [N] at the current state."""
    c = insertion.contact
    if c is None or not hasattr(c, "contact_forces"):
        return 0.0, 0.0
    parts = c.contact_forces(insertion.model, insertion.state, insertion.control)
    f = sum(np.asarray(p, float) for p in parts) if isinstance(parts, tuple) else np.asarray(parts, float)
    mag = np.linalg.norm(f, axis=1)
    return float(mag.max(initial=0.0)), float(mag.sum())


def insertion_force(insertion) -> float:
    """The clamp's reaction force along the insertion axis [N] (positive pushes the rod in)."""
    from ..analysis import base_reaction

    r = base_reaction(insertion.model, insertion.state, insertion.control, insertion.terms)
    return float(np.dot(r["force"], insertion.axis))


def _external_gradient(insertion, terms) -> np.ndarray:
    """∂E/∂q of ``terms`` at the insertion's state (lagged data taken there), as
    :func:`warp_rods.analysis.checks.evaluate` without the Hessian, into buffers kept on the
    insertion."""
    import warp as wp

    from ..terms import Assembly

    m = insertion.model
    cache = getattr(insertion, "_force_assembly", None)
    if cache is None:
        cache = insertion._force_assembly = (Assembly(m), wp.ones(m.rod_count, dtype=wp.int32, device=m.device))
    asm, active = cache
    asm.zero(hessian=False)
    for t in terms:
        t.begin_step(m, insertion.state, insertion.control, active)
    for t in terms:
        t.evaluate(m, insertion.state, insertion.control, asm, active, False)
    return asm.grad.numpy().copy()


def increment_forces(insertion) -> tuple[float, float, float]:
    """(largest nodal wall force, sum of nodal wall force magnitudes, insertion force) [N] at the
    current state: :func:`wall_forces` and :func:`insertion_force` with the contact term evaluated
    once for both (its total nodal force, :meth:`~warp_rods.terms.contact.ContactTerm.wall_force`),
    the other external terms once (the clamp's reaction: minus the external load, as
    :func:`warp_rods.analysis.base_reaction`)."""
    c = insertion.contact
    if c is None or not hasattr(c, "wall_force"):
        cmax, ctot = wall_forces(insertion)
        return cmax, ctot, insertion_force(insertion)
    m, st, ctl = insertion.model, insertion.state, insertion.control
    f = np.asarray(c.wall_force(m, st, ctl), float)  # (node_count, 3)
    mag = np.linalg.norm(f, axis=1)
    sl = m.rod_slice(0)
    load = f[sl].sum(axis=0)  # the external load on rod 0: the wall's ...
    others = [t for t in insertion.terms if not t.internal and t is not c]
    if others:
        g = _external_gradient(insertion, others)
        ds = int(m.topology.dof_start[0])
        n = int(m.rod_segments_np[0])
        g = np.append(g[ds : ds + 4 * n + 3], 0.0).reshape(n + 1, 4)[:, :3]  # the nodes' (x, θ) blocks
        load = load - g.sum(axis=0)  # ... and the field's
    return float(mag.max(initial=0.0)), float(mag.sum()), float(np.dot(-load, insertion.axis))


def field_at_tip(field, tip) -> np.ndarray:
    """B [T] of ``field`` at ``tip`` (3,) [m]."""
    from ..fields import field_at

    b = field_at(field, np.asarray(tip, float)[None], gradient=False)
    b = b[0] if isinstance(b, tuple) else b
    return np.asarray(b, float).reshape(-1, 3)[0]


def increment_row(nav, cmd, events: list[str], forces: bool = True) -> dict:
    """The record of the increment just taken by ``nav`` under command ``cmd`` (see the module)."""
    ins = nav.insertion
    tip = nav.tip
    magnet = nav.source == "magnet" and cmd is not None
    if forces and ins.contact is not None:
        cmax, ctot, push = increment_forces(ins)
    else:
        cmax = ctot = push = None
    b = field_at_tip(nav.field, tip) if magnet else (None if cmd is None else np.asarray(cmd.field, float))
    return {
        "step": nav.steps,
        "inserted": float(ins.inserted),
        "field": None if b is None else b.tolist(),
        "magnet_position": cmd.magnet_position.tolist() if magnet else None,
        "magnet_axis": cmd.magnet_axis.tolist() if magnet else None,
        "contact_max": cmax,
        "contact_total": ctot,
        "insertion_force": push,
        "s_tip": float(nav.reach.s_tip) if nav.reach is not None else None,
        "tip": tip.tolist(),
        "heading_error": (float(cmd.heading_error) if cmd is not None and math.isfinite(cmd.heading_error)
                          else None),
        "mode": nav.mode,
        "control": cmd.mode if cmd is not None else "manual",
        "limited": bool(cmd.limited) if cmd is not None else False,
        "events": list(events),
    }


#: Row keys → column names with their units (JSON and plots).
COLUMNS = {"step": "step", "inserted": "insertion_depth_m", "field": "field_T", "magnet_position": "magnet_position_m",
           "magnet_axis": "magnet_axis", "contact_max": "wall_force_max_N", "contact_total": "wall_force_total_N",
           "insertion_force": "insertion_force_N", "s_tip": "tip_arc_length_m", "tip": "tip_position_m",
           "heading_error": "heading_error_rad", "mode": "mode", "control": "control", "limited": "limited",
           "events": "events"}


def history_columns(rows: list[dict]) -> dict:
    """The rows as columns (lists) named with their units (:data:`COLUMNS`), for JSON and plots."""
    return {COLUMNS[k]: [r[k] for r in rows] for k in COLUMNS}


__all__ = ["COLUMNS", "increment_forces", "wall_forces", "insertion_force", "field_at_tip", "increment_row", "history_columns"]

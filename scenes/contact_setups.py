"""Shared set-ups of the contact validations (scenes, tests and the stability bench): lumens for a
flat wall and a tilted floor, a state placed on a given centreline, the contact forces a term
exerts, and the largest penetration of the rod's sample points.

Geometry comes from :mod:`scenes.contact_geometry`; the wall term is
:class:`warp_rods.terms.contact.ContactTerm`.
"""

from __future__ import annotations

import math

import numpy as np


def wall_lumen(wall_y: float, length: float, *, margin: float | None = None, name: str = "wall"):
    """A box lumen whose face y = ``wall_y`` [m] is the wall a cantilever (clamped at the origin
    along +x, length ``length``) presses on; every other face is ``margin`` (default 2 L) away from
    anything the rod can reach, so only the wall is ever within a contact's activation distance."""
    from warp_rods.vessels import Lumen

    from .contact_geometry import box

    m = 2.0 * length if margin is None else margin
    v, f = box([-m, -m - length, -m], [length + m, wall_y, m])
    return Lumen.from_arrays(v, f, units="m", name=name)


def corner_lumen(wall_y: float, back_x: float, length: float, *, margin: float | None = None, name="corner"):
    """A box lumen with a ceiling y = ``wall_y`` and a back wall x = ``back_x`` [m] (< 0, behind the
    clamp at the origin) meeting in a corner; the other faces are ``margin`` (default 2 L) away."""
    from warp_rods.vessels import Lumen

    from .contact_geometry import box

    m = 2.0 * length if margin is None else margin
    v, f = box([back_x, -m - length, -m], [length + m, wall_y, m])
    return Lumen.from_arrays(v, f, units="m", name=name)


def _parallel_transport(t_from: np.ndarray, t_to: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` rotated by the minimal rotation taking unit ``t_from`` to unit ``t_to``."""
    b = np.cross(t_from, t_to)
    c = float(np.dot(t_from, t_to))
    return v * c + np.cross(b, v) + b * (np.dot(b, v) / (1.0 + c))


def set_state_on_curve(model, state, positions, rod: int = 0) -> None:
    """Put rod ``rod``'s nodes at ``positions`` (N+1, 3) [m] with the material frames carried along
    the curve by space-parallel transport from the rest frame of the first edge (so the twist
    strain is zero and the reference twist is 0); the first edge must keep the base tangent."""
    x = state.x.numpy().copy()
    t = state.tangent.numpy().copy()
    a1 = state.ref_d1.numpy().copy()
    th = state.theta.numpy().copy()
    rt = state.ref_twist.numpy().copy()
    ns, es = model.rod_slice(rod), model.edge_slice(rod)
    p = np.asarray(positions, dtype=float)
    if p.shape != (ns.stop - ns.start, 3):
        raise ValueError(f"positions must have shape ({ns.stop - ns.start}, 3), got {p.shape}")
    tt = np.diff(p, axis=0)
    tt /= np.linalg.norm(tt, axis=1)[:, None]
    prev_t, prev_a = t[es.start], a1[es.start]
    for j in range(len(tt)):
        a = _parallel_transport(prev_t, tt[j], prev_a)
        a -= tt[j] * np.dot(a, tt[j])
        a /= np.linalg.norm(a)
        t[es.start + j], a1[es.start + j] = tt[j], a
        prev_t, prev_a = tt[j], a
    x[ns] = p
    rt[ns] = 0.0
    state.x.assign(x)
    state.tangent.assign(t)
    state.ref_d1.assign(a1)
    state.theta.assign(th)
    state.ref_twist.assign(rt)


def contact_nodal_forces(model, state, control, term, rod: int = 0) -> np.ndarray:
    """Force [N] the term exerts on each node of ``rod`` (N+1, 3): −∂E/∂x from its gradient."""
    from warp_rods.analysis.checks import evaluate

    _, g, _ = evaluate(model, state, control, [term], hessian=False)
    ds = int(model.rod_dof_start.numpy()[rod])
    n = int(model.rod_segments_np[rod])
    g = g[ds: ds + 4 * n + 3]
    return -np.array([g[4 * k: 4 * k + 3] for k in range(n + 1)])


def sample_clearance(model, state, lumen, *, per_edge: int = 8, device: str | None = None) -> float:
    """Smallest clearance of the rod *surface* [m] (wall distance minus the edge radius) over the
    nodes and ``per_edge`` evenly spaced points on every edge, from the lumen's own query (not the
    contact term's): < 0 means a sample point is outside."""
    x = state.x.numpy()
    rad = model.edge_radius_np
    pts, r = [], []
    for rod in range(model.rod_count):
        ns, es = model.rod_slice(rod), model.edge_slice(rod)
        xr = x[ns]
        rr = rad[es]
        w = (np.arange(per_edge) / per_edge)[None, :, None]
        p = xr[:-1, None, :] * (1.0 - w) + xr[1:, None, :] * w
        pts.append(p.reshape(-1, 3))
        r.append(np.repeat(rr, per_edge))
        pts.append(xr[-1:])
        r.append(rr[-1:])
    p = np.concatenate(pts)
    rr = np.concatenate(r)
    q = lumen.query(p, device=device or model.device)
    c = np.where(q.inside, q.clearance, -np.abs(q.clearance)) - rr
    return float(np.min(c))


def deg(x: float) -> float:
    return math.degrees(x)


# ------------------------------------------------------------------------------------ incline
def incline(alpha: float, mu: float, *, increments: int = 4, segments: int = 20, length: float = 0.02,
            radius: float = 0.4e-3, youngs_modulus: float = 1e6, density: float = 2270.0,
            slip_length: float | None = None, activation_distance: float | None = None,
            max_iterations: int = 200, device: str = "cpu") -> dict:
    """A free rod lying along the fall line of a floor tilted by ``alpha`` [rad] under gravity,
    with friction ``mu``: one settling relaxation, then ``increments`` relaxations, each starting
    from the previous one's state (friction's reference configuration). Returns the downhill
    displacement of the centroid in each increment [m] with each relaxation's status.

    The floor is the bottom face of a closed box (rotated by ``alpha`` about +y: downhill is the
    box's +x), 2 L long below the rod's lower end, so a sliding rod has room to go.
    Quasi-static sliding has no equilibrium (gravity's pull exceeds the largest friction force),
    so a sliding rod either ends an increment not converged or far downhill against the box's end.
    """
    import warp_rods as wr
    from warp_rods.terms import default_terms
    from warp_rods.terms.contact import ContactTerm
    from warp_rods.vessels import Lumen

    from .contact_geometry import box, rotation_about_y

    rot = rotation_about_y(alpha)
    d_hat = 1e-2 * radius if activation_distance is None else activation_distance
    v, f = box([-length, -length, 0.0], [4.0 * length, length, length], rotation=rot)
    lumen = Lumen.from_arrays(v, f, units="m", name="incline")
    b = wr.RodBuilder()
    b.set_gravity((0.0, 0.0, -9.81))
    base = rot @ np.array([0.0, 0.0, radius + 0.5 * d_hat])
    frame = rot @ np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns d1 = y', d2 = z', t = x'
    b.add_rod(length=length, segments=segments, section=wr.CircularSection(radius), youngs_modulus=youngs_modulus,
              density=density, base_position=base, base_frame=frame, clamped=False)
    model = b.finalize(device)
    control = model.control()
    kw = {"friction": mu, "activation_distance": d_hat}
    if slip_length is not None:
        kw["slip_length"] = slip_length
    contact = ContactTerm(lumen, **kw)
    terms = default_terms(model, control) + [contact]
    solver = wr.SolverImplicit(model, terms, max_iterations=max_iterations)
    state = model.state()
    downhill = rot @ np.array([1.0, 0.0, 0.0])
    steps = []
    c_prev = state.x.numpy().mean(axis=0)
    for k in range(increments + 1):
        res = solver.relax(state, control)
        c = state.x.numpy().mean(axis=0)
        steps.append({"increment": k, "status": res.status[0], "iterations": int(res.iterations[0]),
                      "downhill_m": float(np.dot(c - c_prev, downhill)),
                      "min_sample_clearance_m": sample_clearance(model, state, lumen)})
        c_prev = c
    return {
        "alpha_deg": math.degrees(alpha),
        "tan_alpha": math.tan(alpha),
        "mu": mu,
        "slip_length_m": float(contact.eps_np[0]),
        "activation_distance_m": d_hat,
        "steps": steps,
    }


# ---------------------------------------------------------------------------------- insertion
def _advance_along(old: np.ndarray, ahead: np.ndarray, step: float) -> np.ndarray:
    """Follow-the-leader guess: every node moves ``step`` [m] forward along the path made of the
    current centreline ``old`` (N+1, 3) continued by the points ``ahead`` (M, 3) beyond its tip."""
    path = np.concatenate([old, ahead])
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(seg)])
    s_old = u[: len(old)]
    target = s_old + step
    if target[-1] > u[-1]:
        raise ValueError("the path ahead of the tip is shorter than the step")
    return np.column_stack([np.interp(target, u, path[:, k]) for k in range(3)])


def insertion(step: float, increments: int, *, friction: float = 0.04, tube_radius: float = 1.5e-3,
              bend_radius: float = 10e-3, turn: float = math.radians(90.0), straight_in: float = 60e-3,
              straight_out: float = 60e-3, rod_radius: float = 0.4e-3, youngs_modulus: float = 909e3,
              segments: int = 50, edge: float = 1e-3, stiffness: float | None = None, device: str = "cpu",
              max_iterations: int = 500) -> dict:
    """A clamped rod pushed along a tube into a bend by ``step`` [m] per increment, one relaxation
    each (the clamp moved by :meth:`Control.set_base_pose`).

    The clamp is the rod's node 0 alone, so a prescribed jump longer than the first edge would fold
    it (measured: a 12 mm first edge compressed by 10 mm does not relax in 500 iterations even
    without contact). Each
    increment therefore starts from a follow-the-leader guess (every node moved ``step`` forward
    along the current centreline, continued beyond the tip by the tube's centreline — insertion
    as data, as a navigation controller would do it); from there the relaxation, with the
    collision filter, must find the equilibrium without any sample leaving the lumen (every node of
    the guess is drawn 0.1 r towards the tube axis, since chords of a centreline that presses on
    a wall can cut it by their sagitta).
    ``friction`` (default 0.04, a coated wire). The rod (``segments`` edges of ``edge`` [m]) starts on
    the tube axis with its tip 6 mm before the bend. Returns per increment the status, iterations,
    the term's and a denser (8 points per edge) smallest clearance, and the tip position.
    """
    import warp_rods as wr
    from warp_rods.terms import default_terms
    from warp_rods.terms.contact import ContactTerm
    from warp_rods.vessels import Lumen

    from .contact_geometry import bent_tube

    v, f, tube = bent_tube(tube_radius, bend_radius, turn, straight_in, straight_out)
    lumen = Lumen.from_arrays(v, f, units="m", name="insertion tube")
    length = segments * edge
    x0 = straight_in - 6e-3 - length
    if x0 < 1e-3:
        raise ValueError("the rod does not fit in the entry run: shorten it or lengthen straight_in")
    if not (0.0 < step and x0 + length + (increments + 1) * step < tube.length - 5e-3):
        raise ValueError(f"step must be > 0 and the pushed rod must stay in the tube, got step={step!r}")
    b = wr.RodBuilder()
    b.add_rod(length=length, segments=segments, section=wr.CircularSection(rod_radius),
              youngs_modulus=youngs_modulus, base_position=(x0, 0.0, 0.0))
    model = b.finalize(device)
    control = model.control()
    contact = ContactTerm(lumen, friction=friction, stiffness=stiffness)
    terms = default_terms(model, control) + [contact]
    solver = wr.SolverImplicit(model, terms, max_iterations=max_iterations)
    state = model.state()
    frame = model.base_frame_np[0]
    axis_u = np.linspace(0.0, tube.length, 4001)
    axis = np.array([tube.frame(u)[0] for u in axis_u])
    steps = []
    res = None
    for k in range(increments + 1):
        if k > 0:
            x = state.x.numpy()[model.rod_slice(0)]
            u_tip = axis_u[int(np.argmin(np.linalg.norm(axis - x[-1], axis=1)))]
            ahead = axis[(axis_u > u_tip + 0.5 * edge) & (axis_u < u_tip + step + 5.0 * edge)]
            guess = _advance_along(x, ahead, step)
            # chords of the old centreline can cut a wall it pressed on by their sagitta (~h²/8ρ):
            # draw every node 0.1 r towards the tube's axis
            near = axis[np.argmin(np.linalg.norm(axis[None, :, :] - guess[:, None, :], axis=2), axis=1)]
            off = guess - near
            dist = np.linalg.norm(off, axis=1)
            pull = np.minimum(dist, 0.1 * rod_radius)
            guess -= off * (pull / np.maximum(dist, 1e-300))[:, None]
            set_state_on_curve(model, state, guess)
        control.set_base_pose([[x0 + step * k, 0.0, 0.0]], [frame])
        res = solver.relax(state, control)
        steps.append({
            "increment": k,
            "status": res.status[0],
            "iterations": int(res.iterations[0]),
            "residual": float(res.residual[0]),
            "tolerance": float(res.tolerance[0]),
            "min_clearance_m": float(contact.min_clearance(model, state)),
            "min_dense_clearance_m": sample_clearance(model, state, lumen),
            "tip_m": state.x.numpy()[-1].tolist(),
            "active_contacts": contact.active_contacts(model, state),
        })
    return {"step_m": step, "increments": increments, "friction": friction, "steps": steps,
            "samples_per_edge": int(contact.per_edge[0]), "triangles": int(len(lumen.faces)),
            "model": model, "state": state, "control": control, "result": res}


def corner_press(load: float = 100.0, phi: float = math.radians(150.0), ceiling: float = 0.3, back: float = 0.2, *,
                 segments: int = 100, spec=None, stiffness: float | None = None, activation_distance=None,
                 device: str = "cpu", max_iterations: int = 500) -> dict:
    """The reference cantilever (clamped at the origin along +x) driven by a field at ``phi`` with
    Λ = ``load`` up into the ceiling y = ``ceiling``·L and back towards the wall x = −``back``·L
    (frictionless): the field pulls the tip into the corner of the two walls. Returns the relaxation
    result, the wall forces on the rod (total, and on the samples nearer each wall) and the smallest
    clearances."""
    import warp_rods as wr
    from warp_rods.rod.presets import CantileverSpec, cantilever_model, planar_field
    from warp_rods.terms import default_terms
    from warp_rods.terms.contact import ContactTerm

    spec = CantileverSpec(segments=segments) if spec is None else spec
    length = spec.length
    model = cantilever_model(spec, device=device)
    control = model.control(planar_field(spec, phi, load, device))
    lumen = corner_lumen(ceiling * length, -back * length, length)
    contact = ContactTerm(lumen, stiffness=stiffness, activation_distance=activation_distance)
    terms = default_terms(model, control) + [contact]
    state = model.state()
    res = wr.SolverImplicit(model, terms, max_iterations=max_iterations).relax(state, control)
    f = contact_nodal_forces(model, state, control, contact)
    return {
        "model": model, "state": state, "control": control, "result": res, "contact": contact,
        "force_N": f.sum(axis=0), "ceiling_force_N": float(-f[:, 1].sum()), "back_wall_force_N": float(f[:, 0].sum()),
        "min_clearance_m": float(contact.min_clearance(model, state)),
        "min_dense_clearance_m": sample_clearance(model, state, lumen),
        "tip_over_L": state.x.numpy()[-1] / length, "force_scale_N": spec.bending_stiffness / length**2,
        "active_contacts": contact.active_contacts(model, state),
    }

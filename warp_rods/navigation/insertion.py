"""Insertion and retraction of the guidewire through an introducer sheath.

The model (quasi-static, displacement-controlled):

* The vessel's inlet opening is extended outward by a straight **introducer sheath**
  (``lumen.extend_opening(inlet, length = rod length + margin)``), a prism of the opening's
  radius, capped far behind the inlet. Contact treats its wall like the vessel's.
* The rod starts **straight, entirely inside the sheath** on the inlet axis, its tip ``gap``
  behind the inlet centre, its proximal end (node 0) **clamped** (position and orientation,
  tangent along the inlet's inward normal n).
* Each increment moves the clamp by Δ along n (``control.set_base_pose``); Δ < 0 retracts, and
  the rod relaxes to a **quasi-static equilibrium** warm-started from the previous one. The
  warm start slides the rod along its own centerline by Δ (follow-the-leader: node i moves to
  the point at arc length s_i + Δ of the previous centerline, the tip extended straight along its
  last edge, node 0 along the sheath axis), which is what a rod pushed along a lumen nearly does:
  1–3 solver iterations instead of ~60 for moving node 0 alone. The slid state is used only if
  every contact sample keeps a positive clearance (at least a quarter of the smaller of its
  previous minimum and the barrier's activation distance) and the tip's extension, sampled
  every rod radius, stays inside (so it cannot hop across a thin wall); otherwise the solver
  starts from the previous state and moves node 0 alone (the sheath is straight there, so that
  jump cannot cross a wall). Every solver step passes the contact term's continuous collision
  check (no sample point of the rod's surface crosses a wall along the step), so the guarantee
  does not depend on Δ.
* Friction's reference configuration is the **previous increment's equilibrium**
  (``control.set_contact_reference``), not the slid warm start: sliding along the wall is slip.
* Without a valid slide, the increment is split into sub-increments of at most half the
  proximal edge (``max_substep``), so node 0 never passes node 1 when it alone is moved.
* After every (sub-)increment: the relaxation's status, the rod's minimum clearance to the wall
  and its maximum penetration (node and edge-midpoint samples, recomputed here independently
  of the contact term: must stay 0). A relaxation that does not converge is retried from the
  previous state with half the increment (``retries`` times); if it still fails the increment is
  reported as failed and the state is left at the last converged equilibrium — the navigator
  stops there and says so.

Insertion length: the clamp's displacement from its start (the length of rod pushed past the
start position); the tip's own arc length along the route is the navigator's business.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..validation import check_nonnegative, check_positive
from .robot import Guidewire, GuidewireSpec, build_guidewire, frame_from_tangent
from .wallcheck import WallCheck


def _transport(t_from: np.ndarray, t_to: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` rotated by the minimal rotations taking unit rows ``t_from`` to ``t_to``."""
    b = np.cross(t_from, t_to)
    c = np.einsum("ij,ij->i", t_from, t_to)[:, None]
    return v * c + np.cross(b, v) + b * (np.einsum("ij,ij->i", b, v)[:, None] / (1.0 + c))


def _reference_twist(t_prev, a1_prev, t_next, a1_next, old):
    """Signed angle about t_next from the transported a1_prev to a1_next, unwrapped near ``old``."""
    p = _transport(t_prev, t_next, a1_prev)
    ang = np.arctan2(np.einsum("ij,ij->i", np.cross(p, a1_next), t_next), np.einsum("ij,ij->i", p, a1_next))
    return ang + 2.0 * np.pi * np.round((old - ang) / (2.0 * np.pi))


def slide_along(x: np.ndarray, delta: float, axis: np.ndarray, tip_direction=None, taper: float | None = None) -> np.ndarray:
    """Node positions slid by ``delta`` [m] along the polyline ``x`` (N+1, 3): node i goes to the
    point at arc length s_i + delta, the polyline extended straight beyond the tip (delta > 0;
    along ``tip_direction`` if given, else the last edge) or behind node 0 along ``-axis``.
    ``taper`` [m]: the slide fades linearly to zero over this distance from the tip (the tip
    stays; the distal part is compressed by delta/taper, which the relaxation pushes out)."""
    seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if delta >= 0.0:
        t = (x[-1] - x[-2]) / seg[-1] if tip_direction is None else np.asarray(tip_direction, float)
        pts = np.concatenate([x, (x[-1] + (delta + seg[-1]) * t)[None]])
        ss = np.concatenate([s, [s[-1] + delta + seg[-1]]])
    else:
        pts = np.concatenate([(x[0] - (-delta + seg[0]) * axis)[None], x])
        ss = np.concatenate([[delta - seg[0]], s])
    q = s + delta
    if taper is not None:
        q = s + delta * np.clip((s[-1] - s) / taper, 0.0, 1.0)
    return np.stack([np.interp(q, ss, pts[:, k]) for k in range(3)], axis=1)


def _path_clear(wallcheck, a, b, frac, floor) -> bool:
    """The straight path a → b crosses no wall (clearance > 0 at samples no farther apart than the
    rod radius: a crossing would put one within r of the wall) and ends at clearance > ``floor``
    (walls looked for within r + 2·max(floor, r): the answer needs no farther ones)."""
    g = wallcheck.clearance(a + frac * (b - a), signed=False,
                            reach=wallcheck.radius + 2.0 * max(floor, wallcheck.radius))
    return bool(np.min(g) > 0.0 and g[-1] > floor)


@dataclass
class IncrementReport:
    """Outcome of one insertion increment (SI)."""

    delta: float  # requested clamp motion [m] (< 0: retraction)
    applied: float  # clamp motion actually applied [m] (less than delta if a relax failed)
    inserted: float  # clamp displacement from the start after this increment [m]
    converged: bool
    status: str  # "converged" or the failed relaxation's status
    relaxes: int  # relaxations run (sub-increments and retries)
    iterations: int  # solver iterations, all relaxations of this increment together
    min_clearance: float  # smallest (wall distance − rod radius) over node/edge samples [m]
    max_penetration: float  # largest (rod radius − wall distance), 0 if none [m]
    solve_time_s: float
    message: str = ""


class Insertion:
    """Holds the guidewire in its sheath and advances or retracts it (see the module docstring).

    Args:
        spec: the guidewire.
        lumen: a :class:`warp_rods.vessels.Lumen` (metres).
        inlet: the inlet :class:`~warp_rods.vessels.Opening` of ``lumen`` (normal into the lumen).
        field: the field object the controller writes (UniformField / DipoleField), or None.
        friction: Coulomb coefficient μ of rod on wall (default 0.05: a hydrogel-coated wire,
            an order of magnitude below an uncoated one; Kim et al. 2019; SOFA/mCR use 0.04).
        gap: initial distance of the tip behind the inlet centre [m].
        sheath_margin: sheath length beyond the rod length [m].
        tolerance, max_iterations: of the implicit solver.
        retries: halvings of a failed increment before reporting failure.
        terms: override the energy terms (tests); default: the model's terms plus a
            :class:`~warp_rods.terms.contact.ContactTerm` on the sheathed lumen.
        warm_start: ``"slide"`` (follow-the-leader, checked) or ``"none"`` (node 0 alone).
        contact_options: keyword arguments of the contact term (stiffness, wall_radius, ...).
        mu0, mu_min: of the implicit solver (default: the solver's own, one μ0 for every solve).
        slide_floor: fraction of min(smallest clearance, ĝ) the slid tip must keep (:meth:`_warm_start`).
    """

    def __init__(self, spec: GuidewireSpec, lumen, inlet, *, field=None, friction: float = 0.05, gap: float = 0.0,
                 sheath_margin: float = 0.02, tolerance: float = 1e-6, max_iterations: int = 300, retries: int = 3,
                 device: str = "cpu", terms=None, warm_start: str = "slide", contact_options: dict | None = None,
                 mu0: float | None = None, slide_floor: float = 0.25, mu_min: float | None = None):
        import warp_rods as wr

        self.spec = spec
        self.inlet = inlet
        self.friction = check_nonnegative("friction", friction)
        self.gap = check_nonnegative("gap", gap, "m")
        check_positive("sheath_margin", sheath_margin, "m")
        if spec.radius >= inlet.radius:
            raise ValueError(f"rod radius {spec.radius:.3g} m must be smaller than the inlet opening's radius "
                             f"{inlet.radius:.3g} m")
        self.axis = np.asarray(inlet.normal, float) / np.linalg.norm(inlet.normal)
        self.frame = frame_from_tangent(self.axis)
        self.lumen = lumen.extend_opening(inlet.index, spec.length + self.gap + sheath_margin)
        self.base_start = np.asarray(inlet.center, float) - (spec.length + self.gap) * self.axis
        self.guidewire: Guidewire = build_guidewire(spec, self.base_start, self.axis, device=device)
        self.model = self.guidewire.model
        m = self.model
        self.state = m.state()
        self.previous = m.state()
        self.control = m.control(field)
        self.device = device
        from ..terms import default_terms
        from ..terms.contact import ContactTerm

        if terms is None:
            terms = default_terms(m, self.control)
            # every increment's start is certified by the insertion's own wall check (see
            # :meth:`clearance`), so the term's start-of-relax check is not run twice
            terms.append(ContactTerm(self.lumen, friction=self.friction, check_start=False, **(contact_options or {})))
        self.terms = terms
        self.contact = next((t for t in terms if isinstance(t, ContactTerm)), None)
        self.solver = wr.SolverImplicit(m, terms, tolerance=tolerance, max_iterations=max_iterations, mu0=mu0)
        self.slide_floor = float(slide_floor)
        if mu_min is not None:
            self.solver.mu_min = float(mu_min)
        self.retries = int(retries)
        self.inserted = 0.0
        self.max_substep = 0.5 * float(self.guidewire.edge_lengths[0])
        self.warm_start = warm_start
        self.slides = self.slide_fallbacks = self.tapered = 0
        self.total_relaxes = 0
        self.total_iterations = 0
        self.worst_penetration = 0.0
        self.min_clearance_seen = math.inf
        self._radius = spec.radius
        self._dhat = float(getattr(self.contact, "activation_distance", None) or 0.1 * spec.radius)
        self.wallcheck = WallCheck(self.lumen, 4 * self.model.node_count, spec.radius, device)
        # walls are searched within r + 0.2 mm (the BVH query stays local: ~10x cheaper than an
        # unbounded one); a clearance reported as 0.2 mm means "at least 0.2 mm"
        self.check_reach = spec.radius + max(2e-4, 2.0 * self._dhat)
        self._node_samples = self._find_node_samples()
        clear = self.clearance()
        self._gmin = float(np.min(clear))
        if not np.all(clear > 0.0):
            k = int(np.argmin(clear))
            raise ValueError(f"the rod does not fit in the sheath: sample {k} has clearance {clear[k]:.3g} m "
                             f"(inlet radius {inlet.radius:.3g} m, rod radius {spec.radius:.3g} m)")
        self.warm_up()

    def warm_up(self) -> float:
        """One solver iteration on a scratch copy of the state (the state itself is untouched), so
        that Warp's module loading (code generation for its hashes, from the kernel cache) and the
        solver's graph capture happen at set-up rather than in the first increment (~0.25 s of the
        default navigation's first increment). Returns its wall time [s] (kernel build time,
        reported apart from the navigation's)."""
        t0 = time.perf_counter()
        scratch = self.model.state()
        scratch.assign(self.state)
        self.solver.relax(scratch, self.control, max_iterations=1)
        self.warm_up_time_s = time.perf_counter() - t0
        return self.warm_up_time_s

    # -- geometry checks -------------------------------------------------------------------------
    def samples(self) -> np.ndarray:
        """The contact term's sample points [m] (nodes and points along every edge), or the nodes and
        edge midpoints without a contact term: where the penetration check looks."""
        if self.contact is not None and hasattr(self.contact, "sample_points"):
            return self.contact.sample_points(self.model, self.state)
        x = self.state.x.numpy()
        return np.concatenate([x, 0.5 * (x[:-1] + x[1:])])

    def _find_node_samples(self) -> np.ndarray:
        """Index of every node (in order) among :meth:`samples` (a sample at s = 0 of its node is
        that node exactly: x·1 + x'·0)."""
        c = self.contact
        if c is not None and hasattr(c, "sample_points"):
            c.sample_points(self.model, self.state)  # (sets the term up: its sample layout)
            node, s = np.asarray(c._sample_node), np.asarray(c._sample_s_np)
            idx = np.full(self.model.node_count, -1, dtype=np.int64)
            at_node = np.flatnonzero(s == 0.0)
            idx[node[at_node]] = at_node
            if np.any(idx < 0):
                raise ValueError("the contact term's samples do not include every node")
            return idx
        return np.arange(self.model.node_count)

    def clearance(self, *, signed: bool = True, above: float | None = None) -> np.ndarray:
        """Wall distance minus rod radius at :meth:`samples` [m], from :class:`WallCheck` (the
        package's one clearance routine, on the insertion's own check points), looked for within
        ``check_reach`` (farther: g = reach − r); negative where the surface is outside. ``signed``:
        the nodes are also classified by side (the pseudo-normal of the capped surface's closest
        feature), and a node whose centre left the lumen counts as minus its distance minus r.
        ``above`` [m] (unsigned): only whether every sample clears it is wanted; a value above it may
        be a lower bound (certified by the last exact check's points), every value ≤ it is exact."""
        g = self.wallcheck.clearance(self.samples(), signed=False, reach=self.check_reach, balls="samples",
                                     above=None if signed else above)
        if signed:
            # every node is one of the samples (bitwise the same point): its unsigned clearance is
            # known, only its side is decided here (a node inside repeats its sample's value)
            node = self.wallcheck.clearance(self.state.x.numpy(), signed=True, reach=self.check_reach, balls="nodes",
                                            known=g[self._node_samples])
            g = np.concatenate([g, node])
        return g

    def _check_increment(self) -> tuple[float, float]:
        """(smallest clearance, penetration) [m] of the state an increment ends on, by :meth:`clearance`,
        kept for the next warm start and the run's worst values."""
        cmin = float(np.min(self.clearance()))
        self._gmin = cmin
        pen = max(0.0, -cmin)
        self.worst_penetration = max(self.worst_penetration, pen)
        self.min_clearance_seen = min(self.min_clearance_seen, cmin)
        return cmin, pen

    @property
    def positions(self) -> np.ndarray:
        return self.state.x.numpy().copy()

    @property
    def base_position(self) -> np.ndarray:
        return self.base_start + self.inserted * self.axis

    # -- increments ------------------------------------------------------------------------------
    def _warm_start(self, step: float) -> bool:
        """Slide the state by ``step`` along its centerline (see the module docstring); False (and
        the state unchanged) when the slid state fails the clearance checks."""
        st = self.state
        x = st.x.numpy().copy()
        new = slide_along(x, step, self.axis)
        # the tip's extension must stay inside: sampled every rod radius (a wall crossing would put
        # a sample within r of the wall, clearance < 0); a tip pressed on the wall is extended
        # along the wall instead (its direction projected on the wall's tangent plane)
        if step > 0.0:
            k = max(2, int(math.ceil(step / self._radius)) + 1)
            frac = np.linspace(0.0, 1.0, k)[1:, None]  # the old tip itself is known to be inside
            floor = self.slide_floor * min(self._gmin, self._dhat)
            if not _path_clear(self.wallcheck, x[-1], new[-1], frac, floor):
                # extend, then push the new tip back from the wall to the clearance the old tip had
                # (a tip sliding along the wall), twice for a tip in a crease between faces
                want = max(min(self._gmin, self._dhat), 2.0 * floor)
                p = new[-1].copy()
                for _ in range(3):
                    q = self.lumen.query(p[None], device=self.device)
                    g = float(q.clearance[0]) - self._radius
                    if bool(q.inside[0]) and g >= want:
                        break
                    p = p - (want - g) * q.normal[0]  # along −∇clearance, also from outside
                d = p - x[-1]
                ok = False
                if np.linalg.norm(d) > 1e-3 * abs(step):
                    new = slide_along(x, step, self.axis, d / np.linalg.norm(d))
                    ok = _path_clear(self.wallcheck, x[-1], new[-1], frac, floor)
                if not ok:
                    # the tip stays where it is: the slide fades out over the distal taper
                    new = slide_along(x, step, self.axis, taper=max(20.0 * step, 0.03))
                    self.tapered += 1
        # the frames on the host, not in a Warp kernel: a kernel's (FMA-contracted) round-off differs
        # by ~3e-17, which changed the coarse arch's run (+3 % iterations over 410 increments)
        tangent_old = st.tangent.numpy()
        a1_old = st.ref_d1.numpy()
        twist_old = st.ref_twist.numpy()
        e = np.diff(new, axis=0)
        t_new = e / np.linalg.norm(e, axis=1)[:, None]
        a1 = _transport(tangent_old, t_new, a1_old)
        a1 -= t_new * np.einsum("ij,ij->i", a1, t_new)[:, None]
        a1 /= np.linalg.norm(a1, axis=1)[:, None]
        twist = twist_old.copy()
        twist[1:-1] = _reference_twist(t_new[:-1], a1[:-1], t_new[1:], a1[1:], twist_old[1:-1])
        twist[0] = _reference_twist(self.frame[:, 2][None], self.frame[:, 0][None], t_new[:1], a1[:1],
                                    twist_old[:1])[0]
        st.x.assign(new)
        st.tangent.assign(t_new)
        st.ref_d1.assign(a1)
        st.ref_twist.assign(twist)
        if hasattr(st, "base_position"):
            # the slid state belongs to the new base pose: the solver must not carry it again
            st.base_position.assign((self.base_start + (self.inserted + step) * self.axis)[None])
        # every sample of the slid rod must keep a quarter of the previous smallest clearance (or
        # of the barrier's activation distance): the solver then starts well inside the barrier
        floor = self.slide_floor * min(self._gmin, self._dhat)
        if not np.min(self.clearance(signed=False, above=floor)) > floor:
            st.assign(self.previous)
            return False
        return True

    def _relax_to(self, inserted: float):
        self.control.set_base_pose(self.base_start + inserted * self.axis, self.frame)
        res = self.solver.relax(self.state, self.control)
        self.total_relaxes += 1
        it = int(res.iterations[0])
        self.total_iterations += it
        return res, it

    def hold(self) -> IncrementReport:
        """Relax again at the current insertion (after a field change: the clamp stays where it
        is); friction's reference is the current equilibrium. A relaxation that fails leaves the
        state at that equilibrium, reported as not converged."""
        t0 = time.perf_counter()
        self.previous.assign(self.state)
        if hasattr(self.control, "set_contact_reference"):
            self.control.set_contact_reference(self.previous.x.numpy())
        res, it = self._relax_to(self.inserted)
        ok = bool(res.converged)
        msg = ""
        if not ok:
            self.state.assign(self.previous)
            msg = (f"relaxation {res.status[0]} holding at insertion {self.inserted * 1e3:.2f} mm "
                   f"(residual {res.residual[0]:.3g} > tol {res.tolerance[0]:.3g})")
        cmin, pen = self._check_increment()
        return IncrementReport(delta=0.0, applied=0.0, inserted=self.inserted, converged=ok,
                               status="converged" if ok else str(res.status[0]), relaxes=1, iterations=it,
                               min_clearance=cmin, max_penetration=pen, solve_time_s=time.perf_counter() - t0,
                               message=msg)

    def advance(self, delta: float) -> IncrementReport:
        """Move the clamp by ``delta`` [m] (negative: retract) and relax; see the module docstring."""
        if not math.isfinite(delta):
            raise ValueError(f"increment must be finite (m), got {delta}")
        t0 = time.perf_counter()
        start = self.inserted
        target = self.inserted + float(delta)
        if target < -1e-12:
            target = 0.0  # the rod cannot be pulled behind its start position
        relaxes = iterations = 0
        status, ok, msg = "converged", True, ""
        while abs(target - self.inserted) > 1e-12:
            step = target - self.inserted
            self.previous.assign(self.state)
            if hasattr(self.control, "set_contact_reference"):
                self.control.set_contact_reference(self.previous.x.numpy())
            for attempt in range(self.retries + 1):
                if self.warm_start == "slide" and self._warm_start(step):
                    self.slides += 1
                else:
                    # node 0 alone moves: at most half the proximal edge per relaxation
                    self.slide_fallbacks += self.warm_start == "slide"
                    step = math.copysign(min(abs(step), self.max_substep), step)
                res, it = self._relax_to(self.inserted + step)
                relaxes += 1
                iterations += it
                if res.converged:
                    break
                status = res.status[0]
                self.state.assign(self.previous)  # back to the last equilibrium, try half the motion
                step *= 0.5
            else:
                ok = False
                msg = (f"relaxation {status} after {self.retries} halvings of the increment at insertion "
                       f"{self.inserted * 1e3:.2f} mm (residual {res.residual[0]:.3g} > tol {res.tolerance[0]:.3g})")
                self.control.set_base_pose(self.base_start + self.inserted * self.axis, self.frame)
                break
            self.inserted += step
        cmin, pen = self._check_increment()
        return IncrementReport(delta=float(delta), applied=self.inserted - start,
                               inserted=self.inserted, converged=ok, status="converged" if ok else status,
                               relaxes=relaxes, iterations=iterations, min_clearance=cmin, max_penetration=pen,
                               solve_time_s=time.perf_counter() - t0, message=msg)


__all__ = ["Insertion", "IncrementReport"]

"""Rod–wall contact: the rod's surface (radius r = ``model.edge_radius``) kept inside a lumen.

Energy (IPC, Li et al. 2020; Tong et al. 2025 for magnetic DER rods in lumens), summed over the
sample points p_i of every rod (nodes and S points per edge, trapezoid weights w_i [m]):

    E = Σ_i w_i B(p_i),   b(g) = −κ (g − ĝ)² ln(g/ĝ) on 0 < g < ĝ, 0 beyond,   g = d − r,

B(p) the inclusion–exclusion barrier of Convergent IPC (Li et al. 2023; ipc-toolkit's improved max
approximator, :mod:`warp_rods.terms.contact_barrier`): the faces within r + ĝ, minus each interior
edge, plus each vertex with its weight, so that on a flat or smooth patch B(p) = b(d(p, mesh))
exactly — the distance, not the triangulation (summing over faces counted a vertex of valence 6
six times and rippled as a sample slid) — with every term always on (C¹ where the closest face
changes, unlike b(min_f d)). d is float64, cap faces are openings (ignored); +∞ for g ≤ 0 or for a
sample on the far side of the wall (angle-weighted pseudo-normals, :mod:`warp_rods.vessels._query`).
b is C² at ĝ (b = b' = b'' = 0 there), convex and repulsive on (0, ĝ). Because the energy is
infinite at g = 0 and every trial state passes the continuous collision check below, the clearance
of every accepted state is strictly positive: **no penetration of the surface at all** (the bound is
g > 0; what the samples do not see is the chord between samples, bounded by the sampling rule).
Typical equilibrium gap under a line load q [N/m]: g* ≈ κ ĝ²/q for q ≫ κĝ (the barrier force per
length is κ ĝ²/g near the wall); with the default κ that is g* ≈ 100·ĝ·(E·I/L³)/q.

Defaults (per rod): ĝ = 0.1·r (the reaction acts within r/10 of the wall); κ = 100·E·I/(L³ ĝ)
[N/m²]: the barrier holds a line load of ≈ 1.2·κĝ = 120·E·I/L³ at g = ĝ/2, so distributed loads
of the size the rod itself produces (gravity on the reference rod ≈ 9·E·I/L³) rest in the outer
half of the band, and a concentrated load F = Λ·E·I/L² on one sample of weight h/S still keeps
g* ≈ 100·ĝ/(Λ N S) (≈ ĝ/14 at Λ = 10, N = 20, S = 7). Measured: κ = E·I/(L³ĝ) gave gaps of
2e-8 m at a convex edge under a 10 mm base offset, where each step's retraction (a rotation,
not a straight line) moved samples by more than the gap, and the solve stalled (> 500
iterations); 100× converged in 83 iterations.

Sampling rule: S = ⌈h/√(8 R_min δ)⌉ points on each edge of length h (per edge: a rod's short
edges get fewer than its long ones, the spacing bound is the same), with δ = ``depth_fraction``·r
(default 1 %) and R_min = ``wall_radius`` (default 1 mm, the smallest convex wall curvature radius
of vessels of 2–5 mm diameter, e.g. a carina or the inner side of a bend): between two samples
that both clear a convex wall of radius ≥ R_min, the chord dips into it by at most Δ²/(8R_min) ≤ δ.
The worst case covered is therefore a convex wall bend of radius R_min with the rod surface at
most δ = 1 % r inside between samples. At a sharper convex feature (a ridge or corner of the
mesh, curvature radius → 0) two samples a distance Δ apart that both clear it by g ≥ 0 leave the
surface between them at most the sagitta Δ²/(8r) inside (the rod's cross-section circles about
the ridge): with the sampling rule's Δ² = 8 R_min δ that is R_min·δ/r = ``depth_fraction``·R_min
(≈ 0.01·R_min = 10 µm by default), independent of r (``samples_per_edge`` raises S).

Hessian: the Gauss–Newton-consistent exact form b''(g) n nᵀ + b'(g) ∂n/∂p. In a face region
∂n/∂p = 0 (exact); in an edge or vertex region ∂n/∂p = (I − n nᵀ − t tᵀ)/d resp. (I − n nᵀ)/d is
PSD and b' < 0, so the curvature term is negative semidefinite: it is dropped (PSD projection),
which keeps the banded LDLᵀ positive definite; Newton then converges linearly rather than
quadratically for a sample resting on a convex mesh edge or vertex. Sample Hessians are spread to
the edge's two nodes by the linear weights (1 − s, s): node-local blocks, inside the band.

No tunnelling (``has_step_limit``): :meth:`ContactTerm.limit_step` follows each sample's straight
path p0 → p1 from ``state`` to ``trial``: (0) a path inside the sample's free ball (taken at
:meth:`begin_relax`: a ball with no wall face within r + ĝ of any of its points, where the
barrier is exactly 0 too and is not queried) cannot touch anything; (1) a path shorter than the current clearance cannot
touch anything (d is 1-Lipschitz) and is skipped; (2) otherwise the exact time of impact of the
moving sphere of radius r with every wall triangle whose box meets the path's box (float32 BVH
candidates; float64 roots against the triangle's r-offset: a slab over the face, cylinders about
the edges, spheres at the vertices); (3) the rod's step is limited to 0.8 of the earliest one
(IPC's fraction: a fifth of the gap remains) and the end clearance is verified (halving until it
is > 0, a safety net). Since the whole swept sphere is tested, a wall of any thickness (a thin
shell) and any corner stop the surface, not only the centerline. The trial formed again after the
rescale (the solver's retraction is not the straight path) is checked once more in
:meth:`energy`: a sample whose centerline path from the state crosses a wall gets infinite energy
(the energy guard rejects the step).

Wall queries saved, results unchanged: every sample keeps a free ball (taken at
:meth:`begin_increment` and :meth:`begin_relax`, kept while the sample stays within half its radius
or moves into a neighbour's): a ball about a point with no wall face within r + ĝ of any of its
points, where the barrier is exactly 0 and a path is clear, so neither is queried; a sample at
exactly the point of its last barrier evaluation (the solver's accepted trial, evaluated again as
the next state) reuses it; friction's lag is taken inside the evaluation that follows
:meth:`begin_step` on the same state.

Friction (``friction`` μ > 0): :mod:`warp_rods.terms.friction`, with λ_i = −w_i b'(g_i) and the
normal n_i lagged from the previous iterate (:meth:`begin_step`), so that at the converged state
the friction force uses exactly the converged normal force (Coulomb's law holds at equilibrium
without an outer lagging loop), and within an iteration state and trial see the same potential
(a consistent energy guard). Tangential slip is measured from ``control.contact_reference`` (node
positions; unless set with :meth:`~warp_rods.rod.model.Control.set_contact_reference`, a snapshot at
each relax of the configuration at the START of the increment, before its base pose, rigid carry
and prescribed nodes are applied (:meth:`ContactTerm.begin_increment`): the carry is part of the
increment's slip, so moving the base drags the rod along the wall against friction). Each
``relax`` call is one increment.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import f64, mat33, vec3
from ..validation import check_nonnegative, check_positive
from .assembly import zero
from .base import Term
from .contact_ccd import contact_limit_kernel, contact_path_kernel, signed_clearance_kernel
from ..vessels._query import wall_mesh
from .contact_geometry import build_samples, max_sample_spacing
from .contact_kernels import contact_ball_kernel, contact_eval_kernel, contact_lag_kernel
from .friction import SLIP_LENGTH_FRACTION
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})


DEFAULT_ACTIVATION_FRACTION = 0.1  # ĝ = 0.1 r
DEFAULT_WALL_RADIUS = 1.0e-3  # m, R_min of the sampling rule
DEFAULT_DEPTH_FRACTION = 0.01  # δ = 1 % r between samples
DEFAULT_STIFFNESS_FACTOR = 100.0  # κ = 100·E·I/(L³ ĝ)
BALL_MARGIN = 1.0  # free balls: walls looked for within (1 + 1)(r + ĝ) of each sample
BALL_WINDOW = 12  # a sample may keep the ball of one of its 12 neighbours on either side


class ContactTerm(Term):
    """Barrier contact of the rods' surfaces with a lumen's wall, optional Coulomb friction.

    Args:
        lumen: a :class:`warp_rods.vessels.Lumen` (or any object with ``warp_arrays(device)`` →
            (points vec3d (V,) [m], faces int32 (3F,), is_cap int32 (F,)), faces oriented with
            normals out of the lumen).
        friction: Coulomb coefficient μ ≥ 0 (default 0: frictionless). See
            :data:`~warp_rods.terms.friction.FRICTION_COATED` (0.04) and ``FRICTION_UNCOATED`` (0.4).
        slip_length: ε [m] of the smoothed stick–slip transition (default 1e-3·r per rod).
        activation_distance: ĝ [m] (default 0.1·r per rod, r the rod's largest edge radius).
        stiffness: κ [N/m²] of the barrier (default 100·E·I/(L³ ĝ) per rod, E·I the smaller bending stiffness).
        line_load: instead of ``stiffness``: the contact line load q [N/m] the barrier should hold
            at g = ĝ/2, κ = q/((ln 2 + ½) ĝ) (for rods whose loads are not set by their own E·I,
            e.g. a flexible rod pulled round a bend: q ≈ tension/bend radius; a concentrated
            reaction F on one sample: q ≈ F·S/h).
        wall_radius: R_min [m] of the sampling rule (default 1 mm).
        depth_fraction: δ/r of the sampling rule (default 0.01).
        samples_per_edge: fixed S (overrides the rule), ≥ 1.
        check_start: refuse a relaxation that starts with a sample outside the lumen
            (:meth:`check_state`, a signed clearance of every sample: ~8 ms for 1,000–2,000
            samples on CPU). False where the caller certifies every start itself (the navigation's
            insertion checks each increment's start with its own wall check); the step filter and
            the trial's path check — the no-tunnelling guarantee — do not depend on it.
    """

    name = "contact"
    internal = False
    has_step_limit = True

    def __init__(self, lumen, *, friction: float = 0.0, slip_length: float | None = None,
                 activation_distance: float | None = None, stiffness: float | None = None,
                 line_load: float | None = None, wall_radius: float = DEFAULT_WALL_RADIUS, depth_fraction: float = DEFAULT_DEPTH_FRACTION,
                 samples_per_edge: int | None = None, check_start: bool = True):
        if lumen is None or not hasattr(lumen, "warp_arrays"):
            raise ValueError(f"lumen must be a Lumen (with warp_arrays(device)), got {lumen!r}")
        self.lumen = lumen
        self.friction = check_nonnegative("friction", friction)
        self.slip_length = None if slip_length is None else check_positive("slip_length", slip_length, "m")
        self.activation_distance = (None if activation_distance is None
                                    else check_positive("activation_distance", activation_distance, "m"))
        self.stiffness = None if stiffness is None else check_positive("stiffness", stiffness, "N/m^2")
        self.line_load = None if line_load is None else check_positive("line_load", line_load, "N/m")
        if stiffness is not None and line_load is not None:
            raise ValueError("give stiffness or line_load, not both")
        self.wall_radius = check_positive("wall_radius", wall_radius, "m")
        self.depth_fraction = check_positive("depth_fraction", depth_fraction)
        if samples_per_edge is not None and (isinstance(samples_per_edge, bool) or int(samples_per_edge) != samples_per_edge
                                             or samples_per_edge < 1):
            raise ValueError(f"samples_per_edge must be an integer >= 1, got {samples_per_edge!r}")
        self.samples_per_edge = None if samples_per_edge is None else int(samples_per_edge)
        self.check_start = bool(check_start)
        self.conservative = self.friction == 0.0
        self._model = None
        self._lag_pending = None
        self._origin_x = None
        self._trial_x = None

    # -- set-up (lazy: first uncaptured call) -------------------------------------------------
    def _setup(self, model) -> None:
        if self._model is model:
            return
        dev = model.device
        pts, faces, is_cap = self.lumen.warp_arrays(dev)
        p64 = pts.numpy().astype(np.float64)
        f = faces.numpy().reshape(-1, 3).astype(np.int32)
        cap = is_cap.numpy().astype(bool)
        wall = np.ascontiguousarray(f[~cap])
        if len(wall) == 0:
            raise ValueError("lumen has no wall faces (all faces are caps)")
        # the wall faces with their adjacency (inclusion–exclusion weights, pseudo-normals), host-built once
        self._wall, self._bvh, self._adjacency = wall_mesh(p64, wall, dev)
        self._extent = float(np.linalg.norm(p64.max(axis=0) - p64.min(axis=0)))
        radius = model.edge_radius_np
        rl = model.rest_length.numpy()
        rc = model.rod_count
        r_rod = np.array([radius[model.edge_slice(k)].max() for k in range(rc)])
        spacing = max_sample_spacing(radius, self.wall_radius, self.depth_fraction)
        if self.samples_per_edge is not None:
            per_edge = np.full(rc, self.samples_per_edge)
            # the swept-sphere guarantee needs neighbouring samples ≤ 2r apart on EVERY edge
            bad = np.flatnonzero(rl / self.samples_per_edge > 2.0 * radius * (1.0 + 1e-12))
            if len(bad):
                j = int(bad[0])
                raise ValueError(f"samples_per_edge = {self.samples_per_edge} spaces the samples of edge {j} "
                                 f"{rl[j] / self.samples_per_edge:.6g} m apart, more than 2r = {2 * radius[j]:.6g} m "
                                 f"(the no-tunnelling check needs overlapping sample spheres): use >= "
                                 f"{int(np.ceil(rl[j] / (2 * radius[j])))} (or leave it unset for the sampling rule); "
                                 f"{len(bad)} edge(s) affected")
            edge_samples = np.full(len(rl), self.samples_per_edge, dtype=np.int64)
        else:
            # the rule per edge: a short edge (the graded tip) needs fewer samples than the rod's
            # longest one, at the same spacing bound
            edge_samples = np.maximum(np.ceil(rl / spacing - 1e-9), 1).astype(np.int64)
            per_edge = np.array([int(edge_samples[model.edge_slice(k)].max()) for k in range(rc)])
        #: samples per edge (edge_count,); ``per_edge``: the largest per rod
        self.edge_samples = edge_samples
        self.per_edge = per_edge
        node, s, w, edge, rod = build_samples(model, edge_samples)
        self.sample_count = len(node)
        self._sample_rod = rod
        self._sample_node, self._sample_edge, self._sample_s_np = node, edge, s
        self.sample_node = wp.array(node, dtype=wp.int32, device=dev)
        self.sample_s = wp.array(s, dtype=f64, device=dev)
        self.sample_w = wp.array(w, dtype=f64, device=dev)
        self.sample_edge = wp.array(edge, dtype=wp.int32, device=dev)
        dhat = (np.full(rc, self.activation_distance) if self.activation_distance is not None
                else DEFAULT_ACTIVATION_FRACTION * r_rod)
        if self.stiffness is not None:
            kappa = np.full(rc, self.stiffness)
        elif self.line_load is not None:
            kappa = self.line_load / ((np.log(2.0) + 0.5) * dhat)  # −b'(ĝ/2) = κ ĝ (ln 2 + ½)
        else:
            kappa = DEFAULT_STIFFNESS_FACTOR * model.rod_line_stiffness_np / dhat  # local b/ℓ³ (rod.scales)
        eps = np.full(rc, self.slip_length) if self.slip_length is not None else SLIP_LENGTH_FRACTION * r_rod
        self.dhat_np, self.kappa_np, self.eps_np = dhat, kappa, eps
        self.rod_dhat = wp.array(dhat, dtype=f64, device=dev)
        self.rod_kappa = wp.array(kappa, dtype=f64, device=dev)
        self.rod_eps = wp.array(eps, dtype=f64, device=dev)
        self.lam = wp.zeros(self.sample_count, dtype=f64, device=dev)
        self.lag_normal = wp.zeros(self.sample_count, dtype=vec3, device=dev)
        self._clear = wp.zeros(self.sample_count, dtype=f64, device=dev)
        self._safe_move = wp.zeros(self.sample_count, dtype=f64, device=dev)
        self._near_clear = wp.zeros(self.sample_count, dtype=f64, device=dev)
        self._near_zero = wp.zeros(self.sample_count, dtype=f64, device=dev)
        # free balls (contact_ball_kernel): radius 0 = none until begin_relax takes them
        self._ball_center = wp.zeros(self.sample_count, dtype=vec3, device=dev)
        self._ball_radius = wp.zeros(self.sample_count, dtype=f64, device=dev)
        # each sample's last barrier evaluation (contact_eval_kernel): its point (NaN: none), result
        n = self.sample_count
        self._memo = (wp.array(np.full((n, 3), np.nan), dtype=vec3, device=dev), wp.zeros(n, dtype=wp.int32, device=dev),
                      wp.zeros(n, dtype=f64, device=dev), wp.zeros(n, dtype=vec3, device=dev),
                      wp.zeros(n, dtype=mat33, device=dev), wp.zeros(n, dtype=f64, device=dev))
        self._ball_center_old = wp.zeros(self.sample_count, dtype=vec3, device=dev)
        self._ball_radius_old = wp.zeros(self.sample_count, dtype=f64, device=dev)
        self._near_for = None
        self._ones = wp.ones(rc, dtype=wp.int32, device=dev)
        self._model = model

    def _reference(self, model, control):
        ref = getattr(control, "contact_reference", None)
        if ref is None or ref.shape[0] != model.node_count:
            raise ValueError("control has no contact_reference: make the control with model.control()")
        return ref

    def _launch_eval(self, model, state, control, grad, band, energy, energy_abs, active, parts, with_grad, hessian,
                     lag=0):
        launch(contact_eval_kernel, dim=self.sample_count,
                  inputs=[self._wall, state.x, self._reference(model, control),
                          self.sample_node, self.sample_s, self.sample_w, self.sample_edge, model.edge_rod,
                          model.edge_radius, model.node_dof, self.rod_dhat, self.rod_kappa, self.rod_eps, self.lam,
                          self.lag_normal, f64(self.friction), active, self._ball_center, self._ball_radius, parts,
                          with_grad, hessian, int(lag)],
                  outputs=[grad, band, energy, energy_abs, self._near_clear, *self._memo], device=model.device)
        if with_grad and parts % 2 == 1:
            self._near_for = state.x

    def _launch_lag(self, model, x, active) -> None:
        launch(contact_lag_kernel, dim=self.sample_count,
                  inputs=[self._wall, x, self.sample_node, self.sample_s,
                          self.sample_w, self.sample_edge, model.edge_rod, model.edge_radius, self.rod_dhat,
                          self.rod_kappa, active], outputs=[self.lam, self.lag_normal], device=model.device)

    def _flush_lag(self, model) -> None:
        """Take the friction lag that :meth:`begin_step` deferred, before anything else reads it."""
        pending, self._lag_pending = self._lag_pending, None
        if pending is not None:
            self._launch_lag(model, *pending)

    # -- Term contract ------------------------------------------------------------------------
    def evaluate(self, model, state, control, out, active, hessian=True):
        self._setup(model)
        pending = self._lag_pending
        fuse = pending is not None and pending[0] is state.x and pending[1] is active
        if fuse:
            self._lag_pending = None  # taken in the evaluation's own kernel, from its barrier
        else:
            self._flush_lag(model)
        self._launch_eval(model, state, control, out.grad, out.band, out.energy, out.energy_abs, active, 3, 1,
                          int(hessian), lag=int(fuse))

    def energy(self, model, state, control, energy, energy_abs, active):
        self._setup(model)
        self._flush_lag(model)
        self._launch_eval(model, state, control, energy, self._dummy_band(model), energy, energy_abs, active, 3, 0,
                          0)
        if self._trial_x is not None and state.x is self._trial_x:
            # the trial formed again after the step was rescaled (a retraction is not the straight
            # path): reject it if any sample's centerline crossed a wall on the way
            launch(contact_path_kernel, dim=self.sample_count,
                      inputs=[self._wall, self._origin_x, state.x, self.sample_node, self.sample_s,
                              self.sample_edge, model.edge_rod, model.edge_radius, self._safe_move, active],
                      outputs=[energy, energy_abs], device=model.device)

    def _near(self, model, state):
        """Clearances (capped at ĝ) of the samples at ``state`` from the last evaluate() on it, or
        zeros (every path then gets a full query)."""
        if self._near_for is not state.x:
            zero(self._near_zero)
            return self._near_zero
        return self._near_clear

    def _dummy_band(self, model):
        if getattr(self, "_band0", None) is None:
            self._band0 = wp.zeros((1, 1), dtype=f64, device=model.device)
        return self._band0

    def begin_increment(self, model, state, control) -> None:
        """Friction's reference: the incoming configuration, before the increment's base pose is
        applied, so that a rigid carry or a prescribed motion slides against friction."""
        self._setup(model)
        self._trial_x = None
        if not getattr(control, "contact_reference_fixed", False):
            wp.copy(self._reference(model, control), state.x)
        self._take_balls(model, state)  # for prepare's energy and the carry check (begin_relax again)

    def begin_relax(self, model, state, control) -> None:
        """Check the starting state; take every sample's free ball there (a ball about it in which
        no wall face comes within r + ĝ: the barrier is exactly 0 and a path is clear without a
        wall query, :func:`~warp_rods.terms.contact_kernels.contact_ball_kernel`; exact for any
        state, the balls only save queries while the samples stay in them)."""
        self._setup(model)
        self._trial_x = None
        if self.check_start:
            self.check_state(model, state)
        self._take_balls(model, state)
        self.begin_step(model, state, control, self._ones)

    def _take_balls(self, model, state) -> None:
        """Free balls at ``state`` for the samples not within half their ball's radius of its centre."""
        wp.copy(self._ball_center_old, self._ball_center)
        wp.copy(self._ball_radius_old, self._ball_radius)
        launch(contact_ball_kernel, dim=self.sample_count,
                  inputs=[self._wall, state.x, self.sample_node, self.sample_s, self.sample_edge, model.edge_rod,
                          model.edge_radius, self.rod_dhat, f64(BALL_MARGIN), self._ball_center_old,
                          self._ball_radius_old, BALL_WINDOW],
                  outputs=[self._ball_center, self._ball_radius], device=model.device)

    def begin_step(self, model, state, control, active) -> None:
        """Friction's lag (λ, n) at ``state``, deferred: the next :meth:`evaluate` on this same
        state (the solver's, right after) takes it inside its own kernel from the barrier it
        evaluates anyway (one wall query per sample instead of two); any other use of the lagged
        data first launches the lag at ``state`` (:meth:`_flush_lag`). Same values either way."""
        self._setup(model)
        if self.friction == 0.0:
            return
        self._lag_pending = (state.x, active)

    def limit_step(self, model, state, trial, control, limit, active) -> None:
        self._setup(model)
        self._origin_x = state.x
        self._trial_x = trial.x
        launch(contact_limit_kernel, dim=self.sample_count,
                  inputs=[self._wall, state.x, trial.x, self.sample_node, self.sample_s,
                          self.sample_edge, model.edge_rod, model.edge_radius, self.rod_dhat, self._near(model, state),
                          int(self._near_for is state.x), active, self._ball_center, self._ball_radius],
                  outputs=[limit, self._safe_move], device=model.device)

    def check_jump(self, model, before, after, control) -> None:
        """ValueError naming the rod, the node(s) the boundary conditions moved and their
        clearance, where the straight path before → after of a sample touches a wall (node 0 or a
        prescribed node jumping across a wall, which the checked carry did not cover)."""
        self._setup(model)
        dev = model.device
        if getattr(self, "_jump_limit", None) is None:
            self._jump_limit = wp.ones(model.rod_count, dtype=f64, device=dev)
        self._jump_limit.fill_(1.0)
        zero(self._near_zero)
        launch(contact_limit_kernel, dim=self.sample_count,
                  inputs=[self._wall, before.x, after.x, self.sample_node, self.sample_s,
                          self.sample_edge, model.edge_rod, model.edge_radius, self.rod_dhat, self._near_zero, 0,
                          self._ones, self._ball_center, self._ball_radius],
                  outputs=[self._jump_limit, self._safe_move], device=dev)
        self._trial_x = None  # the path check in energy() belongs to the solver's own trial only
        bad = np.flatnonzero(self._jump_limit.numpy() < 1.0)
        if len(bad) == 0:
            return
        rod = int(bad[0])
        x0, x1 = before.x.numpy(), after.x.numpy()
        sl = model.rod_slice(rod)
        moved = np.linalg.norm(x1[sl] - x0[sl], axis=1)
        g = self.sample_clearance(model, after)
        node_sample = {int(n): k for k, n in enumerate(self._sample_node) if self._sample_s_np[k] == 0.0}
        parts = [f"node {j} moved {moved[j]:.6g} m to clearance {g[node_sample[sl.start + j]]:.6g} m"
                 for j in np.flatnonzero(moved > 0.0)]
        raise ValueError(f"rod {rod}: the boundary conditions of this increment (node 0 on the moved base, "
                         f"prescribed nodes) move its surface across the lumen's wall, where the rigid carry "
                         f"was skipped because it would cross the wall: {'; '.join(parts)}. Move the base or "
                         f"the prescribed nodes in smaller increments along the lumen")

    # -- diagnostics (host side) -----------------------------------------------------------------
    def sample_clearance(self, model, state) -> np.ndarray:
        """Signed clearance g = d − r of every sample [m], d the distance to the nearest wall face;
        negative beyond the wall. A point that left the lumen through an opening (beyond a cap,
        nearest to the opening's rim) counts as on the lumen side: g = d − r > 0
        (:func:`~warp_rods.terms.contact_ccd.signed_clearance_kernel`; a rod may pass through an
        opening). :meth:`warp_rods.vessels.Lumen.query` differs there: its clearance is the wall
        distance without r, signed by the capped surface, so the same point is outside (< 0)."""
        self._setup(model)
        launch(signed_clearance_kernel, dim=self.sample_count,
                  inputs=[self._wall, state.x, self.sample_node,
                          self.sample_s, self.sample_edge, model.edge_radius, f64(10.0 * self._extent + 1.0)],
                  outputs=[self._clear], device=model.device)
        return self._clear.numpy().copy()

    def sample_points(self, model, state) -> np.ndarray:
        """Positions of the sample points [m], (sample_count, 3)."""
        self._setup(model)
        x = state.x.numpy()
        lay = getattr(self, "_sample_layout", None)
        if lay is None:
            # (node, next node, 1 − s, s) per sample, made once: this runs twice per navigation increment
            s = self._sample_s_np[:, None]
            lay = self._sample_layout = (self._sample_node, np.minimum(self._sample_node + 1, model.node_count - 1),
                                         1.0 - s, s)
        node, nxt, one_minus_s, s = lay
        return x[node] * one_minus_s + x[nxt] * s

    def min_clearance(self, model, state) -> float:
        """Smallest signed clearance of any sample [m]."""
        return float(np.min(self.sample_clearance(model, state)))

    def max_penetration(self, model, state) -> float:
        """Largest depth of the rod surface beyond the wall at any sample [m] (0 when all are inside)."""
        return max(0.0, -self.min_clearance(model, state))

    def active_contacts(self, model, state) -> int:
        """Number of samples inside the activation band (0 < g < ĝ)."""
        g = self.sample_clearance(model, state)
        return int(np.count_nonzero((g > 0.0) & (g < self.dhat_np[self._sample_rod])))

    def check_state(self, model, state) -> None:
        """ValueError naming the first sample whose surface is not strictly inside the lumen."""
        g = self.sample_clearance(model, state)
        bad = np.flatnonzero(~(g > 0.0))
        if len(bad) == 0:
            return
        k = int(bad[0])
        node, s = int(self._sample_node[k]), float(self._sample_s_np[k])
        where = (f"node {node}" if s == 0.0 else
                 f"the point at s = {s:.3f} of edge {int(self._sample_edge[k])} (node {node} to node {node + 1})")
        nodes = bad[self._sample_s_np[bad] == 0.0]
        first_node = ""
        if s != 0.0 and len(nodes):
            j = int(nodes[0])
            first_node = f"; first offending node: node {int(self._sample_node[j])}, clearance {g[j]:.6g} m"
        raise ValueError(f"rod {int(self._sample_rod[k])} starts outside the lumen or intersecting its wall: "
                         f"{where} has clearance {g[k]:.6g} m (surface distance to the wall; must be > 0)"
                         f"{first_node}; {len(bad)} sample(s) offending")

    def wall_force(self, model, state, control) -> np.ndarray:
        """The wall's total force on the rod at every node [N], (node_count, 3): normal + friction,
        the sum of :meth:`contact_forces`' two parts, from one evaluation (friction's lag at
        ``state`` taken in the same kernel)."""
        self._setup(model)
        dev = model.device
        if getattr(self, "_force_buffers", None) is None:
            self._force_buffers = (wp.zeros(model.dof_count, dtype=f64, device=dev),
                                   wp.zeros(model.rod_count, dtype=f64, device=dev),
                                   wp.zeros(model.rod_count, dtype=f64, device=dev), model.node_dof.numpy().copy())
        grad, e, e2, nd = self._force_buffers
        zero(grad)
        self._flush_lag(model)
        self._launch_eval(model, state, control, grad, self._dummy_band(model), e, e2, self._ones, 3, 1, 0,
                          lag=int(self.friction > 0.0))
        g = grad.numpy()
        return -np.stack([g[nd], g[nd + 1], g[nd + 2]], axis=1)

    def contact_forces(self, model, state, control) -> tuple[np.ndarray, np.ndarray]:
        """Forces of the wall on the rod at every node [N], (node_count, 3) each: (normal, friction),
        = −∂E_barrier/∂x and −∂D/∂x with the friction data lagged at ``state``."""
        self._setup(model)
        dev = model.device
        grad = wp.zeros(model.dof_count, dtype=f64, device=dev)
        e = wp.zeros(model.rod_count, dtype=f64, device=dev)
        e2 = wp.zeros(model.rod_count, dtype=f64, device=dev)
        if self.friction > 0.0:
            self._flush_lag(model)
            self._launch_lag(model, state.x, self._ones)
        nd = model.node_dof.numpy()
        out = []
        for parts in (1, 2):
            zero(grad)
            if parts == 1 or self.friction > 0.0:
                self._launch_eval(model, state, control, grad, self._dummy_band(model), e, e2, self._ones, parts, 1, 0)
            g = grad.numpy()
            out.append(-np.stack([g[nd], g[nd + 1], g[nd + 2]], axis=1))
        return out[0], out[1]

"""Model / State / Control for batches of discrete elastic rods.

* :class:`Model`: the device arrays that do not change during a solve, built by
  :class:`warp_rods.rod.builder.RodBuilder` (indices from :mod:`warp_rods.rod.topology`).
* :meth:`Model.state` makes a :class:`State` (node positions, twist angles, reference frames).
* :meth:`Model.control` makes a :class:`Control`: the time-varying inputs (applied field, base pose).

Degrees of freedom of rod r with N edges, interleaved so that every stencil is a contiguous block:
``[x_0 (3), θ_0, x_1 (3), θ_1, …, θ_{N-1}, x_N (3)]`` (4N+3 DOFs), rods concatenated.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .._types import f64, vec3
from .frames import transport
from .scales import rod_scales
from .topology import NODE_CLAMP, NODE_END, NODE_INTERIOR, Topology  # noqa: F401 (NODE_*: re-exported)
from .control import Control  # noqa: F401 (re-exported: model.control() makes one)
from .launch import launch

wp.set_module_options({"enable_backward": False})

class Model:
    """Everything that stays fixed during a solve, as device arrays (float64).

    Per-node arrays (``node_count``): ``node_rod``, ``node_dof`` (first of its 3 DOFs),
    ``node_kind`` (NODE_END/INTERIOR/CLAMP), ``voronoi_length`` [m] (bend–twist integration
    length; half an edge at the clamp), ``bend_twist_stiffness`` (E·I1, E·I2, G·J averaged over
    the adjacent edges [N·m²]), ``rest_strain`` (κ̄1, κ̄2 [dimensionless, integrated], τ̄ [rad]),
    ``node_mass`` [kg].
    Per-edge arrays (``edge_count``): ``edge_rod``, ``edge_dof`` (θ DOF), ``rest_length`` [m],
    ``stretch_stiffness`` E·A [N], ``magnetization`` [A/m] (material frame), ``volume`` [m³],
    ``edge_radius`` [m] (contact radius: the circle's radius, a rectangle's half-diagonal).
    Per-rod arrays (``rod_count``): ``rod_node_start``, ``rod_edge_start``, ``rod_dof_start``,
    ``rod_segments``, ``rod_length`` [m], ``rod_force_scale`` E·I/L² [N], ``rod_moment_scale``
    E·I/L [N·m] (E·I the smallest bending stiffness of the rod: its reference scales),
    ``rod_stiffness_ratio`` E·A·L²/(E·I), ``rod_energy_scale`` [J] (the softest run's b/ℓ: the
    Newton-decrement test's unit); on the host ``rod_floor_np`` [1/m], ``edge_line_stiffness_np``
    (per edge b/ℓ³ [N/m²]) and its per-rod maximum ``rod_line_stiffness_np`` (the contact term's
    default barrier stiffness, :mod:`warp_rods.rod.scales`).
    Per-DOF: ``dof_fixed`` (1 where the clamp or a pin fixes the DOF), ``dof_rod``,
    ``dof_scale`` (the residual's divisor: local force scale b/ℓ² [N] per position DOF, moment
    scale G·J/ℓ_t [N·m] per twist DOF, :mod:`warp_rods.rod.scales`), ``dof_damping`` (the implicit
    solver's diagonal metric: b·h̄/ℓ⁴ [N/m] per position, G·J·h/ℓ_t² [N·m] per twist).
    Index maps (:mod:`warp_rods.rod.topology`): ``edge_node`` (first node of each edge), ``node_edge``
    (edge starting at each node, −1 at a rod's last node); ``topology`` holds them all on the host.
    Per rod on the host: ``rods`` (the builder's :class:`~warp_rods.rod.builder.RodSpec` records),
    :meth:`section`, :meth:`pinned_nodes`, :meth:`is_clamped`.
    """

    def __init__(self, rods: list, gravity: np.ndarray | None, device: str):
        self.device = device
        self.gravity = gravity
        self.rod_count = len(rods)
        self.rods = tuple(rods)
        topo = Topology.build([r.segments for r in rods], [r.clamped for r in rods])
        self.topology = topo
        seg = topo.segments
        self.rod_segments_np = seg
        node_start, edge_start, dof_start = topo.node_start, topo.edge_start, topo.dof_start
        self._node_start_np, self._edge_start_np = node_start, edge_start
        self.node_count = topo.node_count
        self.edge_count = topo.edge_count
        self.dof_count = topo.dof_count
        self.max_segments = int(seg.max())
        node_rod, edge_rod, node_local = topo.node_rod, topo.edge_rod, topo.node_local
        node_dof, edge_dof = topo.node_dof, topo.edge_dof

        cat = np.concatenate
        rest_len = cat([np.linalg.norm(np.diff(r.rest_positions, axis=0), axis=1) for r in rods])
        stretch = cat([r.stretch for r in rods])
        bend = cat([r.bend for r in rods])
        twist = cat([r.twist for r in rods])
        mpl = cat([r.mass_per_length for r in rods])
        ipl = cat([r.polar_inertia_per_length for r in rods])
        area = cat([r.area for r in rods])
        radius = cat([r.radius for r in rods])
        mag = cat([r.magnetization for r in rods])
        clamped = np.array([r.clamped for r in rods])

        # Node quantities from the adjacent edges.
        kind = topo.node_kind
        vor = np.zeros(self.node_count)
        stiff = np.zeros((self.node_count, 3))
        mass = np.zeros(self.node_count)
        inertia = np.zeros(self.edge_count)
        for r, spec in enumerate(rods):
            ns, es, n = node_start[r], edge_start[r], spec.segments
            le = rest_len[es : es + n]
            b = np.column_stack([bend[es : es + n], twist[es : es + n]])
            vor[ns + 1 : ns + n] = 0.5 * (le[:-1] + le[1:])
            stiff[ns + 1 : ns + n] = 0.5 * (b[:-1] + b[1:])
            if spec.clamped:
                vor[ns] = 0.5 * le[0]  # the clamp is a virtual edge of zero length at s = 0
                stiff[ns] = b[0]
            m_edge = mpl[es : es + n] * le
            mass[ns : ns + n] += 0.5 * m_edge
            mass[ns + 1 : ns + n + 1] += 0.5 * m_edge
            inertia[es : es + n] = ipl[es : es + n] * le
        fixed = np.zeros(self.dof_count, dtype=np.int32)
        for r, spec in enumerate(rods):
            pins = set(spec.pinned)
            if spec.clamped:
                pins.add(0)
            for k in pins:
                d = dof_start[r] + 4 * k
                fixed[d : d + 3] = 1
        self.dof_fixed_np = fixed

        ei_min = np.array([min(r.bend[:, 0].min(), r.bend[:, 1].min()) for r in rods])
        lengths = np.array([r.length for r in rods])
        ea = np.array([r.stretch.max() for r in rods])
        self.rod_length_np = lengths
        self.rod_stiffness_ratio_np = ea * lengths**2 / ei_min
        self.rod_clamped_np = clamped
        h = lengths / seg

        # Per-DOF scales from the local stiffness over its run (warp_rods.rod.scales): residual
        # divisors, the implicit solver's damping metric, the round-off floor, the barrier's line
        # stiffness. A uniform rod gets E·I/L², E·I/L, E·I·h/L⁴, G·J·h/L² as before.
        dof_scale = np.ones(self.dof_count)
        dof_damping = np.ones(self.dof_count)
        floor = np.zeros(self.rod_count)
        line = np.zeros(self.rod_count)
        energy = np.zeros(self.rod_count)
        edge_line = np.zeros(self.edge_count)
        for r, spec in enumerate(rods):
            es, n, d0 = edge_start[r], spec.segments, dof_start[r]
            sc = rod_scales(spec.bend, spec.twist, spec.stretch, rest_len[es : es + n], spec.length, h[r])
            dof_scale[d0 : d0 + 4 * n + 3] = np.repeat(sc["force"], 4)[: 4 * n + 3]
            dof_scale[d0 + 3 : d0 + 4 * n : 4] = sc["moment"]
            dof_damping[d0 : d0 + 4 * n + 3] = np.repeat(sc["damping_position"], 4)[: 4 * n + 3]
            dof_damping[d0 + 3 : d0 + 4 * n : 4] = sc["damping_twist"]
            floor[r], line[r], energy[r] = sc["floor"], sc["line_stiffness"], sc["energy"]
            edge_line[es : es + n] = sc["edge_line_stiffness"]
        self.dof_scale_np = dof_scale
        self.dof_damping_np = dof_damping
        self.edge_line_stiffness_np = edge_line
        self.rod_floor_np = floor
        self.rod_line_stiffness_np = line

        dev = device
        self.rod_node_start = wp.array(node_start, dtype=wp.int32, device=dev)
        self.rod_edge_start = wp.array(edge_start, dtype=wp.int32, device=dev)
        self.rod_dof_start = wp.array(dof_start, dtype=wp.int32, device=dev)
        self.rod_segments = wp.array(seg, dtype=wp.int32, device=dev)
        self.rod_length = wp.array(lengths, dtype=f64, device=dev)
        # the rod's reference scales (softest edge over the whole length): E·I_min/L², E·I_min/L
        self.rod_force_scale = wp.array(ei_min / lengths**2, dtype=f64, device=dev)
        self.rod_moment_scale = wp.array(ei_min / lengths, dtype=f64, device=dev)
        self.rod_stiffness_ratio = wp.array(self.rod_stiffness_ratio_np, dtype=f64, device=dev)
        self.dof_scale = wp.array(dof_scale, dtype=f64, device=dev)
        self.rod_energy_scale = wp.array(energy, dtype=f64, device=dev)
        # Diagonal "damping" metric of the implicit pseudo-time stepping, from bending and twist
        # only, so the step never depends on E·A. Both scale with h like a lumped mass: relative
        # to the Hessian's softest modes of each run, b·h̄/ℓ⁴ and G·J·h/ℓ², μ then means the same at
        # every N (an E·I/(L²h) metric damped the global modes N² times more at large N, and the
        # iteration count grew with N).
        self.dof_damping = wp.array(dof_damping, dtype=f64, device=dev)
        self.rod_clamped = wp.array(clamped.astype(np.int32), dtype=wp.int32, device=dev)

        self.node_rod = wp.array(node_rod, dtype=wp.int32, device=dev)
        self.edge_rod = wp.array(edge_rod, dtype=wp.int32, device=dev)
        self.node_local = wp.array(node_local.astype(np.int32), dtype=wp.int32, device=dev)
        self.node_dof = wp.array(node_dof, dtype=wp.int32, device=dev)
        self.edge_dof = wp.array(edge_dof, dtype=wp.int32, device=dev)
        # explicit edge ↔ node maps (instead of writing e + rod / n − rod in every kernel)
        self.edge_node = wp.array(topo.edge_node, dtype=wp.int32, device=dev)
        self.node_edge = wp.array(topo.node_edge, dtype=wp.int32, device=dev)
        self.dof_rod = wp.array(topo.dof_rod, dtype=wp.int32, device=dev)
        self.node_kind_np = kind
        self.node_kind = wp.array(kind, dtype=wp.int32, device=dev)
        self.voronoi_length = wp.array(vor, dtype=f64, device=dev)
        self.bend_twist_stiffness = wp.array(stiff, dtype=vec3, device=dev)
        self.node_mass = wp.array(mass, dtype=f64, device=dev)
        self.edge_inertia = wp.array(inertia, dtype=f64, device=dev)
        self.rest_length = wp.array(rest_len, dtype=f64, device=dev)
        self.stretch_stiffness = wp.array(stretch, dtype=f64, device=dev)
        self.magnetization_np = mag
        self.magnetization = wp.array(mag, dtype=vec3, device=dev)
        self.volume = wp.array(area * rest_len, dtype=f64, device=dev)
        self.edge_radius_np = radius
        self.edge_radius = wp.array(radius, dtype=f64, device=dev)
        self.dof_fixed = wp.array(fixed, dtype=wp.int32, device=dev)
        self.has_magnetization = bool(np.any(mag != 0.0))
        self.rest_strain = wp.zeros(self.node_count, dtype=vec3, device=dev)

        # Rest state: reference frames by space-parallel transport from the clamp frame, θ the
        # angle from reference to material d1 (so the reference twist is zero at rest).
        x = cat([r.rest_positions for r in rods])
        t = np.empty((self.edge_count, 3))
        a1 = np.empty((self.edge_count, 3))
        theta = np.empty(self.edge_count)
        for r, spec in enumerate(rods):
            es, n = edge_start[r], spec.segments
            ns = node_start[r]
            tt = np.diff(x[ns : ns + n + 1], axis=0)
            tt /= np.linalg.norm(tt, axis=1)[:, None]
            if spec.rest_twist == 0.0 and np.all(tt == spec.base_frame[:, 2]) and np.all(spec.rest_d1 == spec.base_frame[:, 0]):
                # straight along the base tangent: transport is the identity, θ = 0
                t[es : es + n], a1[es : es + n], theta[es : es + n] = tt, spec.base_frame[:, 0], 0.0
                continue
            prev_t, prev_a = spec.base_frame[:, 2], spec.base_frame[:, 0]
            for j in range(n):
                a = transport(prev_t, tt[j], prev_a)
                a -= tt[j] * np.dot(a, tt[j])
                a /= np.linalg.norm(a)
                t[es + j], a1[es + j] = tt[j], a
                a2 = np.cross(tt[j], a)
                d1 = spec.rest_d1[j]
                theta[es + j] = math.atan2(np.dot(d1, a2), np.dot(d1, a)) + spec.rest_twist * (j + 0.5) * h[r]
                prev_t, prev_a = tt[j], a
        self._rest = dict(x=x, t=t, a1=a1, theta=theta)
        self.base_position_np = np.array([r.rest_positions[0] for r in rods])
        self.base_frame_np = np.array([r.base_frame for r in rods])

        from ..terms.bend_twist import compute_strains  # terms never import this module back

        rest_state = self.state()
        compute_strains(self, rest_state, self.control(), self.rest_strain)

    # -- factories ------------------------------------------------------------------------
    def state(self) -> State:
        """A new :class:`State` at the rest configuration."""
        return State(self)

    def control(self, field=None) -> Control:
        """A new :class:`Control` at the rest base pose, with applied ``field`` (or none)."""
        return Control(self, field)

    # -- per-rod data -------------------------------------------------------------------
    def section(self, rod: int):
        """The cross-section of ``rod`` (a CircularSection or RectangularSection; a tuple of one
        per edge where the builder was given per-edge sections)."""
        return self.rods[rod].section

    def pinned_nodes(self, rod: int) -> tuple[int, ...]:
        """Node indices of ``rod`` whose positions are pinned (the clamp's node 0 not included)."""
        return tuple(self.rods[rod].pinned)

    def is_clamped(self, rod: int) -> bool:
        return bool(self.rods[rod].clamped)

    @property
    def _specs(self):
        """Deprecated alias of :attr:`rods` (kept for code written against the old layout)."""
        return self.rods

    # -- helpers --------------------------------------------------------------------------
    def rod_slice(self, rod: int) -> slice:
        """Node range of ``rod`` in the per-node arrays (host-side offsets: no device copy)."""
        s = int(self._node_start_np[rod])
        return slice(s, s + int(self.rod_segments_np[rod]) + 1)

    def edge_slice(self, rod: int) -> slice:
        """Edge range of ``rod`` in the per-edge arrays."""
        s = int(self._edge_start_np[rod])
        return slice(s, s + int(self.rod_segments_np[rod]))


@wp.kernel
def _assign_state_kernel(
    x: wp.array(dtype=vec3), theta: wp.array(dtype=f64), tangent: wp.array(dtype=vec3), ref_d1: wp.array(dtype=vec3),
    ref_twist: wp.array(dtype=f64), v: wp.array(dtype=vec3), theta_dot: wp.array(dtype=f64),
    base_position: wp.array(dtype=vec3), base_d1: wp.array(dtype=vec3), base_tangent: wp.array(dtype=vec3),
    # outputs
    x_o: wp.array(dtype=vec3), theta_o: wp.array(dtype=f64), tangent_o: wp.array(dtype=vec3),
    ref_d1_o: wp.array(dtype=vec3), ref_twist_o: wp.array(dtype=f64), v_o: wp.array(dtype=vec3),
    theta_dot_o: wp.array(dtype=f64), base_position_o: wp.array(dtype=vec3), base_d1_o: wp.array(dtype=vec3),
    base_tangent_o: wp.array(dtype=vec3),
):
    """Every State array copied by one launch (thread i: node i, edge i, rod i where they exist)."""
    i = wp.tid()
    if i < x.shape[0]:
        x_o[i] = x[i]
        ref_twist_o[i] = ref_twist[i]
        v_o[i] = v[i]
    if i < theta.shape[0]:
        theta_o[i] = theta[i]
        tangent_o[i] = tangent[i]
        ref_d1_o[i] = ref_d1[i]
        theta_dot_o[i] = theta_dot[i]
    if i < base_d1.shape[0]:
        base_position_o[i] = base_position[i]
        base_d1_o[i] = base_d1[i]
        base_tangent_o[i] = base_tangent[i]


class State:
    """Configuration of all rods.

    Attributes:
        x: node positions [m], shape (node_count,), vec3d, world frame.
        theta: twist angle of each edge's material frame from its reference frame [rad], (edge_count,).
        tangent: unit edge tangents, (edge_count,), vec3d (derived from x, kept for transport).
        ref_d1: reference director a1 of each edge (unit, ⟂ tangent), (edge_count,), vec3d.
        ref_twist: reference twist at each node [rad], (node_count,) (at the clamp: from the clamp frame).
        v: node velocities [m/s]; theta_dot: twist rates [rad/s] (reserved for dynamics; the
            relaxation solvers keep their own velocities).
        base_position, base_d1, base_tangent: the base pose (per rod) this configuration belongs
            to; when a solver finds the control's base pose elsewhere, it carries the whole clamped
            rod rigidly to it first (the warm start of a moved base) and records the new pose.
    """

    def __init__(self, model: Model):
        dev = model.device
        r = model._rest
        self.x = wp.array(r["x"], dtype=vec3, device=dev)
        self.theta = wp.array(r["theta"], dtype=f64, device=dev)
        self.tangent = wp.array(r["t"], dtype=vec3, device=dev)
        self.ref_d1 = wp.array(r["a1"], dtype=vec3, device=dev)
        self.ref_twist = wp.zeros(model.node_count, dtype=f64, device=dev)
        self.v = wp.zeros(model.node_count, dtype=vec3, device=dev)
        self.theta_dot = wp.zeros(model.edge_count, dtype=f64, device=dev)
        frames = model.base_frame_np
        self.base_position = wp.array(model.base_position_np, dtype=vec3, device=dev)
        self.base_d1 = wp.array(frames[:, :, 0], dtype=vec3, device=dev)
        self.base_tangent = wp.array(frames[:, :, 2], dtype=vec3, device=dev)

    _FIELDS = ("x", "theta", "tangent", "ref_d1", "ref_twist", "v", "theta_dot", "base_position", "base_d1",
               "base_tangent")

    def assign(self, other: State) -> None:
        """Copy ``other`` into this state (one kernel launch, no allocation: ten ``wp.copy`` calls
        cost ~0.4 ms of Python per assign, a fifth of a whole N = 100 solve)."""
        src = [getattr(other, name) for name in self._FIELDS]
        dst = [getattr(self, name) for name in self._FIELDS]
        launch(_assign_state_kernel, dim=max(self.x.shape[0], self.theta.shape[0], self.base_d1.shape[0]),
                  inputs=src, outputs=dst, device=self.x.device)

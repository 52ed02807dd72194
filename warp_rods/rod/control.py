"""Control: the inputs that may change between (or during) relaxations without touching the Model."""

from __future__ import annotations

import numpy as np
import warp as wp

from .._types import vec3
from .frames import check_frame
from ..validation import check_finite


class Control:
    """Time-varying inputs: the applied field, the base pose (prescribed base motion) and the
    boundary conditions (which DOFs are fixed, where prescribed nodes sit).

    Everything here is data the solvers read at every step, written in place by the setters, so
    changing it between relaxations (a moving base, a pin placed or released) never changes the
    Model and never invalidates a captured solver graph.

    Attributes:
        field: a field object (e.g. :class:`warp_rods.fields.UniformField`) or None.
        base_position: position of s = 0 per rod [m], (rod_count,), vec3d.
        base_d1, base_tangent: clamp frame d1 and t per rod (unit, world frame).
        dof_fixed: 1 where a DOF is held (dof_count,), int32; starts as the model's (clamp and pins).
        node_prescribed: 1 where a node is put at ``prescribed_x`` [m] before relaxing (node_count,).
        contact_reference: friction reference configuration, node positions [m], (node_count,),
            vec3d: contact friction measures tangential slip from here. Snapshot of the incoming
            state at every relax (before the base pose is applied: the start of the increment)
            unless fixed with :meth:`set_contact_reference`.
        contact_reference_fixed: True after :meth:`set_contact_reference` (no snapshot).
    """

    def __init__(self, model, field=None):
        dev = model.device
        self.field = field
        self._rod_nodes = model.rod_slice
        self._rod_dof_start = model.topology.dof_start
        self._clamped = model.rod_clamped_np
        self._segments = model.rod_segments_np
        self._fixed_np = model.dof_fixed_np.copy()
        self._prescribed_np = np.zeros(model.node_count, dtype=np.int32)
        self._prescribed_x_np = np.zeros((model.node_count, 3))
        self.dof_fixed = wp.array(self._fixed_np, dtype=wp.int32, device=dev)
        self.node_prescribed = wp.array(self._prescribed_np, dtype=wp.int32, device=dev)
        self.prescribed_x = wp.zeros(model.node_count, dtype=vec3, device=dev)
        frames = model.base_frame_np
        self.base_position = wp.array(model.base_position_np, dtype=vec3, device=dev)
        self.base_d1 = wp.array(frames[:, :, 0], dtype=vec3, device=dev)
        self.base_tangent = wp.array(frames[:, :, 2], dtype=vec3, device=dev)
        self.contact_reference = wp.array(model._rest["x"], dtype=vec3, device=dev)
        self.contact_reference_fixed = False
        if field is not None and getattr(field, "rod_count", model.rod_count) != model.rod_count:
            raise ValueError(f"field has {field.rod_count} rods, the model has {model.rod_count}")
        fdev = getattr(field, "device", None)
        if field is not None and fdev is not None:
            try:
                same = str(wp.get_device(fdev)) == str(wp.get_device(dev))
            except Exception:  # an unknown or unavailable device name
                same = False
            if not same:
                raise ValueError(f"field is on device {str(fdev)!r} but the model is on {dev!r}: "
                                 "create the field with device=model.device")

    def set_base_pose(self, position, frame) -> None:
        """Set the base pose of every rod: ``position`` (rod_count, 3) [m], ``frame`` (rod_count, 3, 3)
        columns (d1, d2, t). Clamped rods follow it (prescribed base motion); unclamped rods ignore it."""
        pos = np.asarray(position, dtype=float).reshape(-1, 3)
        fr = np.asarray(frame, dtype=float).reshape(-1, 3, 3)
        n = self.base_position.shape[0]
        if len(pos) != n or len(fr) != n:
            raise ValueError(f"set_base_pose needs one position and one frame per rod ({n}), "
                             f"got {len(pos)} positions and {len(fr)} frames")
        check_finite("position", pos)
        for f in fr:
            check_frame("frame", f)
        self.base_position.assign(pos)
        self.base_d1.assign(np.ascontiguousarray(fr[:, :, 0]))
        self.base_tangent.assign(np.ascontiguousarray(fr[:, :, 2]))

    def set_contact_reference(self, positions=None) -> None:
        """Fix the friction reference configuration to node ``positions`` [m], (node_count, 3); None
        returns to the default (the starting state of each relax is the reference)."""
        if positions is None:
            self.contact_reference_fixed = False
            return
        pos = np.asarray(positions, dtype=float)
        n = self.contact_reference.shape[0]
        if pos.shape != (n, 3):
            raise ValueError(f"positions must have shape ({n}, 3) (node_count, 3) in m, got {pos.shape}")
        check_finite("positions", pos)
        self.contact_reference.assign(pos)
        self.contact_reference_fixed = True

    # -- boundary conditions ------------------------------------------------------------------
    def set_pinned(self, rod: int, nodes, positions=None) -> None:
        """Pin exactly ``nodes`` of ``rod`` (node indices 0…N; a clamped rod's node 0 stays fixed).

        ``positions`` (len(nodes), 3) [m]: where the pinned nodes are put before each relaxation
        (prescribed values); None holds them wherever the state has them. Replaces the rod's
        previous pins; ``set_pinned(rod, [])`` releases them all.
        """
        rod = self._check_rod(rod)
        n = int(self._segments[rod])
        nodes = [int(k) for k in nodes]
        for k in nodes:
            if not 0 <= k <= n:
                raise ValueError(f"pinned nodes of rod {rod} must be node indices in [0, {n}], got {k}")
        sl = self._rod_nodes(rod)
        d0 = int(self._rod_dof_start[rod])
        fixed = np.zeros(4 * n + 3, dtype=np.int32)
        held = set(nodes) | ({0} if self._clamped[rod] else set())
        for k in held:
            fixed[4 * k : 4 * k + 3] = 1
        self._fixed_np[d0 : d0 + 4 * n + 3] = fixed
        self._prescribed_np[sl] = 0
        if positions is not None:
            pos = np.asarray(positions, dtype=float)
            if pos.shape != (len(nodes), 3):
                raise ValueError(f"positions must have shape ({len(nodes)}, 3) [m] (one per pinned node), "
                                 f"got {pos.shape}")
            check_finite("positions", pos)
            for k, p in zip(nodes, pos):
                self._prescribed_np[sl.start + k] = 1
                self._prescribed_x_np[sl.start + k] = p
        self.dof_fixed.assign(self._fixed_np)
        self.node_prescribed.assign(self._prescribed_np)
        self.prescribed_x.assign(self._prescribed_x_np)

    def pinned_nodes(self, rod: int) -> tuple[int, ...]:
        """Nodes of ``rod`` whose positions are held now (a clamped rod's node 0 included)."""
        rod = self._check_rod(rod)
        d0 = int(self._rod_dof_start[rod])
        n = int(self._segments[rod])
        return tuple(k for k in range(n + 1) if self._fixed_np[d0 + 4 * k])

    @property
    def dof_fixed_np(self) -> np.ndarray:
        """Host copy of :attr:`dof_fixed`."""
        return self._fixed_np.copy()

    def _check_rod(self, rod) -> int:
        rc = len(self._segments)
        if isinstance(rod, bool) or not isinstance(rod, (int, np.integer)) or not 0 <= int(rod) < rc:
            raise ValueError(f"rod must be an index in [0, {rc - 1}], got {rod!r}")
        return int(rod)


__all__ = ["Control"]

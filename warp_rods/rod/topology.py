"""Topology of a batch of rods: node kinds, the DOF layout and the edge ↔ node index maps.

Rod r has N_r edges and N_r + 1 nodes; rods are concatenated. Degrees of freedom of one rod,
interleaved so that every stencil is a contiguous block::

    [x_0 (3), θ_0, x_1 (3), θ_1, …, θ_{N-1}, x_N (3)]      (4N + 3 DOFs)

Edge e of rod r runs from node ``edge_node[e]`` to ``edge_node[e] + 1``; node n starts edge
``node_edge[n]`` (−1 at a rod's last node). Kernels read these arrays instead of re-deriving
the rule (e + r, n − r) in place. Pure NumPy and constants: every module may import this one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Node kinds for the bend–twist stencil.
NODE_END = 0  # no bend–twist energy (free end, or first node of an unclamped rod)
NODE_INTERIOR = 1  # between two edges
NODE_CLAMP = 2  # first node of a clamped rod: bends against the clamp frame at s = 0

#: DOFs per node position, and the stride of one (x, θ) pair in a rod's DOF block.
POSITION_DOFS = 3
DOF_STRIDE = 4


def rod_dof_count(segments) -> np.ndarray:
    """DOFs of a rod with ``segments`` edges: 4N + 3."""
    return DOF_STRIDE * np.asarray(segments) + POSITION_DOFS


@dataclass(frozen=True)
class Topology:
    """Index arrays of a batch (host NumPy, int32; the Model uploads them).

    Per rod: ``segments``, ``node_start``, ``edge_start``, ``dof_start``. Per node: ``node_rod``,
    ``node_local`` (index within its rod), ``node_dof`` (first of its 3 position DOFs),
    ``node_edge`` (the edge it starts, −1 at a rod's last node), ``node_kind``. Per edge:
    ``edge_rod``, ``edge_dof`` (its θ DOF), ``edge_node`` (its first node). Per DOF: ``dof_rod``.
    """

    segments: np.ndarray
    node_start: np.ndarray
    edge_start: np.ndarray
    dof_start: np.ndarray
    node_rod: np.ndarray
    node_local: np.ndarray
    node_dof: np.ndarray
    node_edge: np.ndarray
    node_kind: np.ndarray
    edge_rod: np.ndarray
    edge_dof: np.ndarray
    edge_node: np.ndarray
    dof_rod: np.ndarray

    @property
    def rod_count(self) -> int:
        return len(self.segments)

    @property
    def node_count(self) -> int:
        return len(self.node_rod)

    @property
    def edge_count(self) -> int:
        return len(self.edge_rod)

    @property
    def dof_count(self) -> int:
        return len(self.dof_rod)

    @staticmethod
    def build(segments, clamped) -> Topology:
        """Topology of rods with ``segments`` edges each; ``clamped`` (per rod) sets node 0's kind."""
        seg = np.asarray(segments, dtype=np.int32)
        clamped = np.asarray(clamped, dtype=bool)
        rc = len(seg)
        i32 = np.int32
        node_start = np.concatenate([[0], np.cumsum(seg + 1)[:-1]]).astype(i32)
        edge_start = np.concatenate([[0], np.cumsum(seg)[:-1]]).astype(i32)
        dof_start = np.concatenate([[0], np.cumsum(rod_dof_count(seg))[:-1]]).astype(i32)
        node_rod = np.repeat(np.arange(rc, dtype=i32), seg + 1)
        edge_rod = np.repeat(np.arange(rc, dtype=i32), seg)
        node_count, edge_count = int(np.sum(seg + 1)), int(np.sum(seg))
        node_local = (np.arange(node_count) - node_start[node_rod]).astype(i32)
        edge_local = np.arange(edge_count) - edge_start[edge_rod]
        node_dof = (dof_start[node_rod] + DOF_STRIDE * node_local).astype(i32)
        edge_dof = (dof_start[edge_rod] + DOF_STRIDE * edge_local + POSITION_DOFS).astype(i32)
        edge_node = (np.arange(edge_count) + edge_rod).astype(i32)
        node_edge = (np.arange(node_count) - node_rod).astype(i32)
        last = node_start + seg
        node_edge[last] = -1
        kind = np.full(node_count, NODE_INTERIOR, dtype=i32)
        kind[last] = NODE_END
        kind[node_start] = np.where(clamped, NODE_CLAMP, NODE_END)
        dof_rod = np.repeat(np.arange(rc, dtype=i32), rod_dof_count(seg))
        return Topology(seg, node_start, edge_start, dof_start, node_rod, node_local, node_dof, node_edge, kind,
                        edge_rod, edge_dof, edge_node, dof_rod)


__all__ = ["DOF_STRIDE", "NODE_CLAMP", "NODE_END", "NODE_INTERIOR", "POSITION_DOFS", "Topology", "rod_dof_count"]

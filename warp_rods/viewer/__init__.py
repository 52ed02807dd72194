"""The viewer: a viser browser viewer and a null viewer (`viewers`), the GUI values a scene polls
(`controls`) and the tube meshes and camera framing (`geometry`, NumPy only). The physics never
imports this package; viser is imported only inside :class:`ViewerViser`."""

from .controls import NavigationControls
from .geometry import node_frames, tube_faces, tube_mesh, tube_vertices
from .viewers import ViewerNull, ViewerViser

__all__ = ["NavigationControls", "ViewerNull", "ViewerViser", "node_frames", "tube_faces", "tube_mesh", "tube_vertices"]

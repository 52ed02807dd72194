"""Reading results: the tip pose, frames, strains and reactions of a state (`measures`, re-exported
here), eigen stability and critical loads (`stability`), and the dense diagnostics and validation
helpers (`checks`: energy, gradient and Hessian by finite differences, magpylib references)."""

from .measures import (base_reaction, centerline, material_frames, max_axial_strain, planar_tip_angle, strains,
                       tip_angle, tip_frame, tip_position)

__all__ = ["centerline", "material_frames", "tip_frame", "tip_angle", "planar_tip_angle", "tip_position", "strains",
           "max_axial_strain", "base_reaction"]

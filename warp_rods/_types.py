"""Scalar/vector types used by every kernel.

All kernels run in float64: the stretching stiffness of a slender rod is 1e4–1e8 times its
bending stiffness (E·A·L²/(E·I)), so float32 round-off (1e-7) would swamp bending forces.
"""

import warp as wp

f64 = wp.float64
vec3 = wp.vec3d
mat33 = wp.mat33d

#: Half-bandwidth of the per-rod Hessian in the interleaved DOF ordering
#: [x_0, θ_0, x_1, θ_1, …, θ_{N-1}, x_N]: a bend–twist stencil spans 11 consecutive DOFs.
BAND = 10

vec11 = wp.types.vector(length=11, dtype=wp.float64)
mat11 = wp.types.matrix(shape=(11, 11), dtype=wp.float64)
vec8 = wp.types.vector(length=8, dtype=wp.float64)
mat88 = wp.types.matrix(shape=(8, 8), dtype=wp.float64)
vec7 = wp.types.vector(length=7, dtype=wp.float64)
mat44 = wp.types.matrix(shape=(4, 4), dtype=wp.float64)
mat77 = wp.types.matrix(shape=(7, 7), dtype=wp.float64)

"""Frame helpers shared by the energy terms: parallel transport, signed angles, material frames.

Conventions (see docs/conventions.md): each edge j carries a unit tangent t_j, a reference frame
(a1_j, a2_j = t_j × a1_j) moved by *time-parallel transport* when t_j changes (Bergou et al. 2010),
and a twist angle θ_j giving the material frame m1 = cos θ a1 + sin θ a2, m2 = −sin θ a1 + cos θ a2.
The reference twist at node i is the signed angle, about t_i, from the space-parallel transport
of a1_{i-1} onto edge i to a1_i.
"""

import numpy as np
import warp as wp

from .._types import f64, vec3
from ..validation import check_finite


@wp.func
def parallel_transport(t_from: vec3, t_to: vec3, v: vec3):
    """Rotate ``v`` by the minimal rotation taking unit ``t_from`` to unit ``t_to``.

    Rodrigues' formula written without normalising the axis: R v = c v + b×v + (b·v) b/(1+c),
    with b = t_from × t_to, c = t_from·t_to; exact for unit tangents and smooth as c → 1.
    """
    b = wp.cross(t_from, t_to)
    c = wp.dot(t_from, t_to)
    return v * c + wp.cross(b, v) + b * (wp.dot(b, v) / (f64(1.0) + c))


@wp.func
def signed_angle(u: vec3, v: vec3, axis: vec3):
    """Angle from ``u`` to ``v`` measured right-handedly about ``axis`` [rad], in (−π, π]."""
    return wp.atan2(wp.dot(wp.cross(u, v), axis), wp.dot(u, v))


@wp.func
def wrap_near(angle: f64, reference: f64):
    """Return ``angle`` + 2πk closest to ``reference`` (keeps accumulated twist continuous)."""
    two_pi = f64(6.283185307179586)
    return angle + two_pi * wp.round((reference - angle) / two_pi)


@wp.func
def material_d1(a1: vec3, a2: vec3, theta: f64):
    return a1 * wp.cos(theta) + a2 * wp.sin(theta)


@wp.func
def material_d2(a1: vec3, a2: vec3, theta: f64):
    return a2 * wp.cos(theta) - a1 * wp.sin(theta)


@wp.func
def reference_twist(t_prev: vec3, a1_prev: vec3, t_next: vec3, a1_next: vec3, old: f64):
    """Reference twist between two adjacent edges, unwrapped next to its previous value ``old``."""
    p = parallel_transport(t_prev, t_next, a1_prev)
    return wrap_near(signed_angle(p, a1_next, t_next), old)


@wp.func
def orthonormalize(a1: vec3, t: vec3):
    """Remove the component of ``a1`` along unit ``t`` and renormalise (guards round-off drift)."""
    return wp.normalize(a1 - t * wp.dot(a1, t))


# -- host side ----------------------------------------------------------------------------------
def transport(t_from: np.ndarray, t_to: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Host (NumPy) :func:`parallel_transport` of ``v`` from unit ``t_from`` to unit ``t_to``."""
    b = np.cross(t_from, t_to)
    c = float(np.dot(t_from, t_to))
    return v * c + np.cross(b, v) + b * (np.dot(b, v) / (1.0 + c))


def check_frame(name: str, frame) -> np.ndarray:
    """A 3×3 rotation matrix whose columns are (d1, d2, t)."""
    f = np.asarray(frame, dtype=float)
    if f.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 matrix with columns (d1, d2, t), got shape {f.shape}")
    check_finite(name, f)
    if np.max(np.abs(f.T @ f - np.eye(3))) > 1e-9 or np.linalg.det(f) < 0.0:
        raise ValueError(f"{name} must be a proper rotation (orthonormal columns d1, d2, t with d1×d2 = t), got {f}")
    return f

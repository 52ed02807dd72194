"""A cantilever bent by a point dipole in its plane (torque and body force) against an
independent high-accuracy solve of the continuum equations.

Reference: the planar extensible Kirchhoff rod (eqs. 28–30 in force/moment form, s the rest arc
length) with the dipole field written out here in NumPy, independently of the Warp field code:
    r' = (1 + ε) t, ε = n·t/(EA),  n' = −f,  EI θ'' = −((1 + ε)[t × n]_z + τ),
    τ = A (M_w × B)_z,  f_i = A Σ_j ∂B_j/∂x_i M_w,j,  M_w = M (cos θ, sin θ),
    θ(0) = 0, x(0) = y(0) = 0, θ'(L) = 0, n(L) = 0,
solved by scipy's solve_bvp to tol 1e-10. The pull of the dipole stretches the rod by up to 4e-4
(physical E·A), which an inextensible reference would misread as a 2e-4 L error. Tolerance: the
DER error is O(h²); we require ≤ 1e-4 L at N = 100 and that doubling N cuts it by 4 ± 1.
"""

import math

import numpy as np
from scipy.integrate import solve_bvp

import warp_rods as wr
from warp_rods.fields import DipoleField
from warp_rods.rod.presets import CantileverSpec, cantilever_model

MU0_4PI = 1e-7  # μ0/(4π) [T·m/A]


def dipole_field(m, p, x):
    """B [T] and ∇B [T/m] (G[i, j] = ∂B_i/∂x_j) of a point dipole, in 3D; x of shape (3, n)."""
    r = x - p[:, None]
    d = np.linalg.norm(r, axis=0)
    rh = r / d
    mr = np.einsum("i,in->n", m, rh)
    b = MU0_4PI * (3 * rh * mr - m[:, None]) / d**3
    # ∂B_i/∂x_j = μ0/4π · 3/d⁴ [ m_j r̂_i + m_i r̂_j + (m·r̂)(δ_ij − 5 r̂_i r̂_j) ]
    eye = np.eye(3)[:, :, None]
    g = MU0_4PI * 3 / d**4 * (m[None, :, None] * rh[:, None, :] + m[:, None, None] * rh[None, :, :]
                               + mr[None, None, :] * (eye - 5 * rh[:, None, :] * rh[None, :, :]))
    return b, g


def continuum_solution(spec, moment, position, guess_s, guess_theta):
    area = spec.section().area
    ei = spec.bending_stiffness
    ea = spec.youngs_modulus * area
    mag = spec.magnetization
    length = spec.length

    def fun(s, y):
        th, dth, x, yy, nx, ny = y
        pts = np.vstack([x, yy, np.zeros_like(x)])
        b, g = dipole_field(moment, position, pts)
        mw = np.vstack([np.cos(th), np.sin(th), np.zeros_like(th)]) * mag
        tau = area * (mw[0] * b[1] - mw[1] * b[0])
        f = area * np.einsum("jin,jn->in", g, mw)  # f_i = A Σ_j ∂B_j/∂x_i M_j
        stretch = 1.0 + (nx * np.cos(th) + ny * np.sin(th)) / ea
        txn = np.cos(th) * ny - np.sin(th) * nx
        return np.vstack([dth, -(stretch * txn + tau) / ei, stretch * np.cos(th), stretch * np.sin(th), -f[0], -f[1]])

    def bc(ya, yb):
        return np.array([ya[0], ya[2], ya[3], yb[1], yb[4], yb[5]])

    s = guess_s
    th = guess_theta
    x = np.concatenate([[0.0], np.cumsum(np.diff(s) * np.cos(0.5 * (th[1:] + th[:-1])))])
    yy = np.concatenate([[0.0], np.cumsum(np.diff(s) * np.sin(0.5 * (th[1:] + th[:-1])))])
    y0 = np.vstack([th, np.gradient(th, s), x, yy, np.zeros_like(s), np.zeros_like(s)])
    sol = solve_bvp(fun, bc, s, y0, tol=1e-10, max_nodes=200_000)
    assert sol.status == 0, sol.message
    return sol


def simulate(n, moment, position):
    spec = CantileverSpec(segments=n)
    model = cantilever_model(spec)
    control = model.control(DipoleField(moment, position))
    state = model.state()
    result = wr.SolverImplicit(model).relax(state, control)
    assert result.converged, result.summary()
    return spec, state


def test_dipole_bent_cantilever_matches_continuum_bvp():
    moment = np.array([0.0, 10.0, 0.0])  # A·m², in the rod's plane
    position = np.array([0.015, -0.06, 0.0])  # m
    errors = []
    ref = None
    for n in (50, 100, 200):
        spec, state = simulate(n, moment, position)
        x = state.x.numpy()
        t = state.tangent.numpy()
        assert np.max(np.abs(x[:, 2])) < 1e-12  # the problem is planar
        if ref is None:
            s_nodes = np.linspace(0.0, spec.length, n + 1)
            th_edges = np.unwrap(np.arctan2(t[:, 1], t[:, 0]))
            th_nodes = np.interp(s_nodes, (np.arange(n) + 0.5) * spec.length / n, th_edges)
            th_nodes[0] = 0.0
            ref = continuum_solution(spec, moment, position, s_nodes, th_nodes)
            tip_ref = ref.y[2:4, -1]
            assert abs(ref.y[0, -1]) > math.radians(20)  # a large deflection, not a linear check
        errors.append(np.linalg.norm(x[-1, :2] - tip_ref) / spec.length)
    assert errors[1] < 1e-4, errors
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(np.abs(ratios - 4.0) < 1.0), (errors, ratios)

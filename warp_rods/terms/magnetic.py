"""Magnetic energy of a hard-magnetic rod: U = −Σ_j V_j (R_j M_j)·B(x̄_j).

M_j [A/m] is the remanent magnetisation density of edge j in its material frame (d1, d2, t), V_j
the rest volume, x̄_j the edge midpoint. The exact gradient gives the body torque m×B (eq. 13)
as a couple on the edge's two nodes and on its twist, and, where ∇B ≠ 0, the body force
(∇B)ᵀm (eq. 15) split equally between the nodes. With m = V (M1 m1 + M2 m2 + M3 t):

* ∂U/∂e = −V [M3 (B − (t·B) t) − (t·B)(M1 m1 + M2 m2)]/ℓ      (torque part)
* ∂U/∂θ = −V (M1 m2·B − M2 m1·B)
* ∂U/∂x̄ = −(∇B)ᵀ m                                            (force part, only if the field has a gradient)

Kernels are generated per field type: a uniform field never evaluates ∇B. The Hessian is the
symmetrised closed-form Jacobian of this gradient (``magnetic_hessian_at``: forward mode over the 7
DOFs [x_a, θ, x_b], or, without a field gradient, over the 4 variables (e, θ) the energy then
depends on: :mod:`.magnetic_hessian`), with the body force's derivative from the field's ``dgrad_B`` (the exact second
derivative of B: dipole). Fields without ``dgrad_B`` (the gridded magnet, sums) keep the
symmetrised central difference of the gradient for the force part.
"""

from __future__ import annotations

import warp as wp

from .._types import f64, mat33, mat77, vec3, vec7
from ..rod.frames import material_d1, material_d2, orthonormalize, parallel_transport
from .assembly import add_band
from .magnetic_hessian import magnetic_hessian_e
from .base import Term
from ..rod.launch import launch

wp.set_module_options({"enable_backward": False})

FD_STEP = wp.constant(wp.float64(1.0e-5))


@wp.func
def magnetic_energy_density(m: vec3, b: vec3, vol: f64):
    """E of one edge [J]: −V m·B, m the unit-volume moment (material frame mapped to world) [A/m]
    (shared by the eval and energy-only kernels)."""
    return -vol * wp.dot(m, b)

_KERNELS: dict = {}

#: Without a field gradient the energy depends on (e, θ), e = x_b − x_a: DOF i of [x_a, θ, x_b]
#: maps to column _E_VAR[i] of the (θ, x_b) Jacobian with sign _E_SIGN[i] (x_a enters as −e).
_E_VAR = (4, 5, 6, 3, 4, 5, 6)
_E_SIGN = (-1, -1, -1, 1, 1, 1, 1)


@wp.func
def _no_dgrad(params: wp.array2d(dtype=f64), rod: int, x: vec3, v: vec3):
    """Placeholder for fields without ``dgrad_B`` (never called: those keep finite differences)."""
    return mat33()


def _kernels(field_type, with_gradient: bool, frozen: bool = False, fd_hessian: bool = False):
    """Eval and energy kernels of the magnetic term for ``field_type``.

    ``frozen``: B is not evaluated at the (perturbed) midpoints but read per edge from ``b_edge``
    (the lagged-field torque-only model, :class:`MagneticTorqueTerm`). ``fd_hessian``: the
    central-difference Hessian (the reference the closed form is tested against).
    """
    key = (field_type, with_gradient, frozen, fd_hessian)
    if key in _KERNELS:
        return _KERNELS[key]
    b_func = field_type.B
    grad_func = field_type.grad_B
    # directional derivative of ∇B, (params, rod, x, v) -> Σ_k ∂(∇B)/∂x_k v_k; fields without it
    # (gridded magnets, sums) keep the central-difference Hessian of the force part
    dgrad_func = getattr(field_type, "dgrad_B", None)
    analytic = ((not with_gradient) or dgrad_func is not None) and not fd_hessian
    if dgrad_func is None:
        dgrad_func = _no_dgrad

    @wp.func(module="unique")
    def field_value(params: wp.array2d(dtype=f64), rod: int, xm: vec3, b_fixed: vec3):
        if wp.static(frozen):
            return b_fixed
        return b_func(params, rod, xm)

    @wp.func(module="unique")
    def edge_state(q: vec7, t_old: vec3, a1_old: vec3, mag: vec3, params: wp.array2d(dtype=f64), rod: int,
                   b_fixed: vec3):
        """Edge length and tangent, material directors (parallel transport from the current frame),
        the moment direction's parts, the midpoint and B there: what energy, gradient and Hessian share."""
        xa = vec3(q[0], q[1], q[2])
        xb = vec3(q[4], q[5], q[6])
        e = xb - xa
        l = wp.length(e)
        t = e / l
        r1 = orthonormalize(parallel_transport(t_old, t, a1_old), t)
        r2 = wp.cross(t, r1)
        m1 = material_d1(r1, r2, q[3])
        m2 = material_d2(r1, r2, q[3])
        perp = m1 * mag[0] + m2 * mag[1]
        xm = (xa + xb) * f64(0.5)
        return l, t, m1, m2, perp, perp + t * mag[2], xm, field_value(params, rod, xm, b_fixed)

    @wp.func(module="unique")
    def magnetic_gradient(q: vec7, t_old: vec3, a1_old: vec3, mag: vec3, vol: f64,
                          params: wp.array2d(dtype=f64), rod: int, b_fixed: vec3):
        l, t, m1, m2, perp, mvec, xm, b = edge_state(q, t_old, a1_old, mag, params, rod, b_fixed)
        return magnetic_gradient_at(l, t, m1, m2, perp, mvec, xm, b, mag, vol, params, rod)

    @wp.func(module="unique")
    def magnetic_gradient_at(l: f64, t: vec3, m1: vec3, m2: vec3, perp: vec3, mvec: vec3, xm: vec3, b: vec3,
                             mag: vec3, vol: f64, params: wp.array2d(dtype=f64), rod: int):
        """:func:`magnetic_gradient` from the edge's state (:func:`edge_state`, shared with the Hessian)."""
        en = magnetic_energy_density(mvec, b, vol)
        tb = wp.dot(t, b)
        g_e = (mag[2] * (b - t * tb) - perp * tb) * (-vol / l)
        g_th = -vol * (mag[0] * wp.dot(m2, b) - mag[1] * wp.dot(m1, b))
        f_half = vec3()
        if wp.static(with_gradient):
            gb = grad_func(params, rod, xm)
            f_half = wp.transpose(gb) * mvec * (f64(-0.5) * vol)
        g = vec7()
        for k in range(3):
            g[k] = -g_e[k] + f_half[k]
            g[4 + k] = g_e[k] + f_half[k]
        g[3] = g_th
        return en, g

    @wp.func(module="unique")
    def magnetic_hessian_at(l: f64, t: vec3, m1: vec3, m2: vec3, perp: vec3, mvec: vec3, xm: vec3, b: vec3,
                            mag: vec3, vol: f64, params: wp.array2d(dtype=f64), rod: int, ncol: int):
        """Jacobian of :func:`magnetic_gradient` in closed form (forward mode) from the edge's state
        (:func:`edge_state`): column k is the derivative along DOF k of [x_a, θ, x_b] (the last
        ``ncol``). Directors move by parallel transport from the current frame: δm = −t (m·δt) +
        (twist), δt = P δe/ℓ. Without a field gradient: :func:`.magnetic_hessian.magnetic_hessian_e`."""
        tb = wp.dot(t, b)
        gcap = mag[2] * (b - t * tb) - perp * tb
        gb = mat33()
        if wp.static(with_gradient):
            gb = grad_func(params, rod, xm)
        jac = mat77()
        for col in range(7):
            if col >= 7 - ncol:
                dq = vec7()
                dq[col] = f64(1.0)
                dxa = vec3(dq[0], dq[1], dq[2])
                dxb = vec3(dq[4], dq[5], dq[6])
                dth = dq[3]
                de = dxb - dxa
                sig = wp.dot(t, de) / l
                al = de / l - t * sig
                dm1 = m2 * dth - t * wp.dot(m1, al)
                dm2 = -m1 * dth - t * wp.dot(m2, al)
                dperp = dm1 * mag[0] + dm2 * mag[1]
                db = vec3()
                dxm = (dxa + dxb) * f64(0.5)
                if wp.static(with_gradient):
                    db = gb * dxm
                dtb = wp.dot(al, b) + wp.dot(t, db)
                dgcap = (db - al * tb - t * dtb) * mag[2] - dperp * tb - perp * dtb
                dg_e = (dgcap - gcap * sig) * (-vol / l)
                dg_th = -vol * (mag[0] * (wp.dot(dm2, b) + wp.dot(m2, db)) - mag[1] * (wp.dot(dm1, b) + wp.dot(m1, db)))
                df_half = vec3()
                if wp.static(with_gradient):
                    dgb = dgrad_func(params, rod, xm, dxm)
                    dmvec = dperp + al * mag[2]
                    df_half = (wp.transpose(dgb) * mvec + wp.transpose(gb) * dmvec) * (f64(-0.5) * vol)
                for k in range(3):
                    jac[k, col] = -dg_e[k] + df_half[k]
                    jac[4 + k, col] = dg_e[k] + df_half[k]
                jac[3, col] = dg_th
        return jac

    @wp.func(module="unique")
    def magnetic_energy(q: vec7, t_old: vec3, a1_old: vec3, mag: vec3, vol: f64,
                        params: wp.array2d(dtype=f64), rod: int, b_fixed: vec3):
        l, t, m1, m2, perp, mvec, xm, b = edge_state(q, t_old, a1_old, mag, params, rod, b_fixed)
        return magnetic_energy_density(mvec, b, vol)

    @wp.func(module="unique")
    def gather(e: int, a: int, x: wp.array(dtype=vec3), theta: wp.array(dtype=f64)):
        xa = x[a]
        xb = x[a + 1]
        return vec7(xa[0], xa[1], xa[2], theta[e], xb[0], xb[1], xb[2])

    @wp.kernel(module="unique", enable_backward=False)
    def eval_kernel(
        x: wp.array(dtype=vec3),
        theta: wp.array(dtype=f64),
        tangent: wp.array(dtype=vec3),
        ref_d1: wp.array(dtype=vec3),
        edge_rod: wp.array(dtype=wp.int32),
        edge_node: wp.array(dtype=wp.int32),
        node_dof: wp.array(dtype=wp.int32),
        magnetization: wp.array(dtype=vec3),
        volume: wp.array(dtype=f64),
        rest_length: wp.array(dtype=f64),
        params: wp.array2d(dtype=f64),
        b_edge: wp.array(dtype=vec3),
        active: wp.array(dtype=wp.int32),
        hessian: int,
        # outputs
        grad: wp.array(dtype=f64),
        band: wp.array2d(dtype=f64),
        energy: wp.array(dtype=f64),
        energy_abs: wp.array(dtype=f64),
    ):
        e = wp.tid()
        rod = edge_rod[e]
        if active[rod] == 0:
            return
        mag = magnetization[e]
        if wp.length_sq(mag) == f64(0.0):
            return  # passive edge
        q = gather(e, edge_node[e], x, theta)
        t_old = tangent[e]
        a1_old = ref_d1[e]
        vol = volume[e]
        b_fixed = vec3()
        if wp.static(frozen):
            b_fixed = b_edge[e]
        # the edge's geometry, directors and B once, for the gradient and the Hessian
        l, t, m1, m2, perp, mvec, xm, b = edge_state(q, t_old, a1_old, mag, params, rod, b_fixed)
        en, g = magnetic_gradient_at(l, t, m1, m2, perp, mvec, xm, b, mag, vol, params, rod)
        wp.atomic_add(energy, rod, en)
        wp.atomic_add(energy_abs, rod, wp.abs(en))
        base = node_dof[edge_node[e]]
        for k in range(7):
            wp.atomic_add(grad, base + k, g[k])
        if hessian != 0:
            h = mat77()
            lx = rest_length[e]
            if wp.static(analytic and with_gradient):
                h = magnetic_hessian_at(l, t, m1, m2, perp, mvec, xm, b, mag, vol, params, rod, 7)
            elif wp.static(analytic):
                # no field gradient: the energy depends on e = x_b − x_a and θ only. Columns θ and x_b
                # (= e) of the closed-form Jacobian, then H_q = Jᵀ H_e J (x_a enters as −e), symmetrised
                # and added with constant indices and signs (entry (i, j) is ±j7[ui, uj])
                j7 = magnetic_hessian_e(l, t, m1, m2, perp, b, mag, vol)
                for i in range(7):
                    for j in range(wp.static(i + 1)):
                        sym = f64(0.5) * (j7[wp.static(_E_VAR[i]), wp.static(_E_VAR[j])]
                                          + j7[wp.static(_E_VAR[j]), wp.static(_E_VAR[i])])
                        if wp.static(_E_SIGN[i] * _E_SIGN[j] < 0):
                            sym = -sym
                        add_band(band, base + wp.static(i), base + wp.static(j), sym)
                return
            else:
                # central differences of the gradient over all 7 DOFs (the reference; and the force
                # part of fields without dgrad_B)
                for k in range(7):
                    step = FD_STEP
                    if k != 3:
                        step = FD_STEP * lx
                    qp = q
                    qp[k] = q[k] + step
                    ep, gp = magnetic_gradient(qp, t_old, a1_old, mag, vol, params, rod, b_fixed)
                    qm = q
                    qm[k] = q[k] - step
                    em, gm = magnetic_gradient(qm, t_old, a1_old, mag, vol, params, rod, b_fixed)
                    for i in range(7):
                        h[i, k] = (gp[i] - gm[i]) / (f64(2.0) * step)
            for i in range(7):
                for j in range(wp.static(i + 1)):
                    add_band(band, base + wp.static(i), base + wp.static(j),
                             f64(0.5) * (h[wp.static(i), wp.static(j)] + h[wp.static(j), wp.static(i)]))

    @wp.kernel(module="unique", enable_backward=False)
    def energy_kernel(
        x: wp.array(dtype=vec3),
        theta: wp.array(dtype=f64),
        tangent: wp.array(dtype=vec3),
        ref_d1: wp.array(dtype=vec3),
        edge_rod: wp.array(dtype=wp.int32),
        edge_node: wp.array(dtype=wp.int32),
        magnetization: wp.array(dtype=vec3),
        volume: wp.array(dtype=f64),
        params: wp.array2d(dtype=f64),
        b_edge: wp.array(dtype=vec3),
        active: wp.array(dtype=wp.int32),
        # outputs
        energy: wp.array(dtype=f64),
        energy_abs: wp.array(dtype=f64),
    ):
        e = wp.tid()
        rod = edge_rod[e]
        if active[rod] == 0:
            return
        mag = magnetization[e]
        if wp.length_sq(mag) == f64(0.0):
            return
        q = gather(e, edge_node[e], x, theta)
        b_fixed = vec3()
        if wp.static(frozen):
            b_fixed = b_edge[e]
        en = magnetic_energy(q, tangent[e], ref_d1[e], mag, volume[e], params, rod, b_fixed)
        wp.atomic_add(energy, rod, en)
        wp.atomic_add(energy_abs, rod, wp.abs(en))

    _KERNELS[key] = (eval_kernel, energy_kernel)
    return _KERNELS[key]


class MagneticTerm(Term):
    """Magnetic torque (and, for non-uniform fields, body force) from ``control.field``.

    Args:
        gradient_force: evaluate the body force (∇B)ᵀm. Default None: exactly when the field has a
            gradient. ``False`` on a non-uniform field gives the torque-only model, which is not the
            gradient of any energy (dropping the force breaks it), so it is evaluated as a
            lagged-field term (:class:`MagneticTorqueTerm`: B frozen at the edge midpoints of each
            pseudo-time step) that the energy-guarded solver can converge. Ask for it with
            ``default_terms(model, control, gradient_force=False)``.
        hessian: "analytic" (closed form; the force part by finite differences for fields without
            ``dgrad_B``) or "finite_difference" (central differences of the gradient: the reference).
    """

    name = "magnetic"
    field_linear = True

    def __init__(self, gradient_force: bool | None = None, hessian: str = "analytic"):
        if hessian not in ("analytic", "finite_difference"):
            raise ValueError(f"hessian must be 'analytic' or 'finite_difference', got {hessian!r}")
        self.gradient_force = gradient_force
        #: "analytic" (closed form where the field has ``dgrad_B``) or "finite_difference"
        self.hessian = hessian
        self._lagged = None

    def _torque_only(self, field):
        """The lagged-field torque term when the torque-only model is asked for on a non-uniform field."""
        if self.gradient_force is False and field.has_gradient:
            if self._lagged is None:
                self._lagged = MagneticTorqueTerm(hessian=self.hessian)
            return self._lagged
        return None

    def _no_b(self, model):
        """Placeholder for the frozen-field input the field-evaluating kernels do not read."""
        if getattr(self, "_empty", None) is None or self._empty.device != model.device:
            self._empty = wp.zeros(1, dtype=vec3, device=model.device)
        return self._empty

    def begin_step(self, model, state, control, active):
        field = control.field
        if field is None:
            return
        lagged = self._torque_only(field)
        if lagged is not None:
            lagged.begin_step(model, state, control, active)

    def _select(self, field):
        with_grad = field.has_gradient if self.gradient_force is None else (self.gradient_force and field.has_gradient)
        return _kernels(type(field), bool(with_grad), fd_hessian=self.hessian == "finite_difference")

    def evaluate(self, model, state, control, out, active, hessian=True):
        field = control.field
        if field is None:
            return
        lagged = self._torque_only(field)
        if lagged is not None:
            lagged.evaluate(model, state, control, out, active, hessian)
            return
        eval_kernel, _ = self._select(field)
        launch(
            eval_kernel,
            dim=model.edge_count,
            inputs=[state.x, state.theta, state.tangent, state.ref_d1, model.edge_rod, model.edge_node, model.node_dof,
                    model.magnetization, model.volume, model.rest_length, field.params, self._no_b(model), active,
                    int(hessian)],
            outputs=[out.grad, out.band, out.energy, out.energy_abs],
            device=model.device,
        )

    def energy(self, model, state, control, energy, energy_abs, active):
        field = control.field
        if field is None:
            return
        lagged = self._torque_only(field)
        if lagged is not None:
            lagged.energy(model, state, control, energy, energy_abs, active)
            return
        _, energy_kernel = self._select(field)
        launch(
            energy_kernel,
            dim=model.edge_count,
            inputs=[state.x, state.theta, state.tangent, state.ref_d1, model.edge_rod, model.edge_node, model.magnetization,
                    model.volume, field.params, self._no_b(model), active],
            outputs=[energy, energy_abs],
            device=model.device,
        )


_SAMPLE_KERNELS: dict = {}


def _sample_kernel(field_type):
    if field_type in _SAMPLE_KERNELS:
        return _SAMPLE_KERNELS[field_type]
    b_func = field_type.B

    @wp.kernel(module="unique", enable_backward=False)
    def sample_midpoints(x: wp.array(dtype=vec3), edge_rod: wp.array(dtype=wp.int32),
                         edge_node: wp.array(dtype=wp.int32), params: wp.array2d(dtype=f64),
                         # outputs
                         b_edge: wp.array(dtype=vec3)):
        e = wp.tid()
        rod = edge_rod[e]
        a = edge_node[e]
        b_edge[e] = b_func(params, rod, (x[a] + x[a + 1]) * f64(0.5))

    _SAMPLE_KERNELS[field_type] = sample_midpoints
    return sample_midpoints


class MagneticTorqueTerm(Term):
    """Torque-only magnetic model (no body force) for any field, uniform or not.

    With the force dropped, −∂U/∂q is no longer the gradient of U = −Σ V m·B(x̄): the torque-only
    model is not conservative, and an energy-based solver cannot accept its steps (evaluated with
    the field at the perturbed positions it stalls; ``MagneticTerm(gradient_force=False)``
    therefore delegates to this term in non-uniform fields). This term freezes the
    field: :meth:`begin_step` samples B_j = B(x̄_j) at the current edge midpoints (at the start of
    every iteration, so the lag never depends on the order of calls) and :meth:`evaluate` then
    works with E = −Σ_j V_j m_j(q)·B_j, whose gradient is exactly the torque-only generalised force at
    that state; :meth:`energy` (trial states, line searches) uses the same frozen B_j. Each
    pseudo-time step thus refreshes the field (a lagged-field / Picard iteration inside the
    Newton loop), and at convergence B_j = B(x̄_j): the torque-only equilibrium. Convergence is
    linear rather than quadratic where the neglected ∂B/∂x couples strongly.

    Keeps one per-edge buffer, allocated on first use (the solver's first, uncaptured step), so
    the step stays capturable. Evaluated outside a solver (diagnostics), the field is sampled at
    the first state seen unless :meth:`begin_step` is called.
    """

    name = "magnetic"
    conservative = False
    field_linear = True

    def __init__(self, hessian: str = "analytic") -> None:
        if hessian not in ("analytic", "finite_difference"):
            raise ValueError(f"hessian must be 'analytic' or 'finite_difference', got {hessian!r}")
        self.hessian = hessian
        self.b_edge = None

    def _buffer(self, model, state, control):
        if self.b_edge is None or self.b_edge.shape[0] != model.edge_count:
            self.b_edge = wp.zeros(model.edge_count, dtype=vec3, device=model.device)
            self.begin_step(model, state, control, None)
        return self.b_edge

    def begin_step(self, model, state, control, active):
        """Freeze B at the current edge midpoints (the lagged field of this iteration)."""
        field = control.field
        if field is None:
            return
        if self.b_edge is None or self.b_edge.shape[0] != model.edge_count:
            self.b_edge = wp.zeros(model.edge_count, dtype=vec3, device=model.device)
        launch(_sample_kernel(type(field)), dim=model.edge_count,
                  inputs=[state.x, model.edge_rod, model.edge_node, field.params], outputs=[self.b_edge],
                  device=model.device)

    def evaluate(self, model, state, control, out, active, hessian=True):
        field = control.field
        if field is None:
            return
        b = self._buffer(model, state, control)
        eval_kernel, _ = _kernels(type(field), False, frozen=True, fd_hessian=self.hessian == "finite_difference")
        launch(eval_kernel, dim=model.edge_count,
                  inputs=[state.x, state.theta, state.tangent, state.ref_d1, model.edge_rod, model.edge_node, model.node_dof,
                          model.magnetization, model.volume, model.rest_length, field.params, b, active, int(hessian)],
                  outputs=[out.grad, out.band, out.energy, out.energy_abs], device=model.device)

    def energy(self, model, state, control, energy, energy_abs, active):
        field = control.field
        if field is None:
            return
        b = self._buffer(model, state, control)
        _, energy_kernel = _kernels(type(field), False, frozen=True, fd_hessian=self.hessian == "finite_difference")
        launch(energy_kernel, dim=model.edge_count,
                  inputs=[state.x, state.theta, state.tangent, state.ref_d1, model.edge_rod, model.edge_node, model.magnetization,
                          model.volume, field.params, b, active],
                  outputs=[energy, energy_abs], device=model.device)


__all__ = ["MagneticTerm", "MagneticTorqueTerm"]

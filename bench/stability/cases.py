"""The cases of the stability matrix as data: each :class:`~bench.stability.common.Case` names the
outcome physics predicts and why, and the cell function that measures it."""

from __future__ import annotations

import functools
import math

import numpy as np

from .contact import CONTACT_KNOWN_ISSUES, contact_cases
from .common import (
    ITER_BOUND,
    LENGTH_STIFF,
    LOAD_REF,
    PHI_REF,
    Case,
    Check,
    cantilever_spec,
    closed_form,
    h2_bound_deg,
    measure,
    planar,
    planar_cell,
    relax,
    stiff_spec,
    tip_angle,
    tip_over_l,
    warp_rods_module,
)

# Cells that fail for a reason in the core, each with the reason; tests/test_stability_matrix.py
# marks them xfail(strict=True) so they flip when fixed. The matrix found six (the round-off floor
# at N ≥ 500, tiny loads stopping early, twist saddles reported stable); all fixed in the solver.
KNOWN_ISSUES: dict[str, str] = {}
KNOWN_ISSUES.update(CONTACT_KNOWN_ISSUES)  # issue 10 (contact cells)


# ---------------------------------------------------------------------------------- case builders
def _stiffness_cases() -> list[Case]:
    out = []
    for k, ratio in enumerate([1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8]):
        r = 2.0 * LENGTH_STIFF / math.sqrt(ratio)
        out.append(Case(
            name=f"ratio=1e{2 + k}",
            group="stiffness ratio",
            expected=("converged",),
            reason=f"L = 0.1 m, r = {r:.3g} m (L/r = {LENGTH_STIFF / r:.4g}); stretching is implicit and the "
                   "pseudo-time metric holds bending only, so nothing scales with E·A; a uniform field "
                   "exerts no net force, so the axial strain stays at round-off and the tip matches the "
                   "inextensible elastica",
            run=functools.partial(_stiffness_cell, ratio),
            quick=ratio in (1e2, 1e5, 1e8),
        ))
    return out


def _stiffness_cell(ratio: float, device: str) -> dict:
    return planar_cell(stiff_spec(ratio), PHI_REF, LOAD_REF, device, angle_bound_deg=0.01, iter_bound=ITER_BOUND)


def _youngs_cases() -> list[Case]:
    out = []
    for e_mod, label in [(1e4, "10 kPa"), (909e3, "909 kPa"), (1e8, "100 MPa"), (1e10, "10 GPa"),
                         (2e11, "200 GPa")]:
        out.append(Case(
            name=f"E={label}",
            group="Young's modulus",
            expected=("converged",),
            reason="elastomer to steel/nitinol guidewire with |B| ∝ E so Λ = 10 is fixed: the problem is "
                   "the same in dimensionless form (residual in E·I/L²), so the tip angle must equal the "
                   "909 kPa cell's to round-off and the iterations must not change",
            run=functools.partial(_youngs_cell, e_mod),
            quick=e_mod in (1e4, 2e11),
        ))
    return out


@functools.lru_cache(maxsize=None)
def _youngs_reference(device: str) -> tuple[float, int]:
    st = planar(cantilever_spec(segments=100), PHI_REF, LOAD_REF, device)
    return tip_angle(st), int(st.result.iterations[0])


def _youngs_cell(e_mod: float, device: str) -> dict:
    spec = cantilever_spec(segments=100, youngs_modulus=e_mod)
    st = planar(spec, PHI_REF, LOAD_REF, device)
    th_ref, tip_ref = closed_form(PHI_REF, LOAD_REF)
    err = abs(math.degrees(tip_angle(st) - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    ref_angle, ref_its = _youngs_reference(device)
    field_t = spec.field_for_load(LOAD_REF)
    checks = [
        Check("tip angle error [deg] vs eq. 41", err, 0.01),
        # the residual test stops at ≤ 1e-8 E·I/L²: the stopping error in θ is ~1e-9 rad
        Check("|tip angle − tip angle at E = 909 kPa| [rad]", abs(tip_angle(st) - ref_angle), 1e-9),
        Check("|iterations − iterations at E = 909 kPa|", abs(int(st.result.iterations[0]) - ref_its), 2),
    ]
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks, extra={"field_T": field_t})


def _load_cases() -> list[Case]:
    out = []
    for lam in [1e-8, 1e-6, 1e-3, 1.0, 10.0, 100.0, 1e3]:
        quick = lam in (1e-8, 1e-6, 1e3)
        if lam <= 1e-3:
            reason = ("linear regime θ_L ≈ Λ sin φ/2: one Newton step solves it; a small load is still a load, "
                      "so the relative tip-angle error must stay at the O(h²) discretisation level (≤ 1e-3)")
        elif lam < 100:
            reason = "moderate deflection, O(h²) discretisation error (0.01° at N = 100)"
        else:
            reason = ("boundary layer of width L/√Λ at the clamp (3 edges at Λ = 1e3, N = 100); the tip "
                      "aligns with the field, φ − θ_L → 8 tan(φ/4) e^{−√Λ} (analytic.tip_misalignment)")
        out.append(Case(
            name=f"Λ={lam:g}",
            group="load Λ",
            expected=("converged",),
            reason=reason,
            run=functools.partial(_load_cell, lam),
            quick=quick,
        ))
    return out


def _load_cell(lam: float, device: str) -> dict:
    spec = cantilever_spec(segments=100)
    st = planar(spec, PHI_REF, lam, device)
    import analytic

    th = tip_angle(st)
    th_ref, tip_ref = closed_form(PHI_REF, lam)
    err = abs(math.degrees(th - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    extra = {}
    if lam <= 1e-3:
        checks = [Check("relative tip-angle error vs eq. 41", abs(th - th_ref) / th_ref, 1e-3)]
    elif lam < 100:
        checks = [Check("tip angle error [deg] vs eq. 41", err, 0.01)]
    else:
        mis_ref = float(analytic.tip_misalignment(PHI_REF, lam))
        mis = PHI_REF - th
        extra = {"misalignment_rad": mis, "misalignment_closed_form_rad": mis_ref,
                 "asymptote_rad": 8.0 * math.tan(PHI_REF / 4.0) * math.exp(-math.sqrt(lam))}
        if lam == 100.0:
            # e^{−√Λ} tail resolved by ~10 edges per boundary layer: relative error O((h√Λ)²) ≈ 1e-2
            checks = [Check("|φ−θ_L − closed form| / closed form", abs(mis - mis_ref) / mis_ref, 0.05),
                      Check("tip angle error [deg] vs eq. 41", err, 0.01)]
        else:
            # closed form 1.2e-13 rad: the discrete tip must be aligned to round-off (≤ 1e-9 rad)
            checks = [Check("|φ − θ_L| [rad] (closed form ~1e-13)", abs(mis), 1e-9),
                      Check("tip position error [L] vs eq. 46", err_l, 1e-3)]
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks, extra=extra)


def _segments_cases() -> list[Case]:
    out = []
    for n in [5, 20, 100, 500, 1000, 2000]:
        out.append(Case(
            name=f"N={n}",
            group="segments N",
            expected=("converged",),
            reason=f"second-order scheme: tip-angle error ≤ {h2_bound_deg(n):.2g}° (c·h²); the round-off floor "
                   "must grow with N so the tolerance stays reachable",
            run=functools.partial(_segments_cell, n),
            quick=n in (5, 20, 500),
        ))
    return out


def _segments_cell(n: int, device: str) -> dict:
    return planar_cell(cantilever_spec(segments=n), PHI_REF, LOAD_REF, device, angle_bound_deg=h2_bound_deg(n))


def _antiparallel_cases() -> list[Case]:
    cases = [
        ("φ=180° Λ=2.0", math.pi, 2.0, "straight column below Λ_cr = π²/4 (eq. 58) is stable: the rod "
         "must stay exactly straight with no escape step", True),
        ("φ=180° Λ=2.6", math.pi, 2.6, "above Λ_cr the straight state is a saddle with zero gradient: a "
         "gradient-only solver stays on it; the solver must leave along negative curvature and land "
         "on the buckled branch (eq. 56, either sense)", True),
        ("φ=179.99° Λ=2.0", math.radians(179.99), 2.0, "imperfect column: small deflection in the +y "
         "sense, amplified by 1/(1 − Λ/Λ_cr)", False),
        ("φ=179.99° Λ=2.6", math.radians(179.99), 2.6, "imperfect column above Λ_cr: the non-"
         "inflectional branch of eq. 41 in the +y sense (not the mirror one)", True),
    ]
    out = []
    for name, phi, lam, reason, quick in cases:
        out.append(Case(name=name, group="antiparallel", expected=("converged",), reason=reason,
                        run=functools.partial(_antiparallel_cell, phi, lam), quick=quick))
    return out


def _antiparallel_cell(phi: float, lam: float, device: str) -> dict:
    spec = cantilever_spec(segments=100)
    st = planar(spec, phi, lam, device)
    th = tip_angle(st)
    th_ref, _ = closed_form(phi, lam)
    lam_cr = math.pi**2 / 4.0
    if phi == math.pi:
        sign = 1.0 if th >= 0.0 else -1.0  # the buckled branch is either sense
        th_ref, tip_ref = closed_form(phi, lam, sign)
    else:
        _, tip_ref = closed_form(phi, lam)
    err = abs(math.degrees(th - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    checks = []
    if phi == math.pi and lam < lam_cr:
        checks += [Check("|tip angle| [rad] (straight)", abs(th), 1e-10),
                   Check("escape steps (none from a stable state)", float(st.result.escapes[0]), 0)]
    else:
        # 0.05°: the O(h²) error grows near onset (the branch is steep in Λ); as tests/test_solver.py
        checks.append(Check("tip angle error [deg] vs eq. 56 / eq. 41", err, 0.05))
        if phi == math.pi:
            checks.append(Check("1 − escapes (≥ 1 escape from the saddle)", 1.0 - float(st.result.escapes[0]), 0))
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks)


def _critical_cases() -> list[Case]:
    out = []
    for rel in (-1e-3, 1e-3):
        out.append(Case(
            name=f"Λ=Λcr(1{rel:+.0e})",
            group="near critical",
            expected=("converged",),
            reason=("0.1 % below the discrete Λ_cr: the straight rod is stable but its softest mode is "
                    "1000× softer than at Λ = 0 — it must be reported stable, not escape" if rel < 0 else
                    "0.1 % above the discrete Λ_cr: the saddle's negative curvature is 1000× weaker and the "
                    "buckled branch has θ_L ≈ 5° — critical slowing down, it must still converge and land on "
                    "θ_L² ∝ (Λ − Λ_cr), within 2 % of eq. 56 at the same relative excess"),
            run=functools.partial(_critical_cell, rel),
            quick=True,
        ))
    return out


@functools.lru_cache(maxsize=None)
def _discrete_critical_load(segments: int, device: str) -> float:
    """Λ_cr of the discrete straight rod (generalised eigenproblem, :func:`warp_rods.analysis.stability.critical_field_scale`)."""
    from warp_rods.rod.presets import cantilever_model, planar_field
    from warp_rods.analysis.stability import critical_field_scale

    spec = cantilever_spec(segments=segments)
    model = cantilever_model(spec, device=device)
    control = model.control(planar_field(spec, math.pi, 1.0, device))
    return critical_field_scale(model, model.state(), control)


def _critical_cell(rel: float, device: str) -> dict:
    lam_d = _discrete_critical_load(100, device)
    lam = lam_d * (1.0 + rel)
    spec = cantilever_spec(segments=100)
    st = planar(spec, math.pi, lam, device)
    th = tip_angle(st)
    lam_c = math.pi**2 / 4.0
    extra = {"discrete_critical_load": lam_d, "closed_form_critical_load": lam_c,
             "discrete_over_closed_form": lam_d / lam_c}
    if rel < 0:
        checks = [Check("|tip angle| [rad] (straight)", abs(th), 1e-10),
                  Check("escape steps", float(st.result.escapes[0]), 0)]
        return measure(st, tip_error_deg=abs(math.degrees(th)), checks=checks, extra=extra)
    sign = 1.0 if th >= 0.0 else -1.0
    th_ref, tip_ref = closed_form(math.pi, lam_c * (1.0 + rel), sign)  # same relative excess
    err = abs(math.degrees(th - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    extra["tip_angle_deg"] = math.degrees(th)
    checks = [Check("relative tip-angle error vs eq. 56 at the same Λ/Λ_cr", abs(th - th_ref) / abs(th_ref), 0.02),
              Check("1 − escapes", 1.0 - float(st.result.escapes[0]), 0)]
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks, extra=extra)


def _history_cases() -> list[Case]:
    return [
        Case("zero field", "field history", ("converged",),
             "no load: the rest state is the equilibrium (zero gradient), detected at the first iteration",
             _zero_field_cell, quick=True),
        Case("reversal B → −B", "field history", ("converged",),
             "relaxed at φ = 90°, Λ = 10, then B flipped and relaxed from that state: the torque rotates the "
             "rod through the clamp axis to the mirror image (φ = −90°); a solver that stalls near the "
             "straight state or settles elsewhere fails the tip check", _reversal_cell, quick=True),
        Case("Λ 0.1 → 10 (×100)", "field history", ("converged",),
             "warm start from the Λ = 0.1 solution, field stepped up 100×: the first Newton step is far "
             "outside its basin; the energy guard must shrink the pseudo-time step, not diverge",
             functools.partial(_step_cell, 0.1, 10.0), quick=True),
        Case("Λ 10 → 0.1 (×1/100)", "field history", ("converged",),
             "warm start from the Λ = 10 solution, field stepped down 100×: the rod springs back",
             functools.partial(_step_cell, 10.0, 0.1)),
        Case("Λ 10 → 1000 (×100)", "field history", ("converged",),
             "warm start from Λ = 10, field stepped up 100× into the boundary-layer regime",
             functools.partial(_step_cell, 10.0, 1000.0)),
    ]


def _zero_field_cell(device: str) -> dict:
    spec = cantilever_spec(segments=100)
    st = planar(spec, PHI_REF, 0.0, device)
    x = st.state.x.numpy()
    rest = st.model.state().x.numpy()
    dev = float(np.max(np.abs(x - rest))) / spec.length
    checks = [Check("max |x − x_rest| / L", dev, 1e-15),
              Check("iterations", float(st.result.iterations[0]), 1)]
    return measure(st, tip_error_deg=abs(math.degrees(tip_angle(st))), tip_error_l=dev, checks=checks)


def _reversal_cell(device: str) -> dict:
    spec = cantilever_spec(segments=100)
    first = planar(spec, math.pi / 2, LOAD_REF, device)
    st = planar(spec, -math.pi / 2, LOAD_REF, device, state=first.state, model=first.model)
    th_ref, tip_ref = closed_form(math.pi / 2, LOAD_REF, sign=-1.0)
    err = abs(math.degrees(tip_angle(st) - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    st.extra = {"before": {"status": first.result.status[0], "iterations": int(first.result.iterations[0]),
                           "tip_angle_deg": math.degrees(tip_angle(first)) if first.result.converged else None}}
    checks = [Check("tip angle error [deg] vs mirrored eq. 41", err, 0.01)]
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks)


def _step_cell(lam0: float, lam1: float, device: str) -> dict:
    spec = cantilever_spec(segments=100)
    first = planar(spec, PHI_REF, lam0, device)
    st = planar(spec, PHI_REF, lam1, device, state=first.state, model=first.model)
    th_ref, tip_ref = closed_form(PHI_REF, lam1)
    err = abs(math.degrees(tip_angle(st) - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    st.extra = {"before": {"status": first.result.status[0], "iterations": int(first.result.iterations[0])}}
    bound = 0.01 if lam1 <= 100 else 0.02
    return measure(st, tip_error_deg=err, tip_error_l=err_l,
                    checks=[Check("tip angle error [deg] vs eq. 41", err, bound)])


def _curved_cases() -> list[Case]:
    return [
        Case("rest curvature, no field", "curvature, twist", ("converged",),
             "κ̄ = (3, 4)/L about (d1, d2): the rest state is a stress-free circular arc of radius L/5 in a "
             "tilted plane; it must be recognised at once and its tip chord equal 2 sin(|κ|L/2)/|κ| "
             "to O((|κ|h)²)", _curved_rest_cell, quick=True),
        Case("rest curvature + field", "curvature, twist", ("converged",),
             "planar precurved rod κ̄2 L = 1 in φ = 135°, Λ = 10: θ'' + Λ sin(φ − θ) = 0, θ(0) = 0, "
             "θ'(L) = κ̄2 (scipy solve_bvp reference, O(h²))", _curved_field_cell, quick=True),
        Case("twist β=150° Λt=5", "curvature, twist", ("converged",),
             "rectangular strip (1 mm along d1, 0.25 mm along d2) magnetised along d1, field in the cross-section "
             "plane: the torque is axial, the rod stays straight and twists by ψ with GJ ψ'' + MBA sin(β − ψ) = 0, "
             "i.e. eq. 41 with Λ_t = MBAL²/(GJ); bending about d2, the only other way to turn d1, is 14× stiffer",
             functools.partial(_twist_cell, math.radians(150.0), 5.0), quick=True),
        Case("twist β=180° Λt=2.6", "curvature, twist", ("converged",),
             "antiparallel transverse field above Λ_t,cr = π²/4: the untwisted state is a saddle in twist; "
             "the solver must escape to the twisted branch (eq. 56 for ψ, either sense)",
             functools.partial(_twist_cell, math.pi, 2.6), quick=True),
        Case("twist β=180°, thin side on d1", "curvature, twist", ("converged",),
             "the same field on the strip turned 90° (0.25 mm along d1): bending about d2 (E·I2 ≈ 0.9 G·J) "
             "turns d1 as cheaply as twist, both modes are unstable (Λ_b ≈ 2.9 > π²/4) and the rod buckles "
             "laterally and twists (no closed form); it must end on a stable equilibrium, λ_min(H) > 0",
             _lateral_cell),
        Case("helix under gravity", "curvature, twist", ("converged",),
             "PyElastica #299: a 1 m steel helix (κ̄ = (0, 20, 10) 1/m, E = 200 GPa, ratio 1.6e7) sagging "
             "under its weight (ρgAL³/(EI) ≈ 6); at equilibrium the clamp carries the whole weight ρAgL",
             _helix_cell),
    ]


def _curved_rest_cell(device: str) -> dict:
    wr = warp_rods_module()
    length, n = 0.0246, 100
    kappa = np.array([3.0, 4.0]) / length
    b = wr.RodBuilder()
    b.add_rod(length=length, segments=n, section=wr.CircularSection(0.4e-3), youngs_modulus=909e3,
              rest_curvature=tuple(kappa))
    model = b.finalize(device)
    st = relax(model, model.control(wr.UniformField([0.0, 0.0, 0.0], 1, device)), device)
    k = float(np.linalg.norm(kappa))
    chord_ref = 2.0 * math.sin(k * length / 2.0) / k
    from warp_rods import analysis

    x = analysis.centerline(model, st.state)
    chord = float(np.linalg.norm(x[-1] - x[0]))
    err_l = abs(chord - chord_ref) / length
    h = length / n
    checks = [Check("|tip chord − 2 sin(|κ|L/2)/|κ|| / L", err_l, (k * h) ** 2 / 24.0 * 1.01 + 1e-14),
              Check("iterations", float(st.result.iterations[0]), 1)]
    return measure(st, tip_error_l=err_l, checks=checks)


@functools.lru_cache(maxsize=None)
def _curved_bvp(phi: float, load: float, k: float):
    """θ(s), x(s), y(s) / L of the precurved elastica: θ'' = −Λ sin(φ − θ), θ(0) = 0, θ'(1) = k."""
    from scipy.integrate import solve_bvp

    def fun(s, y):
        return np.vstack([y[1], -load * np.sin(phi - y[0]), np.cos(y[0]), np.sin(y[0])])

    def bc(ya, yb):
        return np.array([ya[0], yb[1] - k, ya[2], ya[3]])

    s = np.linspace(0.0, 1.0, 201)
    import analytic

    th_l = float(analytic.tip_angle(phi, load))
    guess = np.vstack([th_l * (2 * s - s * s), th_l * (2 - 2 * s), s, 0.5 * s * s])
    sol = solve_bvp(fun, bc, s, guess, tol=1e-10, max_nodes=200_000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp reference failed: {sol.message}")
    return sol


def _curved_field_cell(device: str) -> dict:
    wr = warp_rods_module()
    spec = cantilever_spec(segments=100)
    k = 1.0  # κ̄2·L
    b = wr.RodBuilder()
    b.add_rod(length=spec.length, segments=spec.segments, section=spec.section(), youngs_modulus=spec.youngs_modulus,
              magnetization=(0.0, 0.0, spec.magnetization), rest_curvature=(0.0, k / spec.length))
    model = b.finalize(device)
    from warp_rods.rod.presets import planar_field

    st = relax(model, model.control(planar_field(spec, PHI_REF, LOAD_REF, device)), device)
    sol = _curved_bvp(PHI_REF, LOAD_REF, k)
    s_last = 1.0 - 0.5 / spec.segments  # the last edge's direction is θ at its midpoint
    th_ref = float(sol.sol(s_last)[0])
    tip_ref = np.array([float(sol.sol(1.0)[2]), float(sol.sol(1.0)[3]), 0.0])
    err = abs(math.degrees(tip_angle(st) - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    return measure(st, tip_error_deg=err, tip_error_l=err_l,
                    checks=[Check("tip angle error [deg] vs solve_bvp", err, 0.01),
                            Check("tip position error [L] vs solve_bvp", err_l, 1e-4)])


def _twist_model(device: str, *, thin_along_d1: bool):
    from warp_rods.rod.presets import cantilever_model

    # thin_along_d1=False: thickness 1 mm along d1, width 0.25 mm along d2, so turning d1 by bending
    # (about d2, E·I2) is 14× stiffer than twisting (G·J) and the straight twisted rod is the stable
    # branch. thin_along_d1=True swaps the sides: E·I2 ≈ 0.9 G·J, bending competes with twist.
    w, t = (1e-3, 0.25e-3) if thin_along_d1 else (0.25e-3, 1e-3)
    spec = cantilever_spec(segments=100, radius=None, width=w, thickness=t, magnetization_dir=(1.0, 0.0, 0.0))
    return spec, cantilever_model(spec, device=device)


def _twist_field(spec, beta: float, lam_t: float, device: str):
    wr = warp_rods_module()
    sec = spec.section()
    gj = spec.youngs_modulus / (2.0 * (1.0 + spec.poisson_ratio)) * sec.torsion_constant
    b = lam_t * gj / (spec.magnetization * sec.area * spec.length**2)
    # d1 = +y at the base; β measured about +x from d1 toward d2 = +z
    return wr.UniformField([0.0, b * math.cos(beta), b * math.sin(beta)], 1, device)


def _twist_cell(beta: float, lam_t: float, device: str) -> dict:
    from warp_rods import analysis

    spec, model = _twist_model(device, thin_along_d1=False)
    control = model.control(_twist_field(spec, beta, lam_t, device))
    st = relax(model, control, device)
    d1, _, _ = analysis.material_frames(model, st.state)
    psi = math.atan2(d1[-1, 2], d1[-1, 1])
    import analytic

    ref = float(analytic.tip_angle(beta, lam_t))
    if beta == math.pi and psi < 0.0:
        ref = -ref  # buckled in twist: either sense
    err = abs(math.degrees(psi - ref))
    x = st.state.x.numpy()
    off_axis = float(np.max(np.abs(x[:, 1:]))) / spec.length
    checks = [Check("ψ(L) error [deg] vs eq. 41 with Λ_t", err, 0.01 if beta < math.pi else 0.05),
              Check("max |y|, |z| / L (stays straight)", off_axis, 1e-12)]
    if beta == math.pi:
        checks.append(Check("1 − escapes", 1.0 - float(st.result.escapes[0]), 0))
    return measure(st, tip_error_deg=err, checks=checks, extra={"psi_deg": math.degrees(psi), "lambda_t": lam_t})


def _lateral_cell(device: str) -> dict:
    from warp_rods.analysis.stability import smallest_eigenvalue

    spec, model = _twist_model(device, thin_along_d1=True)
    control = model.control(_twist_field(spec, math.pi, 2.6, device))
    st = relax(model, control, device)
    lam_min = smallest_eigenvalue(model, st.state, control)
    x = st.state.x.numpy()
    off_axis = float(np.max(np.abs(x[:, 1:]))) / spec.length
    scale = float(model.rod_force_scale.numpy()[0]) / spec.length  # E·I/L³ [N/m]
    checks = [Check("−λ_min(H)/(E·I/L³) (stable: < 0)", -lam_min / scale, 0.0),
              Check("1 − escapes", 1.0 - float(st.result.escapes[0]), 0)]
    return measure(st, checks=checks, extra={"lambda_min_over_EI_L3": lam_min / scale, "off_axis_over_L": off_axis})


def _helix_cell(device: str) -> dict:
    wr = warp_rods_module()
    from warp_rods import analysis

    length, r, rho, e_mod, g = 1.0, 0.5e-3, 7850.0, 2e11, 9.81
    b = wr.RodBuilder()
    b.set_gravity((0.0, 0.0, -g))
    b.add_rod(length=length, segments=200, section=wr.CircularSection(r), youngs_modulus=e_mod, poisson_ratio=0.3,
              density=rho, rest_curvature=(0.0, 20.0), rest_twist=10.0)
    model = b.finalize(device)
    control = model.control(None)
    st = relax(model, control, device)
    weight = rho * math.pi * r * r * length * g
    reaction = analysis.base_reaction(model, st.state, control)["force"]
    err = abs(reaction[2] - weight) / weight
    side = math.hypot(reaction[0], reaction[1]) / weight
    load = rho * g * math.pi * r * r * length**3 / (e_mod * math.pi * r**4 / 4.0)
    return measure(st, checks=[Check("|R_z − ρAgL| / ρAgL (clamp carries the weight)", err, 1e-6),
                                Check("|R_xy| / ρAgL", side, 1e-6)],
                    extra={"gravity_load": load})


def _explicit_cases() -> list[Case]:
    out = [
        Case("FIRE ratio=1e2", "explicit FIRE", ("converged",),
             "soft, stubby rod (N = 20): the axial CFL limit h/√(E/ρ) is close to the bending time scale, "
             "so 50,000 steps suffice (~5,000 needed)", functools.partial(_explicit_cell, 1e2), solver="explicit",
             quick=True),
        Case("FIRE ratio=1e6", "explicit FIRE", ("not converged",),
             "dt ≤ h/√(E/ρ) while relaxation takes ~L²√(ρA/(EI)): steps ∝ N·√ratio ≈ 100× more than at "
             "1e2; 50,000 steps are not enough (PyElastica #25: a stiff suture needing dt = 1e-8·dl)",
             functools.partial(_explicit_cell, 1e6), solver="explicit"),
        Case("FIRE ratio=1e8", "explicit FIRE", ("not converged",),
             "1000× more steps than at 1e2: after 50,000 steps the rod has barely started to bend; the "
             "solver must say so rather than report the half-bent shape", functools.partial(_explicit_cell, 1e8),
             solver="explicit", quick=True),
    ]
    return out


def _explicit_cell(ratio: float, device: str) -> dict:
    spec = stiff_spec(ratio, segments=20)
    st = planar(spec, PHI_REF, LOAD_REF, device, explicit=True, max_steps=50_000)
    th_ref, tip_ref = closed_form(PHI_REF, LOAD_REF)
    err = abs(math.degrees(tip_angle(st) - th_ref))
    err_l = float(np.linalg.norm(tip_over_l(st, spec.length) - tip_ref))
    checks = []
    if st.result.converged:
        checks.append(Check("tip angle error [deg] vs eq. 41 (N = 20: O(h²) 0.042°)", err, 0.05))
    else:
        # honest NOT_CONVERGED: the reported residual really is above the tolerance
        checks.append(Check("tolerance − residual (< 0 when not converged)",
                            float(st.result.tolerance[0] - st.result.residual[0]), 0.0))
    return measure(st, tip_error_deg=err, tip_error_l=err_l, checks=checks)


def _guard_cases() -> list[Case]:
    return [
        Case("|B|=1e300 T implicit", "guards", ("failed", "diverged"),
             "a field 1e300 T (Λ ~ 1e305): energies overflow, every trial step is non-finite; the energy "
             "guard rejects them until the pseudo-time step collapses (FAILED) and the returned state is "
             "the finite initial one — never a NaN shape reported as converged",
             functools.partial(_absurd_cell, False), quick=True),
        Case("|B|=1e300 T explicit", "guards", ("diverged", "failed"),
             "the explicit step limit is computed from the elastic stiffness only: the first step "
             "overflows, and the solver must report DIVERGED", functools.partial(_absurd_cell, True),
             solver="explicit", quick=True),
    ]


def _absurd_cell(explicit: bool, device: str) -> dict:
    wr = warp_rods_module()
    from warp_rods.rod.presets import cantilever_model

    spec = cantilever_spec(segments=20)
    model = cantilever_model(spec, device=device)
    control = model.control(wr.UniformField([1e300 * math.cos(PHI_REF), 1e300 * math.sin(PHI_REF), 0.0], 1, device))
    st = relax(model, control, device, explicit=explicit, max_steps=1_000)
    finite = bool(np.all(np.isfinite(st.state.x.numpy())))
    checks = []
    if not explicit:
        checks.append(Check("state not finite (0 = finite)", 0.0 if finite else 1.0, 0.0))
    return measure(st, checks=checks)


def build_cases() -> list[Case]:
    """Every cell of the matrix, in print order."""
    return (_stiffness_cases() + _youngs_cases() + _load_cases() + _segments_cases() + _antiparallel_cases()
            + _critical_cases() + _history_cases() + _curved_cases() + _explicit_cases() + _guard_cases()
            + contact_cases())  # issue 10: bench/stability/contact.py


CASES: list[Case] = build_cases()
QUICK_CASES: list[Case] = [c for c in CASES if c.quick]

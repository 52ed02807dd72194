"""Dead loads (:class:`warp_rods.terms.load.PointLoadTerm`).

Reference: the linear cantilever with a tip load P, δ = P L³/(3 E I) (Euler–Bernoulli). The load is
small (P L²/(E I) = 1e-4) so the geometric nonlinearity, O((P L²/E I)²) relative, is ~1e-9, far
below the discretisation error. The discrete tip deflection of this DER scheme (clamp acting at
s = 0 over half an edge) is measured to be δ_h = δ (1 + 1/(2 N²)) — second order in h — so the
bound 1e-3 relative at N = 40 (measured 3.1e-4) and an observed order of 2 ± 0.1 are both tight
tests of the load's sign, magnitude and node.
"""

import math

import numpy as np
import pytest

import warp_rods as wr
from warp_rods.analysis import checks
from warp_rods.rod.presets import CantileverSpec, cantilever_model
from warp_rods.terms import default_terms
from warp_rods.terms.load import PointLoadTerm, base_node, tip_node


def _tip_deflection(segments: int, direction=(0.0, -1.0, 0.0)):
    spec = CantileverSpec(segments=segments)
    model = cantilever_model(spec)
    control = model.control()
    ei, length = spec.bending_stiffness, spec.length
    p = 1e-4 * ei / length**2  # N
    load = PointLoadTerm(model, [tip_node(model)], p * np.asarray(direction))
    state = model.state()
    result = wr.SolverImplicit(model, default_terms(model, control) + [load]).relax(state, control)
    assert result.converged, result.summary()
    tip = state.x.numpy()[tip_node(model)]
    return tip, p * length**3 / (3.0 * ei), length


def test_cantilever_tip_load_matches_beam_theory_with_order_two():
    errs = {}
    for n in (20, 40):
        tip, ref, length = _tip_deflection(n)
        errs[n] = abs(-tip[1] / ref - 1.0)
        assert abs(tip[2]) < 1e-14 * length  # stays in the plane of the load
    assert errs[40] < 1e-3, errs
    order = math.log2(errs[20] / errs[40])
    assert abs(order - 2.0) < 0.1, (errs, order)


def test_out_of_plane_load_bends_out_of_plane():
    tip, ref, _ = _tip_deflection(40, direction=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(tip[2] / ref, 1.0, rtol=1e-3)
    assert abs(tip[1]) < 1e-12 * ref


def test_energy_and_gradient_are_minus_f_dot_x():
    """Energy −Σ F·x and gradient −F, against finite differences on a displaced 3D state."""
    spec = CantileverSpec(segments=6)
    model = cantilever_model(spec)
    control = model.control()
    rng = np.random.default_rng(3)
    d = rng.normal(size=model.dof_count) * 1e-4
    d[model.dof_fixed_np == 1] = 0.0
    state = checks.displaced(model, model.state(), control, d)
    nodes = [2, tip_node(model), 2]
    forces = rng.normal(size=(3, 3)) * 1e-3
    term = PointLoadTerm(model, nodes, forces)
    e, g, h = checks.evaluate(model, state, control, [term])
    x = state.x.numpy()
    np.testing.assert_allclose(e[0], -np.sum(forces * x[nodes]), rtol=1e-14)
    g_fd = checks.finite_difference_gradient(model, state, control, [term])
    free = model.dof_fixed_np == 0
    np.testing.assert_allclose(g[free], g_fd[free], rtol=0, atol=1e-7 * np.max(np.abs(forces)))
    assert not np.any(h), "a dead load has no Hessian"


def test_set_changes_the_load_in_place_and_the_graph_replays_it():
    """``set`` writes the same device array (a captured solver graph sees the new value)."""
    spec = CantileverSpec(segments=20)
    model = cantilever_model(spec)
    control = model.control()
    ei, length = spec.bending_stiffness, spec.length
    term = PointLoadTerm(model, [tip_node(model)])
    solver = wr.SolverImplicit(model, default_terms(model, control) + [term])
    array = term.forces
    tips = []
    for p in (1e-4, 2e-4):
        term.set([0.0, -p * ei / length**2, 0.0])
        assert term.forces is array
        state = model.state()
        assert solver.relax(state, control).converged
        tips.append(state.x.numpy()[tip_node(model), 1])
    np.testing.assert_allclose(tips[1] / tips[0], 2.0, rtol=1e-6)  # linear regime


def test_base_reaction_balances_the_load():
    spec = CantileverSpec(segments=20)
    model = cantilever_model(spec)
    control = model.control()
    f = np.array([1e-5, -2e-5, 0.5e-5])
    term = PointLoadTerm(model, [tip_node(model)], f)
    terms = default_terms(model, control) + [term]
    state = model.state()
    assert wr.SolverImplicit(model, terms).relax(state, control).converged
    from warp_rods.analysis import base_reaction

    r = base_reaction(model, state, control, terms)
    np.testing.assert_allclose(r["force"], -f, rtol=1e-12)
    tip = state.x.numpy()[tip_node(model)] - state.x.numpy()[base_node(model)]
    np.testing.assert_allclose(r["moment"], -np.cross(tip, f), rtol=1e-12, atol=1e-20)


@pytest.mark.parametrize(
    "nodes, forces, match",
    [
        ([], None, "nodes"),
        ([1.5], None, "nodes"),
        ([-1], None, "nodes"),
        ([21], None, "nodes"),
        ([3], [1.0, 2.0], "forces"),
        ([3], [np.nan, 0.0, 0.0], "forces"),
        ([3, 4], np.zeros((3, 3)), "forces"),
    ],
)
def test_bad_input_names_the_parameter(nodes, forces, match):
    model = cantilever_model(CantileverSpec(segments=20))
    with pytest.raises(ValueError, match=match):
        PointLoadTerm(model, nodes, forces)

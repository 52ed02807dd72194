"""The contract every energy term implements (see :class:`Term`)."""

from __future__ import annotations

import warp as wp

from .assembly import Assembly


class Term:
    """Base class of an energy term (the contract every term implements).

    ``evaluate`` adds E, ∂E/∂q and (if ``hessian``) the lower band of ∂²E/∂q² for rods whose
    ``active`` flag is set; ``energy`` adds E only. Both accumulate per rod.

    Hooks the solvers call (defaults do nothing):

    Each ``relax`` call is one increment (one load or boundary-condition step).

    * :meth:`begin_increment` once per ``relax`` call, on the incoming state: the configuration
      at the START of the increment, before the boundary conditions of the new increment (base
      pose, rigid carry, prescribed nodes) are applied; outside any captured graph. Take
      references that the increment's motion is measured from (friction's reference
      configuration: the carry and the prescribed motion are part of the slip).
    * :meth:`begin_relax` once per ``relax`` call, after the base pose is applied (the state the
      iterations start from), outside any captured graph: check that state, take lagged data
      that hold for a whole increment (a contact candidate set).
    * :meth:`begin_step` at the start of every iteration (inside the captured graph, so only
      kernel launches): update quantities lagged by one iterate (friction's normal force, the
      lagged field of the torque-only model).
    * :meth:`limit_step` after the trial state is formed (``has_step_limit`` True only): write
      into ``limit`` (per rod, initialised to 1) the largest fraction in (0, 1] of the straight
      path from ``state`` to ``trial`` that is admissible (e.g. before any contact sample point
      reaches a wall); the solver rescales the step and forms the trial again. The solvers also
      call it on the rigid carry of a moved base, and :meth:`check_jump` on the jumps of node 0 and
      of prescribed nodes that remain where the carry was skipped.

    Metadata (instead of ``isinstance`` checks): ``internal`` (elastic energy of the rod itself,
    True) or external load (False); ``conservative`` (False: the term's "energy" is an
    incremental potential with lagged data, e.g. friction or the lagged torque-only field);
    ``field_linear`` (True: the energy is linear in the applied field B, so scaling B scales the
    term: what linear buckling analysis varies).

    Writing a term: put the energy density in one ``@wp.func`` that both the eval kernel and the
    energy-only kernel call (so the line search sees exactly the energy the gradient belongs to),
    check it with :func:`warp_rods.analysis.checks.finite_difference_gradient`, and add one line to
    :func:`warp_rods.terms.default_terms`.
    """

    name = "term"
    internal = False
    conservative = True
    has_step_limit = False
    field_linear = False

    def evaluate(self, model, state, control, out: Assembly, active: wp.array, hessian: bool = True) -> None:
        raise NotImplementedError

    def energy(self, model, state, control, energy: wp.array, energy_abs: wp.array, active: wp.array) -> None:
        raise NotImplementedError

    def begin_increment(self, model, state, control) -> None:
        """Once per relaxation, on the incoming state before the base pose is applied (not captured)."""

    def begin_relax(self, model, state, control) -> None:
        """Once per relaxation, after the base pose is applied, before the first iteration (not captured)."""

    def begin_step(self, model, state, control, active: wp.array) -> None:
        """At the start of every iteration (captured: kernel launches only, no allocation)."""

    def check_jump(self, model, before, after, control) -> None:
        """After the base pose is applied (``has_step_limit`` terms, uncaptured): raise ValueError
        if the motion ``before`` → ``after`` that the boundary conditions imposed (node 0 put on the
        base, prescribed nodes put at their values, where the checked carry was skipped) is not
        admissible (e.g. a node that jumped across a wall)."""

    def limit_step(self, model, state, trial, control, limit: wp.array, active: wp.array) -> None:
        """Lower ``limit[rod]`` (initialised to 1) to the admissible fraction of the path state → trial."""

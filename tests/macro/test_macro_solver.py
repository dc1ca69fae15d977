"""Step control: Newton failure cuts the step with a message, and gives up with a clear error."""

import pytest

from icebond.macro import meshes
from icebond.macro.card import MaterialCard
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import law_from_card
from icebond.macro.loads import Dirichlet, LoadSet, Pressure
from icebond.macro.solver import Controls, ConvergenceError, Problem, TimeStepping


def card(A):
    return MaterialCard.from_dict(
        {"law": "norton", "elastic": {"youngs_modulus": 3e8, "poisson": 0.3}, "norton": {"A": A, "n": 5.0}}
    )


def tube(A):
    disc = Discretisation(meshes.rectangle(1.0, 2.0, 0.0, 0.1, 4, 1), "axisymmetric", 2)
    loads = LoadSet(disc, [Dirichlet("bottom", ("z",)), Dirichlet("top", ("z",))], [Pressure("right", 1e6)])
    return Problem(disc, law_from_card(card(A)), loads)


def test_newton_failure_is_retried_then_reported():
    messages = []
    # one Newton iteration is not enough for a strongly nonlinear creep step: every try fails
    controls = Controls(10.0, dt_initial=1.0, dt_min=0.1, max_iterations=1, tolerance=1e-10)
    with pytest.raises(ConvergenceError, match=r"Newton did not converge at t = .* dt_min = 0.1 s reached"):
        TimeStepping(tube(1e-30), controls, log=messages.append).run()
    assert messages and all("retrying with dt" in m for m in messages)


def test_adaptive_steps_follow_the_creep_increment():
    sim = TimeStepping(tube(1e-36), Controls(1000.0, dt_initial=1e-3, creep_increment=1e-3))
    incs = []
    sim.outputs.append(
        __import__("icebond.macro.solver", fromlist=["Output"]).Output(
            lambda _, s: incs.append((s.dt, float(s.creep_increment.max())))
        )
    )
    state = sim.run()
    assert state.t == pytest.approx(1000.0)
    assert max(d for _, d in incs) <= 2e-3 + 1e-12  # reject_factor x target
    assert incs[-1][0] > 100 * incs[1][0]  # steps grew as creep slowed

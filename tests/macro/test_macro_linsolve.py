"""Linear solvers: the AMG-preconditioned iterative path against the direct one, and its failure report.

Both paths solve the same Newton iterations to the same nonlinear tolerance (relative residual 1e-8);
the iterative one stops each linear solve at a tenth of that, so the two displacement histories differ
by the Newton tolerance times the conditioning, not by the linear solver.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from icebond.macro import meshes
from icebond.macro.card import MaterialCard
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import law_from_card
from icebond.macro.linsolve import LinearSolver, LinearSolverOptions
from icebond.macro.loads import Dirichlet, LoadSet, Pressure
from icebond.macro.model import ModelError, parse_model
from icebond.macro.silo import SiloModel
from icebond.macro.silo import build as build_silo
from icebond.macro.solver import Controls, ConvergenceError, Output, Problem, TimeStepping

EL = {"youngs_modulus": 8.0e8, "poisson": 0.3}
PR = {"shear_weights": [0.25, 0.15], "times": [3600.0, 86400.0]}
NO = {"A": 5.0e-28, "n": 3.0}
CARDS = {
    "elastic": {"law": "elastic", "elastic": EL},
    "prony": {"law": "prony", "elastic": EL, "prony": PR},
    "norton": {"law": "norton", "elastic": EL, "norton": NO},
    "prony-norton": {"law": "prony-norton", "elastic": EL, "prony": PR, "norton": NO},
    # creep that relaxes the stress within one step: the tangent moves far from the glassy one at t = 0
    "fast-norton": {"law": "norton", "elastic": EL, "norton": {"A": 1.0e-25, "n": 3.0}},
    "norton-branches": {
        "law": "norton-branches",
        "elastic": EL,
        "branches": {"weights": [0.4, 0.3], "rates": [1e-3, 1e-5], "n": 0.4, "hardening": 0.4},
    },
}


def quarter_ring(linear_solver, law="prony-norton", n=5):
    """The benchmark's frozen wall (quarter ring a = 3.5 m, b = 6.5 m, 6 m high, symmetry planes,
    earth pressure growing with depth), P2 tetrahedra: 3,993 DOFs for n = 5."""
    mesh = meshes.annular_sector_3d(3.5, 6.5, 6.0, n, n, n)
    disc = Discretisation(mesh, "3d", 2)
    bcs = [Dirichlet("bottom", ("z",)), Dirichlet("x_axis", ("y",)), Dirichlet("y_axis", ("x",))]
    loads = LoadSet(disc, bcs, [Pressure("outer", 1.8e6 + 1.8e4 * 6.0, gradient=(0.0, 0.0, -1.8e4))])
    return Problem(disc, law_from_card(MaterialCard.from_dict(CARDS[law])), loads, linear_solver=linear_solver)


def history(prob, steps=4, dt=3600.0):
    out = []
    TimeStepping(
        prob,
        Controls(steps * dt, dt_initial=dt, dt_max=dt, fixed_steps=True),
        [Output(lambda _, s: out.append((s.u.copy(), s.stress.copy())))],
    ).run()
    return out


def test_iterative_matches_direct_on_a_3d_creep_history():
    """Four creep steps of the 3D wall: displacements within 1e-6 and stresses within 1e-5 of the
    largest value (measured: 1.0e-9 and 1.3e-9); the AMG hierarchy is reused across iterations/steps."""
    direct, iterative = quarter_ring("direct"), quarter_ring("iterative")
    ref, got = history(direct), history(iterative)
    assert iterative.solver.method == "iterative" and direct.solver.method == "direct"
    assert iterative.solver.factorisations == 0 and iterative.solver.krylov_iterations > 0
    assert 1 <= iterative.solver.amg_setups < iterative.solver.solves
    assert len(ref) == len(got) == 5
    umax = max(np.abs(u).max() for u, _ in ref)
    smax = max(np.abs(s).max() for _, s in ref)
    du = max(np.abs(u1 - u0).max() for (u0, _), (u1, _) in zip(ref, got))
    ds = max(np.abs(s1 - s0).max() for (_, s0), (_, s1) in zip(ref, got))
    assert du < 1e-6 * umax, du / umax
    assert ds < 1e-5 * smax, ds / smax
    assert np.abs(ref[-1][0] - ref[1][0]).max() > 1e-3 * umax  # it did creep


def test_hierarchy_is_rebuilt_when_the_tangent_changes():
    """Fast Norton creep (the strain grows 16-fold in four steps): the hierarchy built for the glassy
    tangent at t = 0 gets too slow and is rebuilt; the answer still matches the direct solver."""
    direct, iterative = quarter_ring("direct", "fast-norton", n=3), quarter_ring("iterative", "fast-norton", n=3)
    ref, got = history(direct), history(iterative)
    assert np.abs(ref[-1][0]).max() > 10 * np.abs(ref[0][0]).max()
    assert iterative.solver.amg_setups >= 2
    umax = max(np.abs(u).max() for u, _ in ref)
    assert max(np.abs(u1 - u0).max() for (u0, _), (u1, _) in zip(ref, got)) < 1e-6 * umax


@pytest.mark.parametrize("law", list(CARDS))
def test_assembled_tangent_is_symmetric(law):
    """CG needs a symmetric tangent: every law's assembled consistent tangent, in a creep step after
    the instantaneous load, is symmetric to rounding (< 1e-13 of the largest entry)."""
    prob = quarter_ring("direct", law, n=2)
    state = TimeStepping(prob, Controls(0.0)).run()
    f_ext = prob.loads.external_force(3600.0)
    _, upd, walls, _, _ = prob.evaluate(state.u * 1.01, state, 3600.0, f_ext)
    K = prob.matrix(upd, walls)
    assert abs(K - K.T).max() < 1e-13 * abs(K).max()


def test_non_convergent_iterative_solve_is_a_clear_error():
    prob = quarter_ring(LinearSolverOptions("iterative", max_iterations=2), "elastic", n=3)
    with pytest.raises(
        ConvergenceError,
        match=r"at t = 0 s .*iterative linear solver \(CG with "
        r"smoothed-aggregation AMG\) did not converge: relative residual .* after 2 "
        r"iterations, needed .*max_iterations = 2",
    ):
        TimeStepping(prob, Controls(3600.0, dt_initial=3600.0)).run()


def test_iterative_gmres_with_a_wall_matches_direct():
    """The Coulomb wall makes the tangent non-symmetric (GMRES): silo at t = 0, same settlement."""
    card = MaterialCard.from_dict({"law": "elastic", "elastic": {"youngs_modulus": 5.0e7, "poisson": 0.3}})
    model = SiloModel(2.0, 12.0, 1600.0, 0.4, 0.0, radial_elements=4, vertical_elements=12)
    probs = {m: build_silo(card, model, linear_solver=m) for m in ("direct", "iterative")}
    u = {m: TimeStepping(p, Controls(0.0)).run().u for m, p in probs.items()}
    assert probs["iterative"].solver.amg_setups >= 1 and not probs["iterative"].solver.symmetric
    assert np.abs(u["iterative"] - u["direct"]).max() < 1e-6 * np.abs(u["direct"]).max()


def test_auto_choice_and_model_file_option():
    auto = LinearSolverOptions()
    assert auto.resolve(19_000, 3) == "direct" and auto.resolve(21_000, 3) == "iterative"
    assert auto.resolve(200_000, 2) == "direct"
    assert LinearSolverOptions(iterative_above=1000).resolve(1001, 2) == "iterative"
    prob = quarter_ring(None, "elastic", n=2)
    TimeStepping(prob, Controls(0.0)).run()
    assert prob.solver.method == "direct"
    base = {
        "model": "custom",
        "custom": {
            "formulation": "3d",
            "duration": 1.0,
            "order": 1,
            "mesh": {"generator": "box", "lengths": [1, 1, 1], "n": [2, 2, 2]},
        },
    }
    _, m = parse_model(base)
    assert m.linear_solver == LinearSolverOptions()
    base["custom"]["linear_solver"] = {"method": "iterative", "max_iterations": 50}
    _, m = parse_model(base)
    assert m.linear_solver == LinearSolverOptions("iterative", max_iterations=50)
    base["custom"]["linear_solver"] = {"method": "amg"}
    with pytest.raises(
        ModelError,
        match=r"custom.linear_solver.*method 'amg': expected one of auto, "
        "direct, iterative",
    ):
        parse_model(base)


def counted_modes(monkeypatch):
    """Counts the calls of Discretisation.rigid_body_modes (the AMG's near-null space)."""
    calls = []
    original = Discretisation.rigid_body_modes

    def counting(self):
        calls.append(1)
        return original(self)

    monkeypatch.setattr(Discretisation, "rigid_body_modes", counting)
    return calls


@pytest.mark.parametrize("method", [None, "direct"])
def test_direct_path_never_builds_the_near_null_space(monkeypatch, method):
    """ "auto" below the threshold and "direct": the rigid-body modes are never computed."""
    calls = counted_modes(monkeypatch)
    prob = quarter_ring(method, "prony-norton", n=2)
    history(prob, steps=2)
    assert prob.solver.method == "direct" and prob.solver.solves > 0
    assert calls == []


def test_iterative_path_builds_the_near_null_space_once(monkeypatch):
    calls = counted_modes(monkeypatch)
    prob = quarter_ring("iterative", "fast-norton", n=2)
    assert calls == []
    history(prob, steps=3)
    assert prob.solver.amg_setups >= 2 and len(calls) == 1


def tangent_system(law="prony-norton", n=2):
    """A creep-step tangent of the 3D wall and its right-hand side (free DOFs), with the problem."""
    prob = quarter_ring("direct", law, n=n)
    state = TimeStepping(prob, Controls(0.0)).run()
    f_ext = prob.loads.external_force(3600.0)
    _, upd, walls, r, _ = prob.evaluate(state.u * 1.01, state, 3600.0, f_ext)
    return prob, prob.matrix(upd, walls), r[prob.free]


def iterative_solver(prob, **kw):
    kw = {
        "options": "iterative",
        "dim": 3,
        "near_nullspace": prob.disc.rigid_body_modes,
        "free": prob.free,
        "blocksize": prob.disc.node_blocksize(),
        **kw,
    }
    return LinearSolver(**kw)


def test_repeated_amg_setups_reuse_the_constrained_set():
    """The constrained DOFs and the restricted near-null space are computed at the first set-up only
    (the same arrays at every later one, the modes built once); a rebuilt hierarchy gives bit for bit
    the answer of a fresh solver."""
    prob, K, b = tangent_system()
    calls = []
    solver = iterative_solver(prob, near_nullspace=lambda: calls.append(1) or prob.disc.rigid_body_modes())
    target = 1e-8 * np.linalg.norm(b)
    x0 = solver.solve(K, b, target=target)
    constrained, B = solver._amg_space
    assert np.array_equal(constrained, prob.system.constrained)
    for _ in range(2):
        solver.reset()  # drops the hierarchy: the next solve sets it up again
        x = solver.solve(K, b, target=target)
        assert solver._amg_space[0] is constrained and solver._amg_space[1] is B
        assert np.array_equal(x, x0)
    assert solver.amg_setups == 3 and calls == [1]
    assert np.array_equal(iterative_solver(prob).solve(K, b, target=target), x0)


def captured_amg_input(monkeypatch):
    """The matrix and near-null space the AMG hierarchy is built from."""
    import pyamg

    seen = {}
    original = pyamg.smoothed_aggregation_solver

    def capture(A, B=None, **kw):
        seen["A"], seen["B"] = A, B
        return original(A, B=B, **kw)

    monkeypatch.setattr(pyamg, "smoothed_aggregation_solver", capture)
    return seen


def test_near_null_space_rows_follow_the_free_dofs(monkeypatch):
    """With constrained DOFs the hierarchy is built in the full numbering: the near-null space is the
    rigid-body modes at the free DOFs and zero at the constrained ones, which are decoupled unit-scaled
    rows of the matrix.  With every DOF free but listed in another order, the near-null space rows are
    those of free (the system's row i is DOF free[i]), and the solution is the permuted one."""
    prob, K, b = tangent_system("elastic")
    modes = prob.disc.rigid_body_modes()
    seen = captured_amg_input(monkeypatch)
    iterative_solver(prob).solve(K, b, target=1e-10 * np.linalg.norm(b))
    free, con = prob.free, prob.system.constrained
    assert seen["B"].shape == modes.shape
    assert np.array_equal(seen["B"][free], modes[free]) and not seen["B"][con].any()
    full = seen["A"].tocsr()  # node blocks (BSR) store zeros: compare values, not structure
    assert np.array_equal(full[free][:, free].toarray(), K.toarray())
    assert not full[con][:, free].count_nonzero() and not full[free][:, con].count_nonzero()
    off = full[con][:, con].toarray()
    d = np.abs(K.diagonal()).mean()
    assert np.array_equal(off, np.diag(np.full(con.size, d)))

    # every DOF free, in a permuted order: the free system of the DOFs `order` (a tangent without
    # constraints would be singular, so the constrained DOFs get a stiff diagonal)
    N = prob.disc.ndofs
    full_K = (full + sp.diags(np.isin(np.arange(full.shape[0]), con) * 1e3 * np.abs(K.diagonal()).max())).tocsr()
    full_b = np.zeros(N)
    full_b[free] = b
    order = np.random.default_rng(0).permutation(N)
    ref = iterative_solver(prob, free=np.arange(N)).solve(full_K, full_b, target=1e-10 * np.linalg.norm(b))
    perm = iterative_solver(prob, free=order)
    x = perm.solve(full_K[order][:, order].tocsr(), full_b[order], target=1e-10 * np.linalg.norm(b))
    assert np.array_equal(seen["B"], modes[order])
    assert np.abs(x - ref[order]).max() < 1e-7 * np.abs(ref).max()


def test_near_null_space_without_free_dofs_must_match_the_system():
    prob, K, b = tangent_system("elastic")
    with pytest.raises(
        ValueError,
        match=r"near-null space on \d+ DOFs for a system of \d+ unknowns "
        "needs the free DOFs",
    ):
        iterative_solver(prob, free=None).solve(K, b)
    modes = prob.disc.rigid_body_modes()[prob.free]
    x = LinearSolver(options="iterative", near_nullspace=modes).solve(K, b, target=1e-10 * np.linalg.norm(b))
    assert np.abs(K @ x - b).max() < 1e-8 * np.abs(b).max()

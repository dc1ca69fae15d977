"""Thick-walled cylinder under external pressure: Lamé, mesh convergence, steady Norton creep field."""

import numpy as np
import pytest

from icebond.macro import closed_forms as cf
from icebond.macro import meshes
from icebond.macro.card import MaterialCard
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import law_from_card
from icebond.macro.loads import Dirichlet, LoadSet, Pressure
from icebond.macro.output import element_average
from icebond.macro.shaft import ShaftModel, run_shaft
from icebond.macro.solver import Controls, Output, Problem, TimeStepping

E, NU, P, A_IN, B_OUT = 3.0e8, 0.3, 1.0e6, 1.0, 2.0
ELASTIC = MaterialCard.from_dict({"law": "elastic", "elastic": {"youngs_modulus": E, "poisson": NU}})


def ring(order, nr, card=ELASTIC, formulation="axisymmetric"):
    """Axisymmetric ring with u_z = 0 top and bottom: the plane-strain tube on straight boundaries."""
    if formulation == "axisymmetric":
        mesh = meshes.rectangle(A_IN, B_OUT, 0.0, 0.5 / nr, nr, 1)
        bcs, outer = [Dirichlet("bottom", ("z",)), Dirichlet("top", ("z",))], "right"
    else:
        mesh = meshes.annular_sector_3d(A_IN, B_OUT, 0.25, nr, 2 * nr, 1)
        bcs = [
            Dirichlet("bottom", ("z",)),
            Dirichlet("top", ("z",)),
            Dirichlet("x_axis", ("y",)),
            Dirichlet("y_axis", ("x",)),
        ]
        outer = "outer"
    disc = Discretisation(mesh, formulation, order)
    return disc, Problem(disc, law_from_card(card), LoadSet(disc, bcs, [Pressure(outer, P)]))


def displacement_error(disc, u):
    uq = np.asarray(disc.basis.interpolate(u))
    r = disc.x[0]
    exact = cf.lame_displacement(A_IN, B_OUT, P, E, NU, r)
    return np.sqrt(np.sum((uq[0] - exact) ** 2 * disc.dx) / np.sum(exact**2 * disc.dx))


@pytest.mark.parametrize("order, expected", [(1, 2.0), (2, 3.0)])
def test_lame_mesh_convergence_order(order, expected):
    """L2 displacement error falls as h^(p+1); measured slope within 0.25 of it."""
    errs = []
    for nr in (4, 8, 16):
        disc, prob = ring(order, nr)
        errs.append(displacement_error(disc, TimeStepping(prob, Controls(0.0)).run().u))
    slopes = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert abs(slopes[-1] - expected) < 0.25, (errs, slopes)


def test_lame_stresses_plane_strain_quarter_annulus():
    """Plane strain on the curved quarter annulus (n x n P2, uniform): the stresses along the 45 degree
    radius and the inner-wall convergence against Lamé.  The error is second order, the straight-sided
    chords' geometry error (measured max |sigma - Lamé| / p = 1.88 %, 0.506 %, 0.121 % for n = 8, 16,
    32: ratios 3.7 and 4.2; convergence -0.356 %, -0.089 %, -0.022 %).  Asserted: on 16 x 16 the
    stresses within 0.6 % of p, sigma_z = nu (sigma_r + sigma_theta) within 1e-4 p (measured 3.5e-5) and
    the convergence within 0.1 %, and both errors falling at least 3.5x per halving of h."""
    u_exact = -cf.lame_displacement(A_IN, B_OUT, P, E, NU, A_IN)
    errs, conv = [], []
    for n in (8, 16, 32):
        res = run_shaft(ELASTIC, ShaftModel(A_IN, B_OUT, P, 0.0, radial_elements=n, angular_elements=n, grading=1.0))
        r = res.profile["r_m"]
        sr, st = cf.lame_external(A_IN, B_OUT, P, r)
        errs.append(
            max(np.abs(res.profile["sigma_r_Pa"] - sr).max(), np.abs(res.profile["sigma_theta_Pa"] - st).max()) / P
        )
        conv.append(abs(res.convergence[0] / u_exact - 1))
        if n == 16:
            assert errs[-1] < 0.006 and conv[-1] < 1e-3
            assert np.abs(res.profile["sigma_z_Pa"] - NU * (sr + st)).max() < 1e-4 * P
    assert errs[0] / errs[1] > 3.5 and errs[1] / errs[2] > 3.5, errs
    assert conv[0] / conv[1] > 3.5 and conv[1] / conv[2] > 3.5, conv


def test_lame_3d_tetrahedra():
    """3D P2 tetrahedra on a quarter ring slice (6 x 12 x 1): element-average hoop stress within 1 % of p
    (measured 0.72 %; 2.18 % on 3 x 6 x 1, so the error falls 3x per halving of h)."""
    disc, prob = ring(2, 6, formulation="3d")
    st = TimeStepping(prob, Controls(0.0)).run()
    x = disc.x
    r = np.sqrt(x[0] ** 2 + x[1] ** 2)
    c, s = x[0] / r, x[1] / r
    sig = st.stress
    s_theta = s * s * sig[0] + c * c * sig[1] - 2 * c * s * sig[5] / np.sqrt(2)
    exact = cf.lame_external(A_IN, B_OUT, P, r)[1]
    assert np.abs(element_average(disc, s_theta) - element_average(disc, exact)).max() < 0.01 * P


N, A_CREEP = 3.0, 1.0e-26
NORTON = MaterialCard.from_dict(
    {"law": "norton", "elastic": {"youngs_modulus": E, "poisson": NU}, "norton": {"A": A_CREEP, "n": N}}
)
T_R = 1.0 / (E * A_CREEP * P ** (N - 1))  # stress-redistribution time scale


def steady_tube(nr):
    disc, prob = ring(2, nr, NORTON)
    inner = disc.basis.get_dofs(disc.mesh.boundaries["left"]).all("u^1")
    hist = []
    sim = TimeStepping(
        prob,
        Controls(40 * T_R, dt_initial=1e-3 * T_R, creep_increment=2e-3),
        [
            __import__("icebond.macro.solver", fromlist=["Output"]).Output(
                lambda _, s: hist.append((s.t, -s.u[inner].mean()))
            )
        ],
    )
    st = sim.run()
    (t0, u0), (t1, u1) = hist[-2], hist[-1]
    return disc, st, (u1 - u0) / (t1 - t0)


def test_norton_tube_reaches_odqvist_steady_state_and_converges_with_mesh():
    """After 40 redistribution times the element-average stresses match the steady Norton field and the
    inner wall moves at the closed-form rate.  Measured on 8 P2 elements through the wall: stresses
    0.26 % of p, rate 0.048 %; on 16: 0.043 % and 0.0036 %.  Asserted: 8 elements within 0.4 % and
    0.1 %, 16 elements within 0.06 % and 0.01 %, and both errors falling with refinement."""
    errors = []
    for nr in (8, 16):
        disc, st, rate = steady_tube(nr)
        sr, sth, sz = cf.norton_tube_stresses(A_IN, B_OUT, P, N, disc.x[0])
        e = max(
            np.abs(element_average(disc, st.stress[k]) - element_average(disc, ex)).max() / P
            for k, ex in ((0, sr), (2, sth), (1, sz))
        )
        rate_err = abs(rate / cf.norton_tube_convergence_rate(A_IN, B_OUT, P, A_CREEP, N) - 1)
        errors.append((e, rate_err))
    assert errors[0][0] < 0.004 and errors[0][1] < 1e-3
    assert errors[1][0] < 6e-4 and errors[1][1] < 1e-4
    assert errors[1][0] < errors[0][0] and errors[1][1] < errors[0][1]


def test_closed_forms_are_consistent():
    """n = 1 steady creep stresses are Lamé's; sigma_r meets both boundary conditions."""
    r = np.linspace(A_IN, B_OUT, 7)
    sr, st, _ = cf.norton_tube_stresses(A_IN, B_OUT, P, 1.0, r)
    lr, lt = cf.lame_external(A_IN, B_OUT, P, r)
    assert np.allclose(sr, lr) and np.allclose(st, lt)
    sr3 = cf.norton_tube_stresses(A_IN, B_OUT, P, 3.0, np.array([A_IN, B_OUT]))[0]
    assert sr3[0] == pytest.approx(0.0, abs=1e-9) and sr3[1] == pytest.approx(-P)


def test_hardening_tube_approaches_the_stationary_solution():
    """Strain hardening (n = 3, α = 0.5): with elastic strains neglected the stresses are stationary in
    the Odqvist field of exponent N = n/(1+α) = 2 and the inner wall creeps inward by
    (√3/2) a ((1+α) A q_a^n t)^(1/(1+α)) (macro.closed_forms).  The FEM starts from Lamé and
    redistributes; with T the time at which this creep equals the elastic strain p/E, after 250 T the
    element-average stresses are within 1 % of p (measured 0.60 %), the convergence within 1 % of
    Lamé + stationary creep (measured 0.43 %) and the last step's rate within 0.5 % of the closed-form
    rate (measured 0.05 %); after 4000 T on 16 elements the stresses are within 0.3 % (measured 0.13 %)."""
    n, alpha, A = 3.0, 0.5, 1.0e-26
    card = MaterialCard.from_dict(
        {
            "law": "norton",
            "elastic": {"youngs_modulus": E, "poisson": NU},
            "norton": {"A": A, "n": n, "hardening": alpha},
        }
    )
    N = n / (1 + alpha)
    q_a = np.sqrt(3) / 2 * (2 * P / N) / (1 - (A_IN / B_OUT) ** (2 / N))
    T = (P / E) ** (1 + alpha) / ((1 + alpha) * A * q_a**n)
    u_el = -cf.lame_displacement(A_IN, B_OUT, P, E, NU, A_IN)
    for nr, t_end, tol in ((8, 250 * T, 0.01), (16, 4000 * T, 0.003)):
        disc, prob = ring(2, nr, card)
        inner = disc.basis.get_dofs(disc.mesh.boundaries["left"]).all("u^1")
        hist = []
        st = TimeStepping(
            prob,
            Controls(t_end, dt_initial=1e-4 * T, creep_increment=2e-3),
            [Output(lambda _, s: hist.append((s.t, -s.u[inner].mean())))],
        ).run()
        sr, sth, sz = cf.norton_tube_stresses(A_IN, B_OUT, P, N, disc.x[0])
        err = max(
            np.abs(element_average(disc, st.stress[k]) - element_average(disc, ex)).max() / P
            for k, ex in ((0, sr), (2, sth), (1, sz))
        )
        assert err < tol
        (t0, u0), (t1, u1) = hist[-2:]
        u_cr = cf.norton_tube_creep_convergence(A_IN, B_OUT, P, A, n, t1, alpha)
        assert abs(u1 / (u_el + u_cr) - 1) < 0.01
        assert abs((u1 - u0) / (t1 - t0) / (u_cr / ((1 + alpha) * t1)) - 1) < 0.005


def test_stationary_creep_closed_form_and_design_with_hardening():
    """α = 0 is the steady rate times t; the hardening convergence grows as t^(1/(1+α)); the
    deformation criterion's thickness meets u_allow with the hardening law."""
    from icebond.macro import design

    rate = cf.norton_tube_convergence_rate(A_IN, B_OUT, P, A_CREEP, N)
    assert cf.norton_tube_creep_convergence(A_IN, B_OUT, P, A_CREEP, N, 7.0) == rate * 7.0
    u1, u2 = (cf.norton_tube_creep_convergence(A_IN, B_OUT, P, 2e-10, 0.4, t, 0.5) for t in (1e3, 8e3))
    assert u2 / u1 == pytest.approx(8.0 ** (1 / 1.5), rel=1e-13)
    args = (A_IN, P, E, NU, 2e-10, 0.4, 1e4)
    thick = design.deformation_criterion_thickness(*args, 0.02, hardening=0.5)
    assert 0.1 < thick < 10
    assert design.convergence_estimate(A_IN, A_IN + thick, *args[1:], hardening=0.5) == pytest.approx(0.02, rel=1e-6)
    # the steady formula would answer differently (here: p < 1, so p^(-α) > 1 creeps faster)
    assert design.deformation_criterion_thickness(*args, 0.02) < 0.8 * thick

"""FEM bar under uniaxial stress, every law: against the 1D integrator (same steps) and closed forms.

The stress field of the bar is homogeneous, so any element reproduces it and the FEM differs from the
1D integrator only by the Newton tolerance (1e-8 relative); the closed forms differ by the time
discretisation, with the tolerance stated per case.
"""

import numpy as np
import pytest

from icebond.macro import meshes
from icebond.macro.card import MaterialCard, uniaxial_response
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import law_from_card
from icebond.macro.loads import Amplitude, Dirichlet, LoadSet, Pressure
from icebond.macro.solver import Controls, Output, Problem, TimeStepping

E, NU, L = 3.0e8, 0.3, 1.0
EL = {"youngs_modulus": E, "poisson": NU}
PR = {"shear_weights": [0.3, 0.2], "times": [0.05, 2.0]}
NO = {"A": 1.0e-20, "n": 3.0}
# strain-hardening, sublinear dashpot (what the micro fits give): creep strain 2.8e-3 in 4 s at 1 MPa;
# held at 2e-3 the stress falls to 22 % by 3 s.  (With n < 1 it reaches zero in finite time,
# t_full ~ 5.6 s here; the 1D comparisons stop before, the last test below runs past it.)
NO_H = {"A": 1.0e-7, "n": 0.4, "hardening": 0.5}
CARDS = {
    "elastic": {"law": "elastic", "elastic": EL},
    "prony": {
        "law": "prony",
        "elastic": EL,
        "prony": {**PR, "bulk_weights": PR["shear_weights"], "bulk_times": PR["times"]},
    },
    "norton": {"law": "norton", "elastic": EL, "norton": NO},
    "prony-norton": {"law": "prony-norton", "elastic": EL, "prony": PR, "norton": NO},
    "norton-hardening": {"law": "norton", "elastic": EL, "norton": NO_H},
    "prony-norton-hardening": {"law": "prony-norton", "elastic": EL, "prony": PR, "norton": NO_H},
}


def bar(card, formulation, load, amplitude, duration, dt):
    """Uniaxial bar along x (3D box) or z (axisymmetric cylinder); returns times, axial strain, axial
    stress, lateral strain (from the free lateral face) and the spread of the axial stress."""
    if formulation == "3d":
        mesh = meshes.box((L, 0.2, 0.2), (2, 1, 1))
        bcs = [Dirichlet("xmin", ("x",)), Dirichlet("ymin", ("y",)), Dirichlet("zmin", ("z",))]
        end, axis, comp, side, lat, width = "xmax", 0, 0, "ymax", 1, 0.2
    else:
        mesh = meshes.rectangle(0.0, 0.1, 0.0, L, 1, 2)
        bcs = [Dirichlet("left", ("r",)), Dirichlet("bottom", ("z",))]
        end, axis, comp, side, lat, width = "top", 1, 1, "right", 0, 0.1
    disc = Discretisation(mesh, formulation, 1)
    if load == "strain":
        bcs.append(Dirichlet(end, ("x" if formulation == "3d" else "z",), 2e-3 * L, amplitude))
        loads = []
    else:
        loads = [Pressure(end, -1e6, amplitude=amplitude)]  # tension 1 MPa
    prob = Problem(disc, law_from_card(card), LoadSet(disc, bcs, loads))
    out = []
    end_dofs = disc.basis.get_dofs(mesh.boundaries[end]).all(f"u^{axis + 1}")
    side_dofs = disc.basis.get_dofs(mesh.boundaries[side]).all(f"u^{lat + 1}")

    def rec(_, st):
        out.append(
            (
                st.t,
                st.u[end_dofs].mean() / L,
                st.stress[comp].mean(),
                st.u[side_dofs].mean() / width,
                np.ptp(st.stress[comp]),
            )
        )

    TimeStepping(prob, Controls(duration, dt_initial=dt, fixed_steps=True), [Output(rec)]).run()
    return np.array(out).T


@pytest.mark.parametrize("formulation", ["3d", "axisymmetric"])
@pytest.mark.parametrize("name", list(CARDS))
def test_relaxation_matches_1d_integrator(name, formulation):
    card = MaterialCard.from_dict(CARDS[name])
    amp = Amplitude(((0.0, 0.0), (0.2, 1.0)))
    t, eps, sig, _, spread = bar(card, formulation, "strain", amp, 3.0, 0.05)
    ref = uniaxial_response(card, t, strain=eps)
    assert np.abs(spread).max() < 1e-8 * np.abs(sig).max()  # homogeneous
    assert np.abs(sig - ref.stress).max() < 1e-7 * np.abs(ref.stress).max()
    if name == "elastic":
        assert np.allclose(sig, E * eps, rtol=1e-9, atol=1e-6)
    if name == "prony":
        # equal bulk/shear spectra: E(t) = E0 (g_inf + sum g_i e^-t/tau_i), ramp-and-hold, exact
        g, tau = np.array(PR["shear_weights"]), np.array(PR["times"])
        rate, m = 2e-3 / 0.2, np.minimum(t, 0.2)
        exact = (
            rate
            * E
            * (
                (1 - g.sum()) * m
                + np.sum(
                    g[:, None] * tau[:, None] * (np.exp(-(t - m) / tau[:, None]) - np.exp(-t / tau[:, None])), axis=0
                )
            )
        )
        assert np.abs(sig - exact).max() < 1e-8 * exact.max()
    if name != "elastic" and name != "prony":
        assert sig[-1] < 0.5 * sig.max()  # it does relax


@pytest.mark.parametrize("formulation", ["3d", "axisymmetric"])
@pytest.mark.parametrize("name", list(CARDS))
def test_creep_matches_1d_integrator(name, formulation):
    card = MaterialCard.from_dict(CARDS[name])
    t, eps, sig, _, _ = bar(card, formulation, "stress", Amplitude(), 4.0, 0.05)
    assert np.allclose(sig, 1e6, rtol=1e-8)
    ref = uniaxial_response(card, t, stress=sig)
    assert np.abs(eps - ref.strain).max() < 1e-7 * np.abs(ref.strain).max()
    if name == "norton":  # constant stress: backward Euler exact
        assert np.allclose(eps, 1e6 / E + NO["A"] * 1e6 ** NO["n"] * t, rtol=1e-7)
    if name == "norton-hardening":  # exact too, in H = p^(1+α)/(1+α): p = ((1+α) A σ^n t)^(1/(1+α))
        a1 = 1 + NO_H["hardening"]
        assert np.allclose(eps, 1e6 / E + (a1 * NO_H["A"] * 1e6 ** NO_H["n"] * t) ** (1 / a1), rtol=1e-7)


def test_norton_relaxation_closed_form_fem():
    """sigma^(1-n) = sigma0^(1-n) + (n-1) E A t; adaptive steps (creep increment 2e-5,
    dt <= 0.02 s; backward Euler, first order): within 0.5 %."""
    card = MaterialCard.from_dict(CARDS["norton"])
    disc = Discretisation(meshes.rectangle(0.0, 0.1, 0.0, L, 1, 1), "axisymmetric", 1)
    bcs = [Dirichlet("left", ("r",)), Dirichlet("bottom", ("z",)), Dirichlet("top", ("z",), 2e-3)]
    prob = Problem(disc, law_from_card(card), LoadSet(disc, bcs, []))
    out = []
    TimeStepping(
        prob,
        Controls(3.0, dt_initial=1e-3, dt_max=0.02, creep_increment=2e-5),
        [Output(lambda _, s: out.append((s.t, s.stress[1].mean())))],
    ).run()
    t, sig = np.array(out).T
    s0, A, n = E * 2e-3, NO["A"], NO["n"]
    exact = (s0 ** (1 - n) + (n - 1) * E * A * t) ** (1 / (1 - n))
    assert sig[-1] < 0.5 * s0
    assert np.max(np.abs(sig / exact - 1)) < 0.005


def _long_bar_strain_step(card):
    """3D bar of 8 elements, end displacement ramped from rest over the first step.  Newton starts that
    step with the interior nodes at rest, so the elements away from the loaded end are at exactly zero
    stress in the first iteration."""
    mesh = meshes.box((L, 0.2, 0.2), (8, 1, 1))
    bcs = [
        Dirichlet("xmin", ("x",)),
        Dirichlet("ymin", ("y",)),
        Dirichlet("zmin", ("z",)),
        Dirichlet("xmax", ("x",), 2e-3 * L, Amplitude(((0.0, 0.0), (0.1, 1.0)))),
    ]
    disc = Discretisation(mesh, "3d", 1)
    prob = Problem(disc, law_from_card(card), LoadSet(disc, bcs, []), linear_solver="direct")
    out = []
    TimeStepping(
        prob,
        Controls(1.0, dt_initial=0.1, fixed_steps=True),
        [Output(lambda _, s: out.append((s.t, s.stress[0].mean())))],
    ).run()
    return np.array(out).T


def test_strain_step_from_rest_with_sublinear_creep(monkeypatch):
    """n = 0.4: at zero stress g'(0) is infinite and the consistent limit of dq/dq_trial is 0, which
    leaves the unloaded elements with bulk stiffness only.  The law returns the elastic predictor there,
    so the step converges and the bar follows the 1D integrator (1e-7, the Newton tolerance); with the
    consistent limit instead the first tangent is singular (checked below: its factorisation fails, or
    has a pivot at round-off, 1e-17 of the largest, where the assembly's round-off leaves one: scipy
    1.17 / numpy 2.4; the law's own tangent: smallest pivot 0.2 of the largest)."""
    import scipy.sparse.linalg as sla

    from icebond.macro.laws import base
    from icebond.macro.solver import ConvergenceError

    card = MaterialCard.from_dict(CARDS["norton-hardening"])
    splu, ratios = sla.splu, []

    def recording(A, **kw):
        lu = splu(A, **kw)
        d = np.abs(lu.U.diagonal())
        ratios.append(d.min() / d.max())
        return lu

    monkeypatch.setattr(sla, "splu", recording)
    t, sig = _long_bar_strain_step(card)
    ref = uniaxial_response(card, t, strain=2e-3 * np.minimum(t / 0.1, 1.0)).stress
    assert np.abs(sig - ref).max() < 1e-7 * np.abs(ref).max()
    assert ratios[0] > 1e-3

    solve = base.j2_return

    def consistent_limit(q_trial, shear, dtA, n, p_old=0.0, alpha=0.0):
        q, dq = solve(q_trial, shear, dtA, n, p_old, alpha)
        return q, np.where((q_trial == 0) & (dtA > 0), 0.0, dq)

    monkeypatch.setattr(base, "j2_return", consistent_limit)
    ratios.clear()
    try:
        _long_bar_strain_step(card)
    except ConvergenceError as exc:
        assert "singular" in str(exc)
    else:
        assert ratios[0] < 1e-14


def test_bar_relaxes_to_zero_stress_and_the_solver_carries_on():
    """n < 1: held at a fixed strain the stress reaches zero in finite time (t ~ 5.6 s here) and stays
    there.  Past that point every force of the unloaded bar is round-off, so the Newton residual is
    measured against a floor (1e-6 of the largest force seen) and the steps keep converging."""
    card = MaterialCard.from_dict(CARDS["norton-hardening"])
    t, eps, sig, _, _ = bar(card, "3d", "strain", Amplitude(((0.0, 0.0), (0.1, 1.0))), 10.0, 0.1)
    ref = uniaxial_response(card, t, strain=2e-3 * np.minimum(t / 0.1, 1.0)).stress
    assert t[-1] == pytest.approx(10.0)
    early = t <= 3.0
    assert np.abs(sig[early] - ref[early]).max() < 1e-6 * np.abs(ref).max()
    assert np.abs(sig[t >= 8.0]).max() < 1e-12 * np.abs(sig).max() > 0
    assert np.abs(ref[-1]) < 1e-15 * np.abs(ref).max()

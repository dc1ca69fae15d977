"""The ``norton-branches`` law: a spring in parallel with strain-hardening Norton Maxwell branches.

Card checks (per-branch exponents included), closed forms (linear Maxwell relaxation, hardening creep at
constant stress, branches with their own exponents relaxing side by side), the consistent tangent, the 3D
point law against the 1D integrator, FEM bars, a confined point and the shaft model.
"""

import json

import numpy as np
import pytest
from fd_tangent import central_difference_tangent
from test_macro_bar import bar  # uniaxial FEM bar: t, axial strain, stress, lateral strain, spread

from icebond.macro import closed_forms as cf
from icebond.macro import meshes, tensor
from icebond.macro.card import BranchesParams, CardError, ElasticParams, MaterialCard, load_card, uniaxial_response
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import card_law, init_history, law_from_card
from icebond.macro.laws.norton_branches import NortonBranches
from icebond.macro.loads import Amplitude, Dirichlet, LoadSet
from icebond.macro.solver import Controls, Output, Problem, TimeStepping

E, NU = 1.4e8, 0.1
CARD_TEXT = """law = "norton-branches"
[elastic]
youngs_modulus = 1.4e8
poisson = 0.1
[branches]
weights = [0.5, 0.3]
rates = [10.0, 0.3]
n = 0.4
hardening = 0.4
[strength]
sigma_0 = 5.0e6
rate_0 = 1.0e-3
k = 0.1
[provenance]
fit = "micro"
"""


# rates for n = 0.4 such that the branches relax over ~0.1-2 s at strains ~1e-3 (relaxation time
# ~ s^(1-n)/a; the card's example rates 10 and 0.3 relax within milliseconds there)
def card(weights=(0.5, 0.3), rates=(0.02, 0.003), n=0.4, alpha=0.4, e=E, nu=NU):
    return MaterialCard.from_dict(
        {
            "law": "norton-branches",
            "elastic": {"youngs_modulus": e, "poisson": nu},
            "branches": {"weights": list(weights), "rates": list(rates), "n": n, "hardening": alpha},
        }
    )


# -- card -------------------------------------------------------------------------------------------
def test_card_loads_and_round_trips(tmp_path):
    (tmp_path / "c.toml").write_text(CARD_TEXT)
    c = load_card(tmp_path / "c.toml")
    assert c.law == "norton-branches" and c.prony is None and c.norton is None
    assert c.branches == BranchesParams((0.5, 0.3), (10.0, 0.3), 0.4, 0.4)
    assert c.branches.infinity == pytest.approx(0.2)
    assert c.extra["provenance"]["fit"] == "micro"
    for name, writer in (("a.toml", c.write_toml), ("a.json", c.write_json)):
        writer(tmp_path / name)
        assert load_card(tmp_path / name) == c
    # hardening 0 is the default and is not written
    c0 = MaterialCard("norton-branches", ElasticParams(E, NU), tables={"branches": BranchesParams((1.0,), (2.0,), 1.0)})
    assert c0.to_dict()["branches"] == {"weights": [1.0], "rates": [2.0], "n": 1.0}
    assert MaterialCard.from_dict(c0.to_dict()) == c0
    assert (
        isinstance(law_from_card(c), NortonBranches)
        and card_law("norton-branches").point_law == NortonBranches.from_card
    )
    # the other laws have no branches
    assert MaterialCard.from_dict({"law": "elastic", "elastic": {"youngs_modulus": E, "poisson": NU}}).branches is None


PER_BRANCH_TEXT = CARD_TEXT.replace("n = 0.4\nhardening = 0.4", "n = [0.3, 1.0]\nhardening = [0.5, 0.0]")


def test_per_branch_exponents_load_and_round_trip(tmp_path):
    """Lists stay lists through TOML, JSON and to_dict/from_dict; the law gets one (n_i, α_i) per
    branch; lists whose entries agree are written back as the scalar card (and give the same law)."""
    (tmp_path / "c.toml").write_text(PER_BRANCH_TEXT)
    c = load_card(tmp_path / "c.toml")
    assert c.branches == BranchesParams((0.5, 0.3), (10.0, 0.3), (0.3, 1.0), (0.5, 0.0))
    assert c.branches.exponents == ((0.3, 1.0), (0.5, 0.0))
    d = c.to_dict()["branches"]
    assert d["n"] == [0.3, 1.0] and d["hardening"] == [0.5, 0.0]
    assert MaterialCard.from_dict(c.to_dict()) == c
    for name, writer in (("a.toml", c.write_toml), ("a.json", c.write_json)):
        writer(tmp_path / name)
        assert load_card(tmp_path / name) == c
    law = law_from_card(c)
    assert law.n == (0.3, 1.0) and law.hardening == (0.5, 0.0)
    # a mixed card: scalar n, per-branch hardening (and all-zero hardening lists are not written)
    mixed = MaterialCard.from_dict(_variant(**{"branches.hardening": [0.0, 0.7]}))
    assert mixed.to_dict()["branches"]["n"] == 0.4 and mixed.to_dict()["branches"]["hardening"] == [0.0, 0.7]
    assert law_from_card(mixed).n == (0.4, 0.4)
    zero = MaterialCard.from_dict(_variant(**{"branches.hardening": [0.0, 0.0]}))
    assert "hardening" not in zero.to_dict()["branches"]
    # equal entries: written as one number, so the card comes back as the scalar card
    same = MaterialCard.from_dict(_variant(**{"branches.n": [0.4, 0.4], "branches.hardening": [0.4, 0.4]}))
    scalar = MaterialCard.from_dict(_variant())
    assert same.to_dict() == scalar.to_dict()
    assert same.to_dict()["branches"]["n"] == 0.4 and same.to_dict()["branches"]["hardening"] == 0.4
    assert MaterialCard.from_dict(same.to_dict()) == scalar
    assert law_from_card(same) == law_from_card(scalar)
    assert hash(law_from_card(same)) == hash(law_from_card(scalar))


def test_law_built_in_python_takes_a_number_or_one_per_branch():
    """The frozen law normalises its exponents to one per branch (hashable either way) and refuses a
    tuple of the wrong length."""
    scalar = NortonBranches(E, NU, (0.5, 0.3), (10.0, 0.3), 0.4, 0.4)
    assert scalar.n == (0.4, 0.4) and scalar.hardening == (0.4, 0.4)
    assert scalar == NortonBranches(E, NU, (0.5, 0.3), (10.0, 0.3), [0.4, 0.4], (0.4, 0.4))
    assert scalar == law_from_card(MaterialCard.from_dict(_variant()))
    assert NortonBranches(E, NU, (1.0,), (2.0,), 1.0).hardening == (0.0,)
    assert len({scalar, NortonBranches(E, NU, (0.5, 0.3), (10.0, 0.3), (0.4, 1.0), 0.4)}) == 2
    with pytest.raises(ValueError, match="n has 3 entries for 2 branches"):
        NortonBranches(E, NU, (0.5, 0.3), (10.0, 0.3), (0.4, 0.4, 0.4))
    with pytest.raises(AttributeError):
        scalar.n = (1.0, 1.0)


def _variant(**changes):
    data = {
        "law": "norton-branches",
        "elastic": {"youngs_modulus": E, "poisson": NU},
        "branches": {"weights": [0.5, 0.3], "rates": [10.0, 0.3], "n": 0.4, "hardening": 0.4},
    }
    for key, value in changes.items():
        if "." in key:
            table, k = key.split(".")
            if value is None:
                del data[table][k]
            else:
                data[table][k] = value
        elif value is None:
            del data[key]
        else:
            data[key] = value
    return data


@pytest.mark.parametrize(
    "changes, fragment",
    [
        ({"branches.weights": [0.5, -0.1]}, "branches.weights[1] = -0.1: expected a weight >= 0"),
        ({"branches.weights": [0.8, 0.3]}, "branches.weights = [0.8, 0.3]: expected weights with sum <= 1"),
        ({"branches.weights": [0.5, float("nan")]}, "branches.weights[1] = nan"),
        ({"branches.weights": []}, "branches.weights = []: expected a non-empty list of numbers"),
        ({"branches.rates": [10.0, 0.0]}, "branches.rates[1] = 0.0: expected a finite number > 0"),
        ({"branches.rates": [10.0, float("inf")]}, "branches.rates[1] = inf: expected a finite number > 0"),
        (
            {"branches.rates": [10.0]},
            "branches.weights has 2 entries but branches.rates has 1: expected one rate per weight",
        ),
        ({"branches.n": 0.0}, "branches.n = 0.0: expected a finite exponent n > 0"),
        ({"branches.n": float("inf")}, "branches.n = inf: expected a finite exponent n > 0"),
        ({"branches.n": "0.4"}, "branches.n = '0.4': expected a number"),
        ({"branches.hardening": -0.1}, "branches.hardening = -0.1: expected a finite number >= 0"),
        ({"branches.hardening": float("nan")}, "branches.hardening = nan: expected a finite number >= 0"),
        # per-branch exponents
        (
            {"branches.n": [0.4, 0.4, 0.4]},
            "branches.n has 3 entries but branches.weights has 2: expected one number, or one per weight",
        ),
        ({"branches.hardening": [0.4]}, "branches.hardening has 1 entries but branches.weights has 2"),
        ({"branches.hardening": [0.4, -0.1]}, "branches.hardening[1] = -0.1: expected a finite number >= 0"),
        ({"branches.hardening": [0.4, float("nan")]}, "branches.hardening[1] = nan: expected a finite number"),
        ({"branches.n": [0.4, 0.0]}, "branches.n[1] = 0.0: expected a finite exponent n > 0"),
        ({"branches.n": [float("inf"), 0.4]}, "branches.n[0] = inf: expected a finite exponent n > 0"),
        ({"branches.n": [0.4, "x"]}, "branches.n = [0.4, 'x']: expected a non-empty list of numbers"),
        ({"branches.hardening": [0.4, True]}, "branches.hardening = [0.4, True]: expected a non-empty list"),
        ({"branches.n": []}, "branches.n = []: expected a non-empty list of numbers"),
        (
            {"branches.hardening": "0.4"},
            "branches.hardening = '0.4': expected a number or a non-empty list of numbers (one per weight)",
        ),
        ({"branches.n": None}, "key branches.n is missing"),
        ({"branches.tau": 1.0}, "unknown key branches.tau = 1.0; expected weights, rates, n, hardening"),
        ({"branches": None}, "table [branches] is missing; law = 'norton-branches' needs it"),
        (
            {"prony": {"shear_weights": [0.3], "times": [1.0]}},
            "table [prony] is given but law = 'norton-branches' does not use it",
        ),
        ({"norton": {"A": 1e-20, "n": 3.0}}, "table [norton] is given but law = 'norton-branches'"),
        ({"law": "elastic"}, "table [branches] is given but law = 'elastic' does not use it"),
        ({"branches": [1, 2]}, "branches = [1, 2]: expected a table [branches]"),
    ],
)
def test_bad_branch_cards_give_one_clear_line(changes, fragment):
    with pytest.raises(CardError) as exc:
        MaterialCard.from_dict(_variant(**changes), source="c.toml")
    msg = str(exc.value)
    assert fragment in msg and msg.startswith("c.toml: ") and "\n" not in msg


def test_python_construction_is_validated():
    with pytest.raises(CardError, match="branches.rates has 1: expected one rate per weight"):
        MaterialCard(
            "norton-branches", ElasticParams(E, NU), tables={"branches": BranchesParams((0.5, 0.2), (1.0,), 1.0)}
        )
    with pytest.raises(CardError, match=r"\[branches\] is missing"):
        MaterialCard("norton-branches", ElasticParams(E, NU))
    with pytest.raises(CardError, match=r"branches.hardening\[1\] = -0.5: expected a finite number >= 0"):
        MaterialCard(
            "norton-branches",
            ElasticParams(E, NU),
            tables={"branches": BranchesParams((0.5, 0.2), (1.0, 2.0), (0.4, 1.0), (0.0, -0.5))},
        )


# -- closed forms -----------------------------------------------------------------------------------
def test_linear_branch_relaxation_first_order_and_small_steps():
    """n = 1, α = 0, one branch, E_inf = 0: σ = E ε0 e^(-a t) after a strain step.  Backward Euler
    gives σ0 (1 + aΔt)^(-k): max error σ0 aΔt/(2e) + O(Δt²), so halving Δt halves it (ratios measured
    1.98-1.99) and aΔt = 1.25e-3 is within 1e-3 of σ0 (measured 2.3e-4)."""
    c = card(weights=(1.0,), rates=(10.0,), n=1.0, alpha=0.0)
    t = np.linspace(0.0, 0.5, 101)
    exact = E * 1e-3 * np.exp(-10.0 * t)
    errs = [
        np.abs(uniaxial_response(c, t, strain=np.full_like(t, 1e-3), substeps=s).stress - exact).max() / (E * 1e-3)
        for s in (1, 2, 4, 8)
    ]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(np.abs(ratios - 2.0) < 0.1), ratios
    fine = uniaxial_response(c, t, strain=np.full_like(t, 1e-3), substeps=40)
    assert np.abs(fine.stress - exact).max() < 1e-3 * E * 1e-3
    assert np.allclose(fine.lateral_strain, -NU * 1e-3, rtol=1e-15)
    # the creep strain of the ensemble: ε - s = ε0 (1 - e^(-at)) up to the same error
    assert np.abs(fine.creep_strain - 1e-3 * (1 - np.exp(-10 * t))).max() < 1e-3 * 1e-3


@pytest.mark.parametrize("n, alpha", [(0.4, 0.5), (3.0, 0.4), (0.1, 2.0), (1.0, 0.0), (0.4, 0.0)])
@pytest.mark.parametrize("sigma", [1e6, -1e6])
def test_constant_stress_creep_is_exact_for_any_step(n, alpha, sigma):
    """One branch, E_inf = 0, constant stress from rest: s = σ/E throughout, so the branch creeps at
    ṗ = a |σ/E|^n p^(-α), p = ((1+α) a |σ/E|^n t)^(1/(1+α)), which backward Euler on H reproduces for
    any step (Newton to 1e-15; measured <= 5e-15 relative)."""
    a = 0.7
    c = card(weights=(1.0,), rates=(a,), n=n, alpha=alpha)
    for times in (np.array([0.0, 100.0]), np.geomspace(1e-3, 1e4, 8), np.linspace(0.0, 100.0, 50)):
        times = np.concatenate([[0.0], times[times > 0]])
        for sub in (1, 7):
            res = uniaxial_response(c, times, stress=np.full_like(times, sigma), substeps=sub)
            exact = np.sign(sigma) * ((1 + alpha) * a * (abs(sigma) / E) ** n * times) ** (1 / (1 + alpha))
            assert np.abs(res.creep_strain - exact).max() < 1e-10 * np.abs(exact).max()
            assert np.abs(res.strain - sigma / E - exact).max() < 1e-10 * np.abs(exact).max()
            assert np.allclose(res.stress, sigma, rtol=0)


# -- the 3D point law -------------------------------------------------------------------------------
BRANCH_CASES = [(n, alpha) for n in (0.3, 1.0) for alpha in (0.0, 0.5)]


def check_tangent(law, dt):
    """Central differences of the stress update at a general 3D strain after a creeping first step;
    the branches' part is also checked on its own scale where it is not relaxed away (>= 1 % of the
    total; at n = 0.3, α = 0, Δt = 50 it is 2.7 % and the error 3.8e-8 of it; at α = 0.5, Δt = 50 it is
    1e-6, below what differences resolve)."""
    rng = np.random.default_rng(3)
    pts = (3, 2)
    eps0 = 2e-3 * rng.standard_normal((6, *pts))
    hist = law.update(eps0, init_history(law, pts), 0.3).history
    assert np.all(hist["p"] > 0)
    eps = eps0 + 1e-3 * rng.standard_normal((6, *pts))
    res = law.update(eps, hist, dt)
    fd = central_difference_tangent(law, eps, hist, dt, 1e-9)
    scale = np.abs(res.tangent).max()
    assert np.abs(res.tangent - fd).max() < 1e-6 * scale
    c_inf = 0.1 * tensor.isotropic_tangent(E / (3 * (1 - 2 * NU)), E / (2 * (1 + NU)), pts)
    branch = np.abs(res.tangent - c_inf).max()
    if branch >= 1e-2 * scale:
        assert np.abs(res.tangent - fd).max() < 1e-6 * branch
    assert np.abs(res.tangent - np.swapaxes(res.tangent, 0, 1)).max() < 1e-13 * scale
    if dt == 0:
        c = tensor.isotropic_tangent(E / (3 * (1 - 2 * NU)), E / (2 * (1 + NU)), pts)
        assert np.abs(res.tangent - c).max() < 1e-12 * scale
        assert np.array_equal(res.history["p"], hist["p"])


@pytest.mark.parametrize("n, alpha", BRANCH_CASES)
@pytest.mark.parametrize("dt", [0.0, 0.1, 50.0])
def test_tangent_matches_finite_differences(n, alpha, dt):
    """Central differences of the stress update, general 3D strain, three branches (creep from
    negligible to complete over Δt = 0.1 and 50 s); O(h²) ~ 1e-10 relative, tolerance 1e-6 of the
    largest entry (measured <= 1.0e-9)."""
    law = law_from_card(card(weights=(0.4, 0.3, 0.2), rates=(3.0, 0.1, 0.003), n=n, alpha=alpha))
    check_tangent(law, dt)


@pytest.mark.parametrize("dt", [0.0, 0.1, 50.0])
def test_tangent_matches_finite_differences_per_branch_exponents(dt):
    """As above with every branch on its own (n_i, α_i): sublinear and hardening, linear Maxwell,
    superlinear (rates for creep over the same times at strains ~1e-3).  The branch part stays >= 35 %
    of the tangent here, so both bounds apply (measured <= 9.1e-10 of the max entry, 2.6e-9 of the
    branch part)."""
    law = law_from_card(card(weights=(0.4, 0.3, 0.2), rates=(3.0, 0.1, 1e4), n=[0.3, 1.0, 2.0], alpha=[0.5, 0.0, 0.2]))
    assert law.n == (0.3, 1.0, 2.0) and law.hardening == (0.5, 0.0, 0.2)
    check_tangent(law, dt)


@pytest.mark.parametrize("n, alpha", [(0.4, 0.4), (1.0, 0.0), (3.0, 0.5)])
def test_zero_strain_tangent_is_never_singular(n, alpha):
    """At exactly zero trial strain the branch uses j2_return's value: elastic predictor for n < 1
    (or from rest with n < 1 + α), the consistent 1/(1 + aΔt) for n = 1, α = 0, 1 for n > 1."""
    law = law_from_card(card(weights=(1.0,), rates=(2.0,), n=n, alpha=alpha))
    res = law.update(np.zeros((6, 1)), init_history(law, (1,)), 0.5)
    c = tensor.isotropic_tangent(E / (3 * (1 - 2 * NU)), E / (2 * (1 + NU)), (1,))
    expected = 1.0 / (1.0 + 0.5 * 2.0) if (n, alpha) == (1.0, 0.0) else 1.0
    assert np.allclose(res.tangent, expected * c, rtol=1e-14, atol=0)
    assert np.all(res.stress == 0) and np.all(res.creep_increment == 0)


def _point_uniaxial(law, times, axial):
    """The 3D law driven with ε = e (1, -ν, -ν, 0, 0, 0): must give uniaxial stress."""
    hist = init_history(law, (1,))
    out, t_prev = [], times[0]
    for t, e in zip(times, axial):
        eps = np.array([e, -NU * e, -NU * e, 0, 0, 0], dtype=float)[:, None]
        res = law.update(eps, hist, t - t_prev)
        hist, t_prev = res.history, t
        out.append((res.stress[:, 0], hist["eps_cr"][0, 0], hist["p_cr"][0]))
    return out


@pytest.mark.parametrize(
    "n, alpha, rates",
    [
        (0.4, 0.4, (0.02, 0.003)),
        (1.0, 0.0, (10.0, 0.3)),
        (3.0, 0.5, (1e6, 3e4)),
        ([0.3, 1.0], [0.5, 0.0], (10.0, 3.0)),
        ([3.0, 0.4], [0.0, 0.4], (1e6, 0.003)),
    ],
)
def test_3d_point_under_uniaxial_stress_equals_1d_integrator(n, alpha, rates):
    """Lateral strain -ν ε is exact (every branch stays uniaxial), so the 3D law under that strain has
    zero lateral stress (< 1e-9 of σ, round-off of C~:s) and the 1D integrator's stress (< 1e-8: both
    Newton solves stop at ~1e-14; measured <= 1.1e-14), also with per-branch exponents."""
    c = card(n=n, alpha=alpha, rates=rates)
    law = law_from_card(c)
    t = np.linspace(0.0, 3.0, 61)
    e = 2e-3 * np.minimum(t / 0.2, 1.0) * np.where(t < 2.0, 1.0, -0.5)
    ref = uniaxial_response(c, t, strain=e)
    pts = _point_uniaxial(law, t, e)
    sig = np.array([p[0] for p in pts])
    scale = np.abs(ref.stress).max()
    assert np.abs(sig[:, 1:]).max() < 1e-9 * scale
    assert np.abs(sig[:, 0] - ref.stress).max() < 1e-8 * scale
    assert np.abs(np.array([p[1] for p in pts]) - ref.creep_strain).max() < 1e-8 * np.abs(e).max()
    assert ref.stress[-1] < 0 < ref.stress[30] < 0.8 * ref.stress.max()  # relaxes, then reversed


def test_equal_per_branch_exponents_are_the_scalar_card():
    """Lists whose entries agree integrate exactly as the scalar card (same law, same arithmetic): 3D
    point and 1D integrator under strain and stress control, bit for bit."""
    scalar = card()
    lists = card(n=[0.4, 0.4], alpha=[0.4, 0.4])
    assert isinstance(lists.branches.n, tuple) and law_from_card(lists) == law_from_card(scalar)
    t = np.linspace(0.0, 3.0, 31)
    e = 2e-3 * np.minimum(t / 0.2, 1.0) * np.where(t < 2.0, 1.0, -0.5)
    points = zip(_point_uniaxial(law_from_card(lists), t, e), _point_uniaxial(law_from_card(scalar), t, e))
    for a, b in points:
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    for kw in ({"strain": e}, {"stress": 1e5 * np.minimum(t / 0.2, 1.0)}):
        r1, r2 = uniaxial_response(lists, t, **kw), uniaxial_response(scalar, t, **kw)
        for f in ("strain", "stress", "creep_strain", "lateral_strain"):
            assert np.array_equal(getattr(r1, f), getattr(r2, f)), f


def test_strain_control_branches_relax_each_with_its_own_exponents():
    """Under strain control the branches share only ε, so after a strain step ε0 held: the linear branch
    (n = 1, α = 0) follows backward Euler's s = ε0 (1 + aΔt)^(-k) exactly, and the nonlinear one is the
    same branch alone on a card of its own (σ_alone - (1 - w) E ε0); E_inf ε0 + the two is the stress to
    round-off (measured 6e-16 of σ0; bound 1e-12)."""
    w, a, eps0 = (0.5, 0.3), (0.002, 2.0), 1e-3
    c = card(weights=w, rates=a, n=[0.4, 1.0], alpha=[0.4, 0.0])
    t = np.linspace(0.0, 2.0, 41)
    strain = np.full_like(t, eps0)
    res = uniaxial_response(c, t, strain=strain)
    alone = uniaxial_response(card(weights=(w[0],), rates=(a[0],), n=0.4, alpha=0.4), t, strain=strain)
    linear = eps0 * (1.0 + a[1] * (t[1] - t[0])) ** -np.arange(t.size)
    expected = (1 - sum(w)) * E * eps0 + (alone.stress - (1 - w[0]) * E * eps0) + w[1] * E * linear
    assert np.abs(res.stress - expected).max() < 1e-12 * E * eps0
    # both branches relax within the 2 s, the nonlinear one (n < 1) in finite time
    branch0 = (alone.stress - (1 - w[0]) * E * eps0) / (w[0] * E * eps0)
    assert 0.1 < branch0[4] < 0.9 and branch0[-1] < 1e-3 and linear[-1] < 0.05 * eps0
    # the 3D point agrees
    law = law_from_card(c)
    sig = np.array([p[0][0] for p in _point_uniaxial(law, t, strain)])
    assert np.abs(sig - expected).max() < 1e-8 * E * eps0


def test_confined_point_keeps_the_elastic_lateral_ratio():
    """Uniaxial strain ε = e(t) e1 (ramp, hold, partial unload): every branch strain stays ∝ e1, so
    σ22/σ11 = σ33/σ11 = ν/(1-ν) at all times (to round-off) while σ11 relaxes."""
    law = law_from_card(card())
    hist = init_history(law, (1,))
    t = np.linspace(0.0, 5.0, 101)
    e = 1e-3 * np.interp(t, [0, 0.5, 3, 4], [0, 1, 1, 0.4])
    t_prev, s11 = 0.0, []
    for ti, ei in zip(t, e):
        res = law.update(np.array([ei, 0, 0, 0, 0, 0.0])[:, None], hist, ti - t_prev)
        hist, t_prev = res.history, ti
        s = res.stress[:, 0]
        s11.append(s[0])
        if s[0] != 0:
            assert s[1] / s[0] == pytest.approx(NU / (1 - NU), rel=1e-12)
            assert s[2] / s[0] == pytest.approx(NU / (1 - NU), rel=1e-12)
            assert np.abs(s[3:]).max() <= 1e-12 * abs(s[0])
    s11 = np.array(s11)
    # held at 1e-3 the sublinear branches relax completely in finite time, to the equilibrium spring
    assert s11[60] < 0.85 * s11.max()
    assert s11[60] == pytest.approx(0.2 * E * (1 - NU) / ((1 + NU) * (1 - 2 * NU)) * 1e-3, rel=1e-9)


# -- FEM ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("formulation", ["3d", "axisymmetric"])
@pytest.mark.parametrize("load", ["strain", "stress"])
def test_fem_bar_matches_1d_integrator(formulation, load):
    """Homogeneous bar: FEM = 1D integrator to the Newton tolerance (1e-8 relative; bound 1e-7,
    measured 4e-11 strain control, 3e-15 stress control) under strain (ramp and hold: relaxation) and
    stress control (creep), and the lateral strain is -ν ε (bound 1e-7 of ε, measured 1.5e-10)."""
    c = card()
    amp = Amplitude(((0.0, 0.0), (0.2, 1.0))) if load == "strain" else Amplitude()
    t, eps, sig, lat, spread = bar(c, formulation, load, amp, 3.0, 0.05)
    assert np.abs(spread).max() < 1e-8 * np.abs(sig).max()
    assert np.abs(lat + NU * eps).max() < 1e-7 * np.abs(eps).max()
    if load == "strain":
        ref = uniaxial_response(c, t, strain=eps)
        assert np.abs(sig - ref.stress).max() < 1e-7 * np.abs(ref.stress).max()
        assert sig[-1] < 0.5 * sig.max()
    else:
        assert np.allclose(sig, 1e6, rtol=5e-8, atol=0)  # Newton at 1e-8 of the forces (7.9e-9)
        ref = uniaxial_response(c, t, stress=sig)
        assert np.abs(eps - ref.strain).max() < 1e-7 * np.abs(ref.strain).max()
        assert eps[-1] > 1.5 * eps[0]


def test_fem_bar_strain_step_from_rest_sublinear():
    """8-element 3D bar, end displacement from rest (points at exactly zero strain in the first
    Newton iteration, n = 0.4 < 1): converges thanks to the predictor tangent, = 1D to 1e-7."""
    c = card()
    mesh = meshes.box((1.0, 0.2, 0.2), (8, 1, 1))
    disc = Discretisation(mesh, "3d", 1)
    bcs = [
        Dirichlet("xmin", ("x",)),
        Dirichlet("ymin", ("y",)),
        Dirichlet("zmin", ("z",)),
        Dirichlet("xmax", ("x",), 2e-3, Amplitude(((0.0, 0.0), (0.1, 1.0)))),
    ]
    prob = Problem(disc, law_from_card(c), LoadSet(disc, bcs, []))
    out = []
    TimeStepping(
        prob,
        Controls(1.0, dt_initial=0.1, fixed_steps=True),
        [Output(lambda _, s: out.append((s.t, s.stress[0].mean())))],
    ).run()
    t, sig = np.array(out).T
    ref = uniaxial_response(c, t, strain=2e-3 * np.minimum(t / 0.1, 1.0)).stress
    assert np.abs(sig - ref).max() < 1e-7 * np.abs(ref).max()


def test_shaft_runs_with_branches_card_and_starts_at_glassy_lame(tmp_path, capsys):
    """The shaft model accepts the card; at t = 0 the step is elastic with the glassy moduli, so the
    inner convergence equals the elastic card's on the same mesh (Newton tolerance: < 1e-7) and the
    plane-strain Lamé value within the mesh error (6×6 P2 chords: measured 0.58 %, bound 1 %); it creeps
    afterwards.  The deformation criterion uses the equivalent power-hardening law fitted to the card's
    creep curves (reported with its fit error) and the command prints its thickness."""
    from icebond.macro.cli import main
    from icebond.macro.shaft import ShaftModel, run_shaft

    c = card()
    model = ShaftModel(1.0, 2.0, 1e6, 100.0, radial_elements=6, angular_elements=6)
    res = run_shaft(c, model)
    elastic = MaterialCard.from_dict({"law": "elastic", "elastic": {"youngs_modulus": E, "poisson": NU}})
    ref = run_shaft(elastic, ShaftModel(1.0, 2.0, 1e6, 0.0, radial_elements=6, angular_elements=6))
    assert res.time[0] == 0 and res.time[-1] == pytest.approx(100.0)
    assert res.convergence[0] == pytest.approx(ref.convergence[0], rel=1e-7)
    assert res.convergence[0] == pytest.approx(-cf.lame_displacement(1.0, 2.0, 1e6, E, NU, 1.0), rel=0.01)
    assert res.convergence[-1] > 1.5 * res.convergence[0]
    eq = res.design["equivalent_creep_law"]
    assert eq["A"] > 0 and eq["n"] > 0 and eq["hardening"] >= 0 and eq["rms_relative_error"] < 0.5
    # the equivalent law of this card (equilibrium spring: its creep saturates) is a rough fit (36 %
    # RMS); the estimate lands 22 % above the FEM convergence (bound: a factor 1.5)
    assert 1 / 1.5 < res.design["estimate_convergence_m"] / res.convergence[-1] < 1.5
    # the elastic convergence alone (1.9 cm) exceeds the default allowable 1 % of a: no wall is enough
    assert res.design["deformation_criterion_thickness_m"] is None
    # the command line: same files and headers, the strength formulas printed
    (tmp_path / "c.toml").write_text(CARD_TEXT)
    out = tmp_path / "o"
    rc = main(
        [
            "shaft",
            "--card",
            str(tmp_path / "c.toml"),
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "100",
            "--out",
            str(out),
            "--radial-elements",
            "4",
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "lame clapeyron thickness" in text and "deformation criterion thickness" in text
    assert (out / "convergence.csv").read_text().splitlines()[0] == "time_s,convergence_m"
    assert (out / "profile.csv").read_text().splitlines()[
        0
    ] == "r_m,sigma_r_Pa,sigma_theta_Pa,sigma_z_Pa,eq_creep_strain"
    d = json.loads((out / "design.json").read_text())["design"]
    assert "steady_convergence_rate_m_per_s" not in d
    assert d["equivalent_creep_law"]["stresses_Pa"][0] == pytest.approx(0.5e6)
    assert d["fem_convergence_m"] > 0
    prof = np.array([r.split(",") for r in (out / "profile.csv").read_text().splitlines()[1:]], dtype=float)
    assert np.all(prof[:, 4] > 0)  # eq_creep_strain: the branches' mean creep


@pytest.mark.parametrize("n, alpha", [(0.4, 0.4), (0.2, 1.0), (1.0, 0.0)])
def test_equivalent_hardening_law_is_exact_for_one_branch_without_spring(n, alpha):
    """One branch and E_inf = 0: under constant σ the branch strain stays σ/E and its creep is
    ((1+α) a (σ/E)^n t)^(1/(1+α)) exactly (H form, any step), so the fitted equivalent law is
    A = a / E^n with the branch's n and α, to round-off."""
    from icebond.macro import design

    c = card(weights=(1.0,), rates=(0.05,), n=n, alpha=alpha)
    eq = design.equivalent_hardening_law(c, 1e6, 1e4)
    assert eq["n"] == pytest.approx(n, rel=1e-9) and eq["hardening"] == pytest.approx(alpha, abs=1e-9)
    assert eq["A"] == pytest.approx(0.05 / E**n, rel=1e-7) and eq["rms_relative_error"] < 1e-9
    with pytest.raises(ValueError, match="p > 0"):
        design.equivalent_hardening_law(c, 0.0, 1e4)

"""The creep bond with the settings of MUSEN's ModelSBCreep that the paper does not report
(docs/musen_parity.md): tangential yield, the stress criterion's sign taken from the total strain, and
MUSEN's explicit creep numerics - each against a closed form, and the kernel against its NumPy twin."""

import math

import numpy as np
import pytest
from creep_bond_reference import creep_bond_forces_reference
from random_bonds import random_bonds  # tests/random_bonds.py

from icebond.micro.laws.creep_bond import CreepBondParams, creep_bond_forces
from icebond.micro.state import Bonds

E, NU = 3.5e8, 0.31
G = E / (2 * (1 + NU))
L0, D = 1.0e-3, 0.5e-3
AREA = math.pi * D**2 / 4


def pair(L=L0, dy=0.0):
    x = np.array([[0.0, 0.0, 0.0], [L, dy, 0.0]])
    return x, Bonds.create(np.array([[0.0, 0.0, 0.0], [L0, 0.0, 0.0]]), [[0, 1]], D)


def step(x, b, params, dt, v=None, kernel=creep_bond_forces):
    v = np.zeros_like(x) if v is None else v
    f, t = np.zeros_like(x), np.zeros_like(x)
    nb = kernel(
        x,
        v,
        np.zeros_like(x),
        f,
        t,
        b.pairs,
        b.L0,
        b.area,
        b.inertia,
        b.radius,
        b.eps_cr,
        b.sigma_n,
        b.ut,
        b.mt,
        b.mb,
        b.n_prev,
        b.broken,
        params.packed(),
        dt,
    )
    return f, nb


@pytest.mark.parametrize("eps,ratio", [(2e-3, 3.0), (-2e-3, 3.0), (-2e-3, 1.0)])
def test_tangential_yield_caps_tau_at_the_yield_strength(eps, ratio):
    """Sheared at a constant rate far past yield (A = 0): tau = G u / L0 until it reaches sigma_y
    (x ratio while the bond is compressed), then the shear force stays sigma_y A_b exactly; unloading
    from there is elastic. Without tangential_yield the same shear runs on linearly."""
    sy, vy, dt = 1.0e5, 1e-3, 1e-6
    cap = sy * (ratio if eps < 0 else 1.0)
    for on in (True, False):
        params = CreepBondParams(E, NU, yield_strength=sy, yield_compression_ratio=ratio, tangential_yield=on)
        x, b = pair(L0 * (1 + eps))
        v = np.zeros_like(x)
        v[1, 1] = vy
        for k in range(1, 3001):  # u = vy dt k up to 3e-6 m: elastic tau would reach 4.0e5 Pa
            x[1, 1] = 0.0  # the shear is in the displacement history only, not the geometry
            f, _ = step(x, b, params, dt, v=v)
            elastic = G * vy * dt * k / L0
            expected = min(elastic, cap) if on else elastic
            assert -f[1, 1] == pytest.approx(expected * AREA, rel=1e-9), (on, k)
        assert bool(np.linalg.norm(b.ut[0]) * G / L0 == pytest.approx(cap, rel=1e-12)) is on
    # the normal stress is untouched by the tangential cap (the geometry holds eps)
    assert b.sigma_n[0] == pytest.approx(max(min(E * eps, sy), -sy * ratio), rel=1e-9)


def test_the_stress_criterion_sign_follows_the_total_strain_on_request():
    """A stretched bond (eps = +1e-3) whose creep strain exceeds it carries a compressive stress,
    sigma = E (eps - eps_cr) = -3.5e5 Pa. Eq. 13 with the stress's own sign: -3.5e5 < 3e5, intact.
    MUSEN's rule (tension where the total strain is positive): +3.5e5 >= 3e5, broken. The reverse
    (compressed bond, tensile stress) breaks by its own sign and survives by the strain's."""
    smax = 3.0e5
    for eps, eps_cr, breaks_by_stress in ((1e-3, 2e-3, False), (-1e-3, -2e-3, True)):
        for by_strain in (False, True):
            params = CreepBondParams(E, NU, normal_strength=smax, stress_sign_by_strain=by_strain)
            x, b = pair(L0 * (1 + eps))
            b.eps_cr[0] = eps_cr
            _, nb = step(x, b, params, 1e-9)
            assert nb == (breaks_by_stress != by_strain), (eps, by_strain)


def test_explicit_creep_is_forward_euler_in_the_force_and_exact_creep_is_not():
    """Held strain, linear Maxwell bond (m = 1), E A dt = 0.01. MUSEN's explicit update: the force of
    step k is E A_b eps_el,k with eps_el,k+1 = eps_el,k (1 - E A dt), so after N steps the force is
    F0 (1 - E A dt)^N - the forward-Euler solution, 0.99^100 = 0.36603 of F0 at step 101. The exact
    integration gives F0 exp(-E A t) at the end of each step: exp(-1.01) = 0.36422 at step 101."""
    eps0, dt = 2e-3, 1e-6
    A = 0.01 / (E * dt)
    f0 = E * eps0 * AREA
    for explicit, expected in ((True, 0.99**100), (False, math.exp(-1.01))):
        params = CreepBondParams(E, NU, creep_A=A, creep_m=1.0, explicit_creep=explicit)
        x, b = pair(L0 * (1 + eps0))
        b.sigma_n[0] = E * eps0
        for k in range(101):
            f, _ = step(x, b, params, dt)
        assert f[1, 0] / -f0 == pytest.approx(expected, rel=1e-12), explicit


def test_explicit_creep_in_the_first_step_uses_the_stress_before_creep():
    """Norton (m = 0.1, sigma in Pa): the first step's force is the full elastic E eps A_b, and the
    creep strain afterwards is eps_cr = dt A sigma^m (nothing crept before the force)."""
    A, m, eps0, dt = 0.1, 0.1, 2e-3, 1e-6
    params = CreepBondParams(E, NU, creep_A=A, creep_m=m, explicit_creep=True)
    x, b = pair(L0 * (1 + eps0))
    f, _ = step(x, b, params, dt)
    assert -f[1, 0] == pytest.approx(E * eps0 * AREA, rel=1e-14)
    assert b.eps_cr[0] == pytest.approx(dt * A * (E * eps0) ** m, rel=1e-12)


def test_explicit_shear_creep_shrinks_the_shear_displacement_by_dt_A_tau_m_L0():
    """Held shear displacement u0 (no motion), m = 1: |u| shrinks by dt A (G |u| / L0) L0 = dt A G |u| per
    step, so |u_N| = u0 (1 - G A dt)^N; the exact update gives u0 exp(-G A N dt)."""
    u0, dt = 1e-6, 1e-6
    A = 0.02 / (G * dt)
    for explicit, expected in ((True, 0.98**50), (False, math.exp(-1.0))):
        params = CreepBondParams(E, NU, creep_A=A, creep_m=1.0, explicit_creep=explicit)
        x, b = pair()
        b.ut[0] = [0.0, u0, 0.0]
        for _ in range(50):
            step(x, b, params, dt)
        assert b.ut[0, 1] / u0 == pytest.approx(expected, rel=1e-12), explicit


@pytest.mark.parametrize(
    "explicit,tangential_yield,by_strain", [(True, True, True), (False, True, False), (True, False, False)]
)
def test_kernel_equals_numpy_reference_with_musen_settings(explicit, tangential_yield, by_strain):
    xs, b1, b2, v, _ = random_bonds(11)
    params = CreepBondParams(
        E,
        NU,
        creep_A=0.1,
        creep_m=0.1,
        yield_strength=3e4,
        yield_compression_ratio=2.0,
        normal_strength=1.5e5,
        shear_strength=1.5e6,
        fracture_strain=0.02,
        tangential_yield=tangential_yield,
        stress_sign_by_strain=by_strain,
        explicit_creep=explicit,
    )
    f1, nb1 = step(xs, b1, params, 1e-6, v=v)
    f2, nb2 = step(xs, b2, params, 1e-6, v=v, kernel=creep_bond_forces_reference)
    assert nb1 == nb2 and nb1 > 0 and (~b1.broken).sum() > 30
    np.testing.assert_array_equal(b1.broken, b2.broken)
    capped = np.linalg.norm(b1.ut[~b1.broken], axis=1) * G / b1.L0[~b1.broken]
    if tangential_yield and not explicit:
        assert capped.max() <= 2.0 * 3e4 * (1 + 1e-12)
    for a, c in [(f1, f2), (b1.ut, b2.ut), (b1.eps_cr, b2.eps_cr), (b1.sigma_n, b2.sigma_n)]:
        np.testing.assert_allclose(a, c, rtol=2e-6, atol=1e-12 * np.abs(c).max())


def test_the_paper_presets_state_every_setting_the_paper_leaves_out():
    """Every [unreported] entry of micro/paper/paper.toml has a source and is what paper_case uses; the
    MUSEN settings the paper does not report are all among them."""
    from icebond.micro.paper.presets import MATERIALS, paper_case, unreported_settings

    table = unreported_settings()
    for key in (
        "yield_strength",
        "yield_compression_ratio",
        "tangential_yield",
        "fracture_strain",
        "fracture_strain_compressive",
        "breakage",
        "stress_sign",
        "creep_integration",
        "creep_stress_unit",
    ):
        assert f"bond_material.{key}" in table, key
    for material in MATERIALS:
        case = paper_case(material, "low", 75)
        for dotted, entry in table.items():
            assert len(entry["source"]) > 20, dotted
            if "value" in entry:
                section, key = dotted.split(".")
                assert getattr(getattr(case, section), key) == entry["value"], (material, dotted)


def test_a_case_with_musen_semantics_runs_from_its_toml(tmp_path):
    """The MUSEN keys of a case file reach the kernel's parameters; a bad value is one line naming it."""
    from icebond.micro.case import CaseError, case_from_dict, case_to_toml, load_case
    from icebond.micro.laws.creep_bond import P_EXPLICIT, P_SIGN_STRAIN, P_TY, P_TY_C
    from icebond.micro.paper.presets import paper_case
    from icebond.micro.system import bond_params

    d = paper_case("polyethylene", "high", 100).to_dict()
    d["bond_material"].update(
        tangential_yield=True,
        stress_sign="total_strain",
        creep_integration="explicit",
        yield_strength=2.0e6,
        yield_compression_ratio=2.0,
        fracture_strain=0.1,
        breakage=["strain"],
    )
    path = tmp_path / "musen.toml"
    path.write_text(case_to_toml(case_from_dict(d)))
    p = bond_params(load_case(path)).packed()
    assert p[P_EXPLICIT] == 1.0 and p[P_SIGN_STRAIN] == 1.0 and p[P_TY] == 2.0e6 and p[P_TY_C] == 4.0e6
    for key, bad in (("stress_sign", "strain"), ("creep_integration", "implicit")):
        d2 = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
        d2["bond_material"][key] = bad
        with pytest.raises(CaseError, match=f"{key} = '{bad}'"):
            case_from_dict(d2)

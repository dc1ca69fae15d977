"""Silo with a Coulomb wall: wall tangent by finite differences, Janssen trend at t = 0, creep."""

import numpy as np

from icebond.macro import closed_forms as cf
from icebond.macro.card import MaterialCard
from icebond.macro.silo import SiloModel, build, run_silo

EL = {"youngs_modulus": 5.0e7, "poisson": 0.3}
ELASTIC = MaterialCard.from_dict({"law": "elastic", "elastic": EL})
R, H, RHO, MU = 2.0, 12.0, 1600.0, 0.4


def test_wall_tangent_matches_finite_differences():
    """In a state with sliding, sticking and open points the interface tangent equals central
    differences of the wall force (errors O(h^2), tolerance 1e-6 of the largest entry)."""
    prob = build(ELASTIC, SiloModel(1.0, 2.0, RHO, MU, 0.0, radial_elements=2, vertical_elements=4))
    wall = prob.walls[0]
    rng = np.random.default_rng(3)
    n = prob.disc.ndofs
    u = 1e-4 * rng.standard_normal(n)
    slip = 2e-5 * rng.standard_normal(wall.init_history().shape)
    traction, D, _ = wall.update(u, slip)
    g = np.einsum("dfq,dfq->fq", wall.displacement(u), wall.n)
    assert (g > 0).any() and (g < 0).any()
    dofs = np.unique(wall.dofs)
    K = -wall.element_matrices(D)  # d f_wall / d u per facet
    Kg = np.zeros((n, n))
    for f in range(wall.dofs.shape[0]):
        Kg[np.ix_(wall.dofs[f], wall.dofs[f])] += K[f]
    h = 1e-10
    for j in dofs:
        e = np.zeros(n)
        e[j] = h
        fd = (wall.force(wall.update(u + e, slip)[0]) - wall.force(wall.update(u - e, slip)[0])) / (2 * h)
        assert np.abs(fd - Kg[:, j]).max() < 1e-6 * np.abs(Kg).max()


def test_janssen_profile_at_t0():
    """Elastic fill at t = 0.  The wall friction is fully mobilised (shear = mu p) over the wall, and the
    wall pressure follows Janssen's curve for K = nu/(1-nu) (the lateral ratio of confined elastic
    compression): within 12 % between 10 % and 80 % of the depth, mean deviation < 3 %, and it
    saturates — at 80 % depth it is below 70 % of the frictionless (hydrostatic-K) value."""
    res = run_silo(ELASTIC, SiloModel(R, H, RHO, MU, 0.0, radial_elements=8, vertical_elements=48))
    d, p, s = res.wall_depth, res.wall_pressure[0.0], res.wall_shear[0.0]
    K = 0.3 / 0.7
    jan = cf.janssen_wall_pressure(d, RHO * 9.81, 2 * R, MU, K)
    sel = (d > 0.1 * H) & (d < 0.8 * H)
    dev = p[sel] / jan[sel] - 1
    assert np.abs(dev).max() < 0.12
    assert abs(dev.mean()) < 0.03
    assert np.allclose(s[sel], MU * p[sel], rtol=1e-6)
    deep = np.argmin(np.abs(d - 0.8 * H))
    assert p[deep] < 0.7 * K * RHO * 9.81 * d[deep]
    assert 0.3 < res.lateral_ratio < 0.5


def test_creep_settlement_grows_and_wall_pressure_rises():
    """Norton creep of the fill: settlement grows monotonically; creep is isochoric and deviatoric
    stresses relax, so the wall pressure increases toward the hydrostatic limit."""
    card = MaterialCard.from_dict({"law": "norton", "elastic": EL, "norton": {"A": 1e-17, "n": 2.0}})
    res = run_silo(
        card,
        SiloModel(
            R,
            H,
            RHO,
            MU,
            30 * 86400.0,
            radial_elements=4,
            vertical_elements=16,
            order=2,
            snapshots=3,
            creep_increment=2e-3,
        ),
    )
    assert np.all(np.diff(res.settlement) >= -1e-12)
    assert res.settlement[-1] > 1.3 * res.settlement[0]
    times = sorted(res.wall_pressure)
    p0, p1 = res.wall_pressure[times[0]], res.wall_pressure[times[-1]]
    mid = (res.wall_depth > 0.2 * H) & (res.wall_depth < 0.8 * H)
    assert np.mean(p1[mid]) > 1.02 * np.mean(p0[mid])

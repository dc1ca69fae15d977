"""A card law from outside the package, for tests/coupling/test_card_law_plugin.py: a Maxwell solid.

Elastic bulk, and a shear spring in series with a linear deviatoric dashpot of viscosity η:
ė_cr = s / (2η).  Under uniaxial stress σ it creeps at ε̇_cr = σ / (3η), so ε(t) = σ/E + σ t/(3η); in
the card's Norton form it is n = 1, A = 1/(3η) (ṗ = A q), which the shaft's closed forms use exactly.
Its card table is ``[maxwell] viscosity = ...`` (Pa s, a time-like number: in reduced time ξ = a t it is
η / a).  The file brings everything a law needs: the table, the 3D point law, a 1D integrator of the two
uniaxial paths, the fit of E, ν and η to virtual experiments and its report panel; importing it
registers them (the three registry lines at the bottom).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from icebond.coupling.fit.common import LawFit, finish_card, initial_nu, register_law_fit, seed_and_bound_notes
from icebond.macro import tensor
from icebond.macro.laws import CardLaw, CardTable, LawUpdate, register_card_law, register_card_table
from icebond.macro.laws.registry import finite_positive, number, take


@dataclass(frozen=True)
class MaxwellParams:
    viscosity: float  # Pa s


def _read(table: dict, source: str) -> MaxwellParams:
    take(table, "maxwell", source, required=("viscosity",))
    return MaxwellParams(number(table, "maxwell.viscosity", source))


def _check(p: MaxwellParams, source: str) -> None:
    finite_positive(source, "maxwell.viscosity", p.viscosity)


TABLE = CardTable(
    "maxwell",
    MaxwellParams,
    _read,
    lambda p: {"viscosity": p.viscosity},
    _check,
    lambda p, a: MaxwellParams(p.viscosity / a),
    rates=("viscosity",),
    doc="viscosity (Pa s) of the deviatoric dashpot",
)


@dataclass(frozen=True)
class Maxwell:
    """The point law: backward Euler, which is exact for the dashpot at constant stress."""

    bulk_modulus: float
    shear_modulus: float
    viscosity: float
    name = "maxwell"

    @classmethod
    def from_card(cls, card) -> "Maxwell":
        return cls(card.elastic.bulk_modulus, card.elastic.shear_modulus, card.maxwell.viscosity)

    def history_fields(self) -> dict:
        return {"eps_cr": (6,), "p_cr": ()}

    def update(self, eps, history, dt) -> LawUpdate:
        G, K = self.shear_modulus, self.bulk_modulus
        r = 1.0 / (1.0 + G * np.asarray(dt, dtype=float) / self.viscosity)
        s = 2.0 * G * r * (tensor.deviator(eps) - history["eps_cr"])
        deps_cr = np.asarray(dt, dtype=float) * s / (2.0 * self.viscosity)
        stress = s.copy()
        stress[:3] += K * tensor.trace(eps)
        dp = np.sqrt(2.0 / 3.0) * tensor.norm(deps_cr)
        return LawUpdate(
            stress,
            tensor.isotropic_tangent(K, G * r, eps.shape[1:]),
            {"eps_cr": history["eps_cr"] + deps_cr, "p_cr": history["p_cr"] + dp},
            dp,
        )


def integrate(card, t, ctrl, stress_control: bool, confined: bool, substeps: int) -> np.ndarray:
    """The two uniaxial paths in closed recursions (c: the axial creep strain, the lateral -c/2)."""
    E, nu, eta = card.elastic.youngs_modulus, card.elastic.poisson, card.maxwell.viscosity
    G, K = card.elastic.shear_modulus, card.elastic.bulk_modulus
    out = np.zeros((5, t.size))
    c, prev_t, prev_x = 0.0, t[0], 0.0
    for k in range(t.size):
        n_sub = 1 if k == 0 else substeps
        for j in range(1, n_sub + 1):
            x = prev_x + (ctrl[k] - prev_x) * j / n_sub
            dt = 0.0 if k == 0 else (t[k] - prev_t) / n_sub
            if not confined:  # σ = E (ε - c), ċ = σ / (3η)
                if stress_control:
                    sa, c = x, c + dt * x / (3.0 * eta)
                    ea = x / E + c
                else:
                    ea = x
                    sa = E * (ea - c) / (1.0 + E * dt / (3.0 * eta))
                    c += dt * sa / (3.0 * eta)
                er, sl = -nu * sa / E - 0.5 * c, 0.0
            else:  # s_a = 2G (2ε/3 - c), ċ = s_a / (2η), σ_a = K ε + s_a
                g = 1.0 / (1.0 + G * dt / eta)
                if stress_control:
                    ea = (x + 2.0 * G * g * c) / (K + 4.0 * G * g / 3.0)
                else:
                    ea = x
                s_dev = 2.0 * G * g * (2.0 * ea / 3.0 - c)
                c += dt * s_dev / (2.0 * eta)
                sa, sl, er = K * ea + s_dev, K * ea - 0.5 * s_dev, 0.0
        prev_t, prev_x = t[k], ctrl[k]
        out[:, k] = (ea, sa, er, sl, c)
    return out


LAW = CardLaw(
    "maxwell",
    ("maxwell",),
    Maxwell.from_card,
    integrate=integrate,
    norton=lambda card: (1.0 / (3.0 * card.maxwell.viscosity), 1.0, 0.0),
    doc="a Maxwell solid: elastic bulk, a shear spring in series with a linear dashpot",
)


@dataclass
class MaxwellFitParams:
    youngs_modulus: float
    poisson: float
    viscosity: float
    sigma_0: float | None = None
    rate_0: float | None = None
    k: float | None = None
    cost: float = 0.0
    status: str = ""
    law = "maxwell"

    @property
    def weights(self) -> np.ndarray:
        return np.array([1.0])  # the shear relaxes fully

    @property
    def times(self) -> np.ndarray:
        return np.array([self.viscosity / (self.youngs_modulus / (2.0 * (1.0 + self.poisson)))])

    def card(self, extra: dict | None = None, source: str = "fit"):
        return finish_card(
            {
                "law": "maxwell",
                "maxwell": {"viscosity": self.viscosity},
                "elastic": {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson},
            },
            self,
            extra,
            source,
        )

    def flat(self) -> dict:
        out = {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson, "viscosity": self.viscosity}
        if self.sigma_0 is not None:
            out.update(sigma_0=self.sigma_0, k=self.k)
        return out


class MaxwellFit(LawFit):
    """E, ν and η by least squares on the curves up to their fitted end (stress of strain-controlled
    tests over their peak, strain of creep tests over their final strain, the lateral strain for ν)."""

    law = "maxwell"

    def fit(self, experiments) -> MaxwellFitParams:
        from icebond.coupling.validation import predict

        def params(x):
            return MaxwellFitParams(float(np.exp(x[0])), float(x[1]), float(np.exp(x[2])))

        def residuals(x):
            card = params(x).card()
            out = []
            for e in experiments:
                p, n = predict(card, e), e.fit_end
                if e.control == "strain":
                    out.append((p.axial_stress[:n] - e.axial_stress[:n]) / np.max(np.abs(e.axial_stress[:n])))
                else:
                    out.append((p.axial_strain[:n] - e.axial_strain[:n]) / np.max(np.abs(e.axial_strain[:n])))
                if not e.confined:
                    out.append(
                        (p.lateral_strain[:n] - e.lateral_strain[:n])
                        / max(np.max(np.abs(e.lateral_strain[:n])), 1e-300)
                    )
            return np.concatenate(out)

        rate = [e for e in experiments if e.kind == "rate" and not e.confined]
        e0 = max(float(e.axial_stress[2] / e.axial_strain[2]) for e in rate) if rate else 1e8
        x0 = [np.log(e0), initial_nu(experiments), np.log(e0 * 0.1)]
        sol = least_squares(
            residuals,
            x0,
            bounds=([-np.inf, -0.9, -np.inf], [np.inf, 0.499, np.inf]),
            x_scale=[1.0, 0.1, 1.0],
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
        )
        p = params(sol.x)
        p.cost, p.status = float(sol.cost), sol.message
        return p

    def provenance(self) -> dict:
        return {"method": "least_squares of E, nu and the viscosity on the curves (tests/toy_card_law.py)"}

    def diagnostics(self, pooled, fitted, strength_note, seed_notes, seed_params) -> dict:
        out = {"strength_note": strength_note}
        seed_and_bound_notes(out, [], pooled, seed_params, seed_notes)
        return out

    @staticmethod
    def spectrum_panel(ax, result) -> None:
        t = float(result.params.times[0])
        ax.vlines([t], 0, [1.0], color="C4", lw=3, label=f"Maxwell time η/G = {t:.4g} s")
        ax.set_xscale("log")
        ax.set_xlabel("Maxwell time η/G / s")
        ax.set_title("one Maxwell dashpot (toy law)", fontsize=10)

    @staticmethod
    def summary_lines(card) -> list[str]:
        return [f"  maxwell viscosity / (Pa s)  {card.maxwell.viscosity:.6g}"]


register_card_table(TABLE)
register_card_law(LAW)
register_law_fit(MaxwellFit)

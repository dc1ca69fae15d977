"""The reference paper's configurations as complete cases (`icebond micro case`)."""

from __future__ import annotations

import math
from importlib import resources

import tomllib

from ..case import Bonding, Case, CaseError, Loading, Output, Packing, ParticleMaterial, WallMaterial
from ..laws.creep_bond import CreepBondMaterial

MATERIALS = ("polyethylene", "glass", "alpha_alumina", "sand")
RATES = ("high", "low")
SATURATIONS = (100, 75)
DEFAULT_END_STRAIN = 0.06
MIN_PARTICLES_ACROSS = 3
# Solid fraction in the layer within d/2 of a wall relative to the bulk: the radial porosity profile of
# spheres against a wall oscillates about roughly twice the bulk porosity over the first half diameter.
WALL_LAYER_SOLID_RATIO = 0.55


def wall_layer_fraction(d: float, diameter: float, height: float) -> float:
    """Share of a cylinder's volume within d/2 of its side, base or top."""
    return 1.0 - (diameter - d) ** 2 * (height - d) / (diameter**2 * height)


def scaled_porosity(porosity: float, d: float, diameter: float, height: float, scale: float) -> float:
    """Porosity of the same random packing in a specimen scaled by `scale` (particles unchanged).

    The paper's porosity holds for its 10 x 16 mm specimen. A smaller container has relatively more
    wall layer, where spheres pack looser, so the same bulk packing has a higher mean porosity (a
    random packing at the full-size value would be jammed). The bulk solid fraction is recovered from
    the full-size value and the wall-layer share, then applied to the scaled container.
    """
    c = 1.0 - WALL_LAYER_SOLID_RATIO
    bulk_solid = (1.0 - porosity) / (1.0 - c * wall_layer_fraction(d, diameter, height))
    return 1.0 - bulk_solid * (1.0 - c * wall_layer_fraction(d, diameter * scale, height * scale))


def paper_data() -> dict:
    return tomllib.loads(resources.files(__package__).joinpath("paper.toml").read_text())


def paper_case(
    material: str = "polyethylene",
    rate: str = "high",
    saturation: int = 100,
    scale: float = 1.0,
    seed: int = 0,
    end_strain: float = DEFAULT_END_STRAIN,
) -> Case:
    """Case for one paper configuration; scale < 1 shrinks the specimen (not the particles; the
    porosity is corrected for the larger share of loosely packed wall layer, see scaled_porosity)."""
    if material not in MATERIALS:
        raise CaseError(f"material {material!r}: expected one of {list(MATERIALS)}")
    if rate not in RATES:
        raise CaseError(f"rate {rate!r}: expected one of {list(RATES)}")
    if int(saturation) not in SATURATIONS:
        raise CaseError(f"saturation {saturation!r}: expected one of {list(SATURATIONS)}")
    if not 0.0 < scale <= 1.0:
        raise CaseError(f"scale {scale!r}: expected a number in (0, 1]")
    d = paper_data()
    m = d["materials"][material]
    sp = d["specimen"]
    # a random packing needs room: below ~3 particles across it jams against the walls
    min_scale = MIN_PARTICLES_ACROSS * m["particle_diameter"] / sp["diameter"]
    if scale < min_scale:
        raise CaseError(
            f"scale {scale!r}: the {material} specimen would be {scale * sp['diameter'] * 1e3:.2g} mm "
            f"across, fewer than {MIN_PARTICLES_ACROSS} particles of {m['particle_diameter'] * 1e3:g} mm; "
            f"expected a scale >= {math.ceil(min_scale * 100) / 100:g}"
        )
    porosity = (
        m["porosity"]
        if scale == 1.0
        else scaled_porosity(m["porosity"], m["particle_diameter"], sp["diameter"], sp["height"], scale)
    )
    sat = str(int(saturation))
    e = d["restitution"]["value"]
    case = Case(
        name=f"{material}_{rate}_{sat}" + (f"_scale{scale:g}" if scale != 1.0 else ""),
        particle_material=ParticleMaterial(
            youngs_modulus=m["youngs_modulus"],
            poisson=m["poisson"],
            density=m["density"],
            sliding_friction=m["sliding_friction"],
            rolling_friction=m["rolling_friction"],
            restitution=e,
        ),
        wall_material=WallMaterial(
            youngs_modulus=d["wall"]["youngs_modulus"],
            poisson=d["wall"]["poisson"],
            sliding_friction=m["wall_sliding_friction"],
            rolling_friction=m["wall_rolling_friction"],
            restitution=e,
        ),
        bond_material=CreepBondMaterial(
            youngs_modulus=d["bond"]["youngs_modulus"],
            poisson=d["bond"]["poisson"],
            diameter=m["bond_diameter"][sat],
            creep_A=m["creep_A"],
            creep_m=m["creep_m"],
            normal_strength=m["strength"][rate],
            shear_strength=m["strength"][rate],
        ),
        packing=Packing(
            specimen_diameter=d["specimen"]["diameter"] * scale,
            specimen_height=d["specimen"]["height"] * scale,
            particle_diameter=m["particle_diameter"],
            porosity=porosity,
            seed=seed,
        ),
        # lgen_min defaults to -max_overlap: the pairs the generator left touching are bonded too
        bonding=Bonding(lgen_max=m["lgen_max"][sat]),
        loading=Loading(punch_velocity=d["punch_velocity"][rate], end_strain=end_strain),
        output=Output(),
    )
    for dotted, entry in d["unreported"].items():  # what the paper leaves out, explicitly (paper.toml)
        if "value" not in entry:
            continue
        table, key = dotted.split(".")
        value = entry["value"]
        setattr(getattr(case, table), key, list(value) if isinstance(value, list) else value)
    return case.validate("paper case")


def unreported_settings() -> dict[str, dict]:
    """The settings the paper does not report: {"table.key": {"value": ..., "source": ...}} (paper.toml)."""
    return paper_data()["unreported"]


def default_case() -> Case:
    """The built-in default case of `icebond micro run` without a case file."""
    return paper_case("polyethylene", "high", 100)

"""Macro: scikit-fem creep/viscoelastic models driven by a material card.

The card API (``macro.card``) imports no FE code, so coupling can write cards cheaply; the FE names
below are imported on first use.

Layout: ``card`` (the card's data model, TOML/JSON I/O and validation), ``uniaxial`` (the one 1D
integrator of a card along the uniaxial-stress and uniaxial-strain paths, also used by coupling; numba
kernels over arrays in ``uniaxial_kernels``), ``laws`` (the 3D point laws), ``discretisation``/``loads``/``wall``/``solver``/``linsolve``
(the FE problem), ``temperature`` (the card's shift factor a_T, no FE code) and ``thermal`` (temperature
fields on the mesh, steady conduction), ``output`` (VTK, CSV, plots), ``shaft``/``silo``/``model``/``design`` (applications),
``closed_forms``, ``meshes``, ``tensor``, ``cli``.  macro imports numpy, scipy, scikit-fem, numba (the 1D
kernels), ``icebond.common`` and the card it is given, never ``icebond.micro`` nor ``icebond.coupling``.  Inside macro,
``uniaxial`` imports no other macro module (it knows cards by their attributes), ``card`` none (but
``uniaxial`` on first use of the two names it still hands out to old callers; files go through
``icebond.common.atomic``, the bottom layer); neither imports FE code.
"""

from __future__ import annotations

import importlib

from icebond.common.numba_cache import configure as _configure_numba_cache

from .card import (
    CardError,
    ElasticParams,
    MaterialCard,
    NortonParams,
    PronyParams,
    StrengthParams,
    TemperatureParams,
    load_card,
)

# numba's cache (unless micro set it up first, to the same folder): keyed by the kernel modules (icebond.common.numba_cache)
_configure_numba_cache()

_LAZY = {
    "UniaxialResponse": "uniaxial",
    "uniaxial_response": "uniaxial",
    "Discretisation": "discretisation",
    "FORMULATIONS": "discretisation",
    "LoadSet": "loads",
    "Dirichlet": "loads",
    "Pressure": "loads",
    "Gravity": "loads",
    "Amplitude": "loads",
    "CoulombWall": "wall",
    "WallInterface": "wall",
    "Problem": "solver",
    "TimeStepping": "solver",
    "Controls": "solver",
    "Output": "solver",
    "ConvergenceError": "solver",
    "VTKSeries": "output",
    "Projector": "output",
    "law_from_card": "laws",
    "card_law": "laws",
    "register_card_law": "laws",
    "register_card_table": "laws",
    "ShaftModel": "shaft",
    "run_shaft": "shaft",
    "SiloModel": "silo",
    "run_silo": "silo",
    "load_model": "model",
    "run_model": "model",
    "ModelError": "model",
    "meshes": None,
    "closed_forms": None,
    "design": None,
    "tensor": None,
    "thermal": None,
}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'macro' has no attribute {name!r}")
    mod = _LAZY[name]
    if mod is None:
        return importlib.import_module(f".{name}", __name__)
    return getattr(importlib.import_module(f".{mod}", __name__), name)


__all__ = [
    "CardError",
    "ElasticParams",
    "MaterialCard",
    "NortonParams",
    "PronyParams",
    "StrengthParams",
    "TemperatureParams",
    "load_card",
    *_LAZY,
]

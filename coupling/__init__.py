"""Coupling: micro virtual experiments -> homogenised viscoelastic law -> material card.

Layout: ``experiments`` runs the virtual experiments (micro task farm); ``data`` reads them (the
experiment data model); ``fit`` orchestrates the fit and picks one law's fit by name (``LAW_FITS``:
``fit_prony_norton``, ``fit_branches``, both behind ``fit_common.LawFit`` with the shared helpers);
``validation`` holds hold-out, errors, uncertainty, validity and provenance; ``law`` the card on the
experiments' two paths (on macro's one 1D integrator, ``macro.uniaxial``); ``report``, ``synthetic``,
``timescale``, ``commands``/``cli``.  coupling may import micro (it drives it), macro (the card, the 1D
integrator) and the bottom layer ``icebond.common`` (atomic files, typed TOML, plans); neither micro nor
macro imports coupling.  Inside coupling imports go one
way: data <- fit_common <- the law fits and validation <- fit <- report and commands.
"""

# micro chooses numba's cache folder (keyed by the kernel sources, outside the checkout); the 1D kernels
# of macro.uniaxial_kernels that coupling calls share it
import icebond.micro  # noqa: F401

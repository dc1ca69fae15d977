"""Coupling: micro virtual experiments -> homogenised viscoelastic law -> material card.

Layout, by role: ``experiments/`` runs the virtual experiments (micro task farm; ``long_creep`` the
one-hour holds and their comparison, ``temperature_set`` a set over temperatures); ``data`` reads them
(the experiment data model); ``fit/`` fits the card (``fit/__init__`` the orchestration, ``common`` the
``LawFit`` interface, its registry by law name and the shared helpers, one file per law's fit:
``branches``, ``prony_norton``; ``temperature`` the time-temperature fit); ``validation`` holds hold-out,
errors, uncertainty, validity and provenance; ``card_response`` the card on the experiments' two paths (on macro's
one 1D integrator, ``macro.uniaxial``); ``report/`` the fit's figures and tables (``temperature`` the
temperature fit's); ``pipeline/`` the chain as restartable stages (``config`` its TOML, ``report`` its
HTML report); ``synthetic``, ``timescale``, ``commands``/``cli``.  coupling may import micro (it drives
it), macro (the card, the 1D integrator) and the bottom layer ``icebond.common`` (atomic files, typed
TOML, plans); neither micro nor macro imports coupling.  Inside coupling imports go one way:
data <- fit.common <- the law fits and validation <- fit <- report and commands.
"""

# micro chooses numba's cache folder (keyed by the kernel sources, outside the checkout); the 1D kernels
# of macro.uniaxial_kernels that coupling calls share it
import icebond.micro  # noqa: F401

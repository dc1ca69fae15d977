"""The registry of experiment kinds (coupling/kinds.py): the fitted part each kind takes of a curve, and
the report's figure captions found again from the figure names the fit report writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from icebond.coupling.kinds import CREEP, KINDS, RATE, RELAXATION
from icebond.coupling.pipeline.report import _group_caption
from icebond.coupling.report import _group_file


def test_a_rate_test_is_fitted_up_to_its_peak_and_past_it_only_after_a_clear_drop():
    rising = np.linspace(0.0, 5.0, 11)
    assert RATE.fitted_part(rising, 0.1) == (11, False)
    failed = np.concatenate([rising, [4.0, 2.0]])  # 20 % below the peak: a failure
    assert RATE.fitted_part(failed, 0.1) == (11, True)
    noisy = np.concatenate([rising, [4.8]])  # 4 % below: noise, not a failure
    assert RATE.fitted_part(noisy, 0.1) == (11, False)


def test_a_creep_hold_is_fitted_until_the_servo_loses_its_load_and_refused_if_never_held():
    ramp_hold = np.array([0.0, 0.5, 0.95, 1.0, 1.0, 1.0, 0.7, 0.2])  # level 1: lost at the 7th sample
    assert CREEP.fitted_part(ramp_hold, 1.0) == (6, False)
    assert CREEP.fitted_part(ramp_hold[:6], 1.0) == (6, False)
    with pytest.raises(ValueError, match=r"reaches at most 0\.8 = 80\.0% of the creep level 1 Pa"):
        CREEP.fitted_part(np.array([0.0, 0.4, 0.8, 0.6]), 1.0)


def test_a_relaxation_is_fitted_whole():
    assert RELAXATION.fitted_part(np.array([0.0, 3.0, 2.0, 1.5, 1.4]), 0.004) == (5, False)


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_s_fit_figure_gets_its_caption(kind):
    k = KINDS[kind]
    level = {"rate": 3.33333, "creep": 1.30692e6, "relaxation": 0.0204368}[kind]
    # the file names as the fit report writes them, read back by the pipeline report
    plain, confined = (Path(_group_file((kind, c, level))).stem for c in (False, True))
    assert _group_caption(plain).startswith(k.caption(level) + ": micro curves")
    assert _group_caption(confined).startswith(k.caption(level) + " (confined): micro curves")
    assert _group_caption("exp_unknown_1") == "exp_unknown_1"

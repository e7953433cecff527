"""Edges a hostile audit found in the experiments and the meter (issue 21, section 4)."""

from __future__ import annotations

import numpy as np
import pytest

from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, preset
from rig.workflows.linearity import run_periodic_response

#: A step equal to the 1 kHz sample interval: no block mean, so no aliasing
#: floor, and no noise: only round-off is left between the realisations.
COARSE = dict(periods=2, realisations=4, duration_s=4.0, dt=1e-3)


@pytest.mark.parametrize("engine", ["lti", "mujoco"])
def test_the_exact_linear_model_at_round_off_is_not_distorted(engine):
    res = run_periodic_response(preset("plantaris"), Load(ke=647.2), engine=engine, **COARSE)
    assert res.nonlinear_distortion["detected"] is False
    # the scatter that remains is round-off, below the stated floor
    assert np.all(res.bla.total_var <= res.bla.roundoff_var)
    assert np.all(res.bla.roundoff_var > 0)


def test_a_stiffening_muscle_is_still_detected_at_the_coarse_step():
    nl = Nonlinearity.from_paper_units(kp3=0.56)
    res = run_periodic_response(preset("plantaris"), Load(ke=647.2), nonlinearity=nl,
                                **COARSE)
    assert res.nonlinear_distortion["detected"] is True


def test_noise_on_a_force_of_1e_minus_200_newtons_is_not_lost():
    from dataclasses import replace

    from rig.engines import simulate
    from rig.io.noise import add_noise
    from rig.workflows.experiments import response_condition

    rec = simulate([response_condition(preset("plantaris"), Load(ke=647.2), duration_s=2.0,
                                       seed=1)], engine="lti")[0]
    tiny = replace(rec, g_N=rec.g_N * 1e-200)          # its square underflows below 1e-154
    big, small = add_noise(rec, 0.5, 1), add_noise(tiny, 0.5, 1)
    # the same stream and rule at any scale: the std scales with the force
    # (1e-12: the two products' rounding, far below the 50 % asked for)
    assert small.meta["noise_sd_N"] == pytest.approx(1e-200 * big.meta["noise_sd_N"],
                                                     rel=1e-12, abs=0.0)
    assert np.std((small.g_N - tiny.g_N) * 1e200) == pytest.approx(
        np.std(big.g_N - rec.g_N), rel=1e-9)

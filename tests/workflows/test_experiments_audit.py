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


def test_a_periodic_design_too_large_is_refused_from_its_options_before_it_is_built():
    import time

    from rig.errors import ParameterError
    from rig.workflows.prepared import prepare_response

    start = time.perf_counter()
    with pytest.raises(ParameterError, match=r"periods = 10000, realisations = 10000 and "
                                             r"duration_s = 2 s") as err:
        prepare_response(preset("plantaris"), Load(ke=647.2), periods=10000,
                         realisations=10000, duration_s=2.0)
    # the design of 1e8 periods takes a minute to build; the check is arithmetic
    assert time.perf_counter() - start < 0.5
    assert set(err.value.arguments) >= {"periods", "realisations", "duration_s"}


def test_rig_response_names_the_options_as_typed_when_the_design_is_too_large(capsys):
    from rig.cli import main

    code = main(["response", "--periods", "10000", "--realisations", "100",
                 "--duration", "2", "--out", "/nonexistent-never-written"])
    err = capsys.readouterr().err
    assert code == 2
    assert "--periods = 10000, --realisations = 100 and --duration = 2 s" in err


#: Variants whose record does not end at rest (issue 21: exit 2 after the
#: work); 1 s of train at dt 1e-4 keeps each run under a second.
NOT_AT_REST = [({"friction": 1e9}, {"ke": 66, "M": 300}), ({"fv_vmax": 1e-9}, {"ke": 66})]


@pytest.mark.parametrize("variant, load", NOT_AT_REST)
def test_a_variant_whose_record_does_not_end_at_rest_is_a_failed_check(variant, load):
    import rig
    from rig.errors import CheckFailed, ParameterError

    with pytest.raises(CheckFailed, match="after the last stimulus") as err:
        rig.response(preset("plantaris"), Load.from_paper_units(**load), duration_s=1.0,
                     dt=1e-4, max_error=1.0, nonlinearity=Nonlinearity.from_paper_units(**variant))
    assert not isinstance(err.value, ParameterError)      # not "bad input" (exit 2)


def test_rig_response_exits_1_when_a_variant_leaves_the_force_up(tmp_path, capsys):
    from rig.cli import main

    code = main(["response", "--fv-vmax", "1e-9", "--duration", "1", "--dt", "1e-4",
                 "--max-error", "100%", "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "--fv-vmax" in err and "friction can hold" not in err


@pytest.mark.parametrize("option, value", [("--kp3", "100"), ("--ke", "200"), ("--dt", "1e-4"),
                                           ("--muscle", "table1"), ("--seed", "3")])
def test_rig_render_refuses_model_options_that_a_recording_fixes(option, value, tmp_path,
                                                                  capsys):
    from rig.cli import main

    out = tmp_path / "v.gif"
    code = main(["render", "--recording", str(tmp_path / "any.npz"), option, value,
                 "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"{option} = '{value}'" in err[0] and "--recording" in err[0]
    assert not out.exists()

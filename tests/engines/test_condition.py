"""A Condition checks itself once, on construction; bad arguments are refused at the door."""

from __future__ import annotations

import pytest

import rig
from rig.engines import Condition, simulate
from rig.errors import ParameterError
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Load, preset
from rig.model.stimulus import single_stimulus

MUSCLE = preset("plantaris")
LOAD = Load.from_paper_units(ke=66)
STIM = single_stimulus(0.01)


@pytest.mark.parametrize("args, kwargs, error, match", [
    ((None, LOAD, STIM), {}, TypeError, r"muscle=None is not a Muscle"),
    ((MUSCLE, None, STIM), {}, TypeError, r"load=None is not a Load"),
    ((LOAD, MUSCLE, STIM), {}, TypeError, r"muscle and load are swapped"),
    ((MUSCLE, LOAD, [0.0]), {}, TypeError, r"stimulus=\[0.0\] is not a StimulusTrain"),
    ((MUSCLE, LOAD, STIM), {"dt": "2e-5"}, TypeError, r"dt='2e-5' is not a number"),
    ((MUSCLE, LOAD, STIM), {"dt": -1e-5}, ParameterError, r"dt = -1e-05 s is out of range"),
    ((MUSCLE, LOAD, STIM), {"average_steps": 0}, ParameterError,
     r"average_steps = 0 is out of range"),
    ((MUSCLE, LOAD, STIM), {"average_steps": 2.5}, ParameterError,
     r"average_steps = 2.5 is out of range"),
    ((MUSCLE, LOAD, STIM), {"nonlinearity": {"kp3": 1}}, TypeError,
     r"nonlinearity=\{'kp3': 1\} is not a Nonlinearity"),
])
def test_a_bad_condition_is_refused_on_construction(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        Condition(*args, **kwargs)


def test_simulate_refuses_what_is_not_a_condition():
    with pytest.raises(TypeError, match=r"conditions holds 1, not a Condition"):
        simulate([1, 2, 3])
    with pytest.raises(TypeError, match=r"conditions=None is not a Condition"):
        simulate(None)


@pytest.mark.parametrize("engine", ["mujoco", "lti"])
def test_nthread_is_checked_whatever_the_engine(engine):
    # the lti engine runs on one thread, but nthread=0 is still a mistake to name
    with pytest.raises(ParameterError, match=r"nthread=0 is out of range"):
        simulate(Condition(MUSCLE, LOAD, STIM), engine=engine, nthread=0)


def test_the_lti_refusal_of_variants_is_one_message():
    cond = Condition(MUSCLE, Load.from_paper_units(ke=66, M=300), STIM,
                     nonlinearity=Nonlinearity.from_paper_units(act_max=3.0))
    from rig.engines.lti import simulate_lti
    for run in (lambda: simulate(cond, engine="lti"), lambda: simulate_lti([cond])):
        with pytest.raises(ParameterError) as info:
            run()
        assert str(info.value).startswith('act_max with engine="lti": the lti engine is')


def test_paper_units_take_the_command_lines_strings():
    assert Load.from_paper_units(ke="66g/mm", M="0.3kg") == Load.from_paper_units(ke=66, M=300)
    assert Load.from_paper_units(ke="647.2389N/m") == Load.from_paper_units(ke=66)
    assert Load.from_paper_units(ke="inf").is_isometric
    with pytest.raises(ParameterError, match=r"ke=None is not a number"):
        Load.from_paper_units(ke=None)
    with pytest.raises(ParameterError, match=r"ke = '66 furlongs'"):
        Load.from_paper_units(ke="66 furlongs")


def test_twitch_refuses_bad_arguments_by_name():
    with pytest.raises(ParameterError, match=r'engine=\'gpu\' is not known; allowed: engine="mujoco"'):
        rig.twitch(MUSCLE, LOAD, engine="gpu")
    with pytest.raises(ParameterError, match=r"max_error=5 is out of range"):
        rig.twitch(MUSCLE, LOAD, max_error=5)
    with pytest.raises(ParameterError, match=r"dt=0.001: the predicted twitch error is"):
        rig.twitch(MUSCLE, LOAD, dt=1e-3)
    with pytest.raises(ParameterError, match=r"nthread=0 is out of range"):
        rig.twitch(MUSCLE, LOAD, nthread=0)

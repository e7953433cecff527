"""Model files and the model builder (models/, rig.model.builder)."""

import math

import mujoco
import numpy as np
import pytest

from rig.model import builder as rm
from rig.errors import ParameterError
from rig.model.params import Load, preset

MODEL_FILES = sorted(rm.MODELS_DIR.glob("*.xml"))
NAMED = [(mujoco.mjtObj.mjOBJ_BODY, "nbody"), (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
         (mujoco.mjtObj.mjOBJ_TENDON, "ntendon"), (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
         (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor")]


@pytest.mark.parametrize("path", MODEL_FILES, ids=[p.name for p in MODEL_FILES])
def test_model_file_compiles_and_steps_without_warnings(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    d.act[:] = 1.0           # a stimulus, so that everything moves
    for _ in range(2000):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.all(np.isfinite(d.qpos))


def test_physics_file_has_no_unnamed_element():
    m = mujoco.MjModel.from_xml_path(str(rm.MUSCLE_XML))
    for obj, count in NAMED:
        for i in range(getattr(m, count)):
            if obj == mujoco.mjtObj.mjOBJ_BODY and i == 0:
                continue      # the world body
            assert mujoco.mj_id2name(m, obj, i), f"unnamed {obj} #{i}"


def test_parameters_land_in_the_named_elements():
    mu = preset("plantaris")
    ld = Load.from_paper_units(ke=66.0, M=300.0, D=1.0)
    r = rm.build(mu, ld, dt=2e-5)
    m = r.model

    def tendon(name):
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, name)

    assert m.tendon_stiffness[tendon("ki_series")] == mu.ki
    assert m.tendon_stiffness[tendon("kp_parallel")] == mu.kp
    assert m.tendon_damping[tendon("B_dashpot")] == mu.B
    assert m.tendon_stiffness[tendon("ke_external")] == ld.ke
    assert m.tendon_damping[tendon("D_external")] == ld.D
    assert m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "load")] == 0.3
    assert m.actuator_gainprm[0, 0] == mu.C
    assert m.actuator_dynprm[0, 0] == pytest.approx(1 / mu.beta, rel=1e-15)  # round-off
    assert m.opt.timestep == 2e-5


def test_node_mass_rule():
    mu = preset("plantaris")
    dt = 2e-5
    nm = rm.node_masses(mu, Load.from_paper_units(ke=66.0), dt)
    # Own natural frequency of each node equals 1/dt (omega*dt = 1).
    assert math.sqrt((mu.ki + mu.kp) / nm.m1) * dt == pytest.approx(1.0, rel=1e-12)
    ke = Load.from_paper_units(ke=66.0).ke
    assert math.sqrt((mu.ki + ke) / nm.m2) * dt == pytest.approx(1.0, rel=1e-12)
    # A real load mass heavier than the node mass is used as it is.
    assert rm.node_masses(mu, Load.from_paper_units(ke=66.0, M=40.0), dt).m2 == 0.04


def test_isometric_clamps_the_load():
    r = rm.build(preset("plantaris"), Load.isometric())
    m = r.model
    assert m.nq == 1 and r.sensor_slice("length_x") is None
    ki = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "ki_series")
    d = mujoco.MjData(m)
    d.qpos[0] = 1e-3
    mujoco.mj_forward(m, d)
    assert d.ten_length[ki] == pytest.approx(-1e-3, rel=1e-15)   # x2 = -x1 exactly


def test_impulse_control_adds_exactly_one():
    r = rm.build(preset("plantaris"), Load.from_paper_units(ke=66.0))
    d = mujoco.MjData(r.model)
    d.ctrl[0] = r.impulse_control
    mujoco.mj_step(r.model, d)
    assert d.act[0] == pytest.approx(1.0, rel=1e-12)   # round-off of u*(1 - exp(-beta dt))
    d.ctrl[0] = 0.0
    mujoco.mj_step(r.model, d)
    assert d.act[0] == pytest.approx(math.exp(-r.muscle.beta * r.dt), rel=1e-12)


@pytest.mark.parametrize("dt,match", [(0.0, "dt = 0 s"), (0.01, "dt = 0.01 s"),
                                      (math.nan, "dt = nan s")])
def test_bad_dt(dt, match):
    with pytest.raises(ParameterError, match=match):
        rm.build(preset("plantaris"), Load.isometric(), dt=dt)


def test_bad_integrator():
    with pytest.raises(ParameterError, match="integrator = 'RK4'"):
        rm.build(preset("plantaris"), Load.isometric(), integrator="RK4")

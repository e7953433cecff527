"""The mjx engine (MuJoCo XLA) against MuJoCo's C engine.

Needs the extra ``[mjx]`` (mujoco-mjx and JAX): ``pip install -e '.[mjx]'``.
The reference is the C engine (rig.engines.mujoco.simulate with engine "mujoco"),
an independent implementation of the same update: MJX re-implements
MuJoCo's step in JAX, so the two agree to round-off or not at all. Every
comparison is max|difference| over the record divided by the peak of the C
engine's signal.
"""

import numpy as np
import pytest

from rig.theory import closed_form as cf
from rig.model import builder as rm
from rig.engines import mjx as mjx_engine
from rig.errors import DivergenceError, ParameterError
from rig.model.params import Load, Muscle, preset
from rig.engines import Condition, simulate
from rig.model.stimulus import poisson_train, single_stimulus

PLANTARIS = preset("plantaris")
TABLE1 = preset("table1")
STIFF_FAST = Muscle.from_paper_units(ki=500.0, kp=200.0, B=9.0, C=1000.0, beta=40.0)
L = Load.from_paper_units
#: One record length for every twitch, so that all elastic conditions share one
#: compiled program (and the isometric ones another).
TWITCH_S = 0.25
#: MJX and C do the same float64 arithmetic in another order (a Cholesky solve
#: instead of MuJoCo's LDL, other sums): round-off, measured <= 2e-14 of the
#: peak on these records, here with a margin of 50; a modelling difference
#: (a wrong step convention, a stage's value logged) is >= 1e-6.
ROUND_OFF = 1e-12
SIGNALS = ("g_N", "f_N", "x_m", "x1_m", "active_N")

TWITCHES = {
    "isometric": (PLANTARIS, Load.isometric()),
    "elastic ke=66": (PLANTARIS, L(ke=66.0)),
    "inertial ke=66 M=300g": (PLANTARIS, L(ke=66.0, M=300.0)),
    "damped ke=66 M=300g D=1": (PLANTARIS, L(ke=66.0, M=300.0, D=1.0)),
    "light ke=1000 M=1g": (PLANTARIS, L(ke=1000.0, M=1.0)),
    "table1 ke=20 M=1500g": (TABLE1, L(ke=20.0, M=1500.0)),
    "stiff fast ke=3000 M=20g": (STIFF_FAST, L(ke=3000.0, M=20.0)),
    "stiff fast isometric": (STIFF_FAST, Load.isometric()),
}

#: Trains of the twitch length, so that they join the twitches' compiled program.
TRAINS = {
    "train plantaris ke=66 M=300g": (PLANTARIS, L(ke=66.0, M=300.0), 1),
    "train stiff fast ke=220": (STIFF_FAST, L(ke=220.0), 2),
}


def rel_errors(ref, rec) -> dict:
    out = {}
    for key in SIGNALS:
        a, b = getattr(ref, key), getattr(rec, key)
        peak = np.max(np.abs(a))
        out[key] = 0.0 if peak == 0 else float(np.max(np.abs(a - b)) / peak)
    return out


@pytest.fixture(scope="module")
def twitches():
    conds = [Condition(m, load, single_stimulus(TWITCH_S), name=name)
             for name, (m, load) in TWITCHES.items()]
    conds += [Condition(m, load, poisson_train(40.0, TWITCH_S, seed=seed), name=name)
              for name, (m, load, seed) in TRAINS.items()]
    # chunks of 4096 steps: several jitted calls per record, the last one padded
    recs = mjx_engine.simulate_mjx(conds, chunk_steps=4096)
    return dict(zip([c.name for c in conds], zip(simulate(conds), recs)))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(TWITCHES))
def test_twitch_equals_c_engine_to_round_off(twitches, name):
    ref, rec = twitches[name]
    assert rec.g_N.shape == ref.g_N.shape
    np.testing.assert_array_equal(rec.time_s, ref.time_s)
    np.testing.assert_array_equal(rec.stimulus_counts, ref.stimulus_counts)
    errs = rel_errors(ref, rec)
    assert max(errs.values()) <= ROUND_OFF, errs


@pytest.mark.slow
@pytest.mark.parametrize("name", ["elastic ke=66", "stiff fast isometric"])
def test_twitch_is_the_papers_twitch(twitches, name):
    # Guards the comparison above (not two equal wrong answers): the peak is
    # Eq. (7)'s within the integration and node-mass error at dt = 2e-5 s (<= 0.5 %).
    _, rec = twitches[name]
    muscle, load = TWITCHES[name]
    t = np.arange(0.0, TWITCH_S, 1e-5)
    peak = np.max(np.abs(cf.twitch(muscle, load, t, "g")))
    assert np.max(np.abs(rec.g_N)) == pytest.approx(peak, rel=5e-3)


@pytest.mark.slow
def test_meta_matches_the_c_engine_except_the_engine(twitches):
    ref, rec = twitches["inertial ke=66 M=300g"]
    assert rec.meta["engine"] == "mjx" and ref.meta["engine"] == "mujoco"
    assert set(rec.meta) == set(ref.meta)
    assert {k: v for k, v in rec.meta.items() if k != "engine"} == \
        {k: v for k, v in ref.meta.items() if k != "engine"}
    assert rec.muscle == ref.muscle and rec.load == ref.load


@pytest.mark.slow
@pytest.mark.parametrize("name", list(TRAINS))
def test_train_equals_c_engine_to_round_off(twitches, name):
    """Poisson trains: many stimuli, the response to each on top of the others."""
    ref, rec = twitches[name]
    np.testing.assert_array_equal(rec.stimulus_counts, ref.stimulus_counts)
    assert ref.stimulus_counts.sum() >= 5
    errs = rel_errors(ref, rec)
    assert max(errs.values()) <= ROUND_OFF, errs


@pytest.mark.slow
def test_rk4_with_block_averaging_equals_c_engine_to_round_off():
    """RK4 (explicit tendon damping, heavier nodes) on a train logged as means of 10 steps."""
    cond = Condition(STIFF_FAST, L(ke=220.0, M=20.0), poisson_train(60.0, 0.2, seed=4),
                     integrator="rk4", average_steps=10, name="rk4 train")
    ref, rec = simulate([cond])[0], simulate([cond], engine="mjx")[0]
    assert rec.meta["engine"] == "mjx" and rec.g_N.size == round(0.2 / 2e-5 / 10)
    np.testing.assert_array_equal(rec.stimulus_counts, ref.stimulus_counts)
    assert ref.stimulus_counts.sum() >= 5
    errs = rel_errors(ref, rec)
    assert max(errs.values()) <= ROUND_OFF, errs


@pytest.mark.slow
def test_divergence_is_reported(monkeypatch):
    # omega*dt = 10 > 2: the explicit spring of a too-light node is unstable.
    # The elastic twitches of the fixture, so that its compiled program is reused.
    monkeypatch.setattr(rm, "NODE_OMEGA_DT", 10.0)
    conds = [Condition(m, load, single_stimulus(TWITCH_S), name=name)
             for name, (m, load) in TWITCHES.items() if not load.is_isometric]
    conds += [Condition(m, load, poisson_train(40.0, TWITCH_S, seed=seed), name=name)
              for name, (m, load, seed) in TRAINS.items()]
    with pytest.raises(DivergenceError, match=r"condition .*: the simulation diverged .*"
                                              r"\(mjx engine\)"):
        mjx_engine.simulate_mjx(conds, chunk_steps=4096)


def test_integrator_mjx_lacks_is_refused():
    cond = Condition(PLANTARIS, L(ke=66.0), single_stimulus(0.01), integrator="implicit")
    with pytest.raises(ParameterError, match="integrator = 'implicit' is not supported by the "
                                             "mjx engine; allowed: implicitfast"):
        mjx_engine.simulate_mjx([cond])


def test_missing_extra_names_the_install_command(monkeypatch):
    import sys
    monkeypatch.setattr(mjx_engine, "_JAX", None)
    monkeypatch.setitem(sys.modules, "jax", None)      # import jax -> ImportError
    with pytest.raises(ParameterError, match=r"pip install 'virtual-muscle-rig\[mjx\]'"):
        mjx_engine.simulate_mjx([Condition(PLANTARIS, L(ke=66.0), single_stimulus(0.01))])


def test_bad_average_steps_is_refused():
    # the Condition's own refusal (checked once, on construction), before any engine
    with pytest.raises(ParameterError, match="average_steps = 0 is out of range"):
        mjx_engine.simulate_mjx([Condition(PLANTARIS, L(ke=66.0), single_stimulus(0.01),
                                           average_steps=0)])


@pytest.mark.slow
def test_json_on_stdout_stays_clean_with_the_mjx_engine(tmp_path):
    # mujoco.mjx prints import warnings on stdout; the rig's JSON must stay parseable
    import json
    import subprocess
    import sys
    # the isometric twitch peaks at 28 ms: 30 ms is the shortest record twitch takes
    r = subprocess.run([sys.executable, "-m", "rig.cli", "twitch", "--engine", "mjx",
                        "--ke", "inf", "--duration", "0.03", "--json", "--quiet"],
                       capture_output=True,
                       text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["provenance"]["engine"] == "mjx"

"""The engine against the closed form, a plain Python loop and itself.

Golden values come from the paper's algebra (rig.theory.closed_form, itself tested
against hand-derived cases in test_closed_form.py) or from an independent
slow reference (a Python mj_step loop), never from the rig's own output.
"""

import math

import mujoco
import numpy as np
import pytest

from rig.model import compat

from rig.theory import closed_form as cf
from rig.model import builder as rm
from rig.errors import DivergenceError
from rig.workflows.experiments import run_twitches, twitch_condition
from rig.model.params import Load, preset
from rig.engines import Condition, simulate, simulate_one
from rig.model.stimulus import poisson_train, regular_train, single_stimulus
from rig.workflows.verify import (
    GAIN_TOLERANCE,
    PHASE_TOLERANCE_DEG,
    TWITCH_TOLERANCE,
    run_verify,
    verify_loads,
)

MUSCLE = preset("plantaris")
L = Load.from_paper_units


@pytest.fixture(scope="module")
def report():
    """The verification matrix at its default settings (the `rig verify` run)."""
    return run_verify()


@pytest.mark.slow
def test_verify_matrix_passes_at_default_settings(report):
    assert report.passed, report.table()


@pytest.mark.slow
def test_verify_json_contract(report, monkeypatch, capsys):
    """``rig verify --json`` at its defaults: the library's run with the defaults, printed.

    The command's call is answered with this module's default run (not simulated again):
    the command must ask for exactly that run and print its JSON with exit 0.
    """
    import json

    import rig.workflows.verify as wv
    from rig.cli import main
    calls = []

    def same_run(muscle, **kw):
        calls.append((muscle, kw))
        return report
    monkeypatch.setattr(wv, "run_verify", same_run)
    assert main(["verify", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    (muscle, kw), = calls
    assert muscle == MUSCLE and kw["seed"] == 0 and kw["dt"] == 2e-5
    assert kw["duration_s"] == 64.0 and kw["rate_hz"] == 20.0     # rig.workflows.trains'
    assert out["passed"] is True and len(out["cases"]) == 9
    for c in out["cases"]:
        assert {"name", "max_rel_error_twitch", "max_gain_rel_error", "max_phase_error_deg",
                "passed"} <= c.keys()


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, _ in verify_loads()])
def test_each_case_within_tolerance(report, name):
    case = next(c for c in report.cases if c.name == name).to_dict()
    # twitch: first-order integration (~0.13-0.26 % at dt = 2e-5 s) plus node-mass ringing
    assert case["max_rel_error_twitch"] <= TWITCH_TOLERANCE
    # frequency response: first-order step lag and band averaging, 0.5-50 Hz, coherence > 0.99
    assert case["n_frequencies_compared"] >= 300
    assert case["max_gain_rel_error"] <= GAIN_TOLERANCE
    assert case["max_phase_error_deg"] <= PHASE_TOLERANCE_DEG


@pytest.mark.slow
def test_elastic_fit_recovers_alpha_and_beta(report):
    for case in report.cases:
        load = case.response.recording.load
        if not (load.is_elastic or load.is_isometric):
            assert case.response.fit is None        # Eq. (8) does not describe a mass
            continue
        fit = case.response.fit
        # the estimate is within 0.1 % of Eq. (7) over the band: a 0.5 % fit tolerance
        assert fit.alpha_per_s == pytest.approx(cf.alpha(MUSCLE, load), rel=5e-3)
        assert fit.beta_per_s == pytest.approx(MUSCLE.beta, rel=5e-3)
        assert fit.G0 == pytest.approx(cf.G0(MUSCLE, load), rel=5e-3)


@pytest.mark.slow
@pytest.mark.parametrize("load", [L(ke=66.0), L(ke=66.0, M=300.0), Load.isometric(),
                                  L(ke=1000.0)], ids=["elastic", "mass", "isometric", "stiff"])
def test_twitch_converges_at_first_order(load):
    """Semi-implicit Euler is first order; the node masses (m ~ dt^2) keep it so."""
    dts = [8e-5, 4e-5, 2e-5, 1e-5]
    errs = []
    for dt in dts:
        res = run_twitches(MUSCLE, [load], dt=dt, duration_s=0.5)[0]
        errs.append(res.max_rel_error)
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    # first order: slope 1 in log-log; 0.85-1.15 allows the higher-order terms at 8e-5 s
    assert 0.85 <= order <= 1.15, (dts, errs, order)


def test_rollout_matches_a_plain_python_loop():
    """Independent slow reference: mj_step in Python with the same ctrl sequence."""
    train = regular_train(40.0, 0.2)
    load = L(ke=66.0, M=40.0)
    rec = simulate_one(Condition(MUSCLE, load, train, dt=2e-5))
    rig = rm.build(MUSCLE, load, dt=2e-5)
    m, d = rig.model, mujoco.MjData(rig.model)
    counts = train.counts(2e-5)
    d.act[0] = counts[0]
    x = np.empty(counts.size)
    jx = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "x")]
    for n in range(counts.size):
        x[n] = d.qpos[jx]                         # the state at t_n, before step n
        d.ctrl[0] = counts[n + 1] * rig.impulse_control if n + 1 < counts.size else 0.0
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(rec.x_m, x, rtol=0, atol=1e-15)   # same arithmetic, round-off


def test_signals_are_time_aligned_with_the_stimuli():
    dt = 2e-5
    train = regular_train(25.0, 0.2, start_s=0.01)
    rec = simulate_one(Condition(MUSCLE, L(ke=66.0), train, dt=dt))
    t = rec.time_s
    expected = np.zeros_like(t)
    for ti in rec.stimulus_times_s:
        expected += np.where(t >= ti - 1e-12, MUSCLE.C * np.exp(-MUSCLE.beta * (t - ti)), 0.0)
    # active state at t_k holds every stimulus at t_i <= t_k, exactly (round-off)
    np.testing.assert_allclose(rec.active_N, expected, rtol=1e-9, atol=1e-12)
    k0 = int(round(0.01 / dt))
    # the contractile node moves in the step after the stimulus (x follows via ki)
    assert rec.x1_m[k0] == 0.0 and rec.x1_m[k0 + 1] != 0.0
    assert rec.active_N[k0 - 1] == 0.0 and rec.active_N[k0] == pytest.approx(MUSCLE.C)


def test_recorded_forces_follow_eqs_6_and_20():
    rec = simulate_one(twitch_condition(MUSCLE, L(ke=66.0, M=300.0), duration_s=0.3))
    np.testing.assert_array_equal(rec.g_N, -rec.load.ke * rec.x_m)                # Eq. (6)
    np.testing.assert_array_equal(rec.f_N, MUSCLE.ki * (rec.x_m - rec.x1_m))      # Eq. (20)
    # Eq. (21) twitch of the muscle's own force; first-order integration, 0.5 % of peak
    f_cf = cf.twitch(MUSCLE, rec.load, rec.time_s, "f")
    assert np.max(np.abs(rec.f_N - f_cf)) <= 5e-3 * np.max(np.abs(f_cf))


@pytest.mark.slow
def test_same_seed_same_recording_and_threads_do_not_matter():
    conds = [Condition(MUSCLE, L(ke=66.0), poisson_train(20.0, 2.0, seed=s), name=str(s))
             for s in (1, 1, 2)]
    a = simulate(conds, nthread=2)
    b = simulate(conds[:1], nthread=1)
    for key in ("g_N", "f_N", "x_m", "x1_m", "active_N"):
        np.testing.assert_array_equal(getattr(a[0], key), getattr(a[1], key))
        np.testing.assert_array_equal(getattr(a[0], key), getattr(b[0], key))
    assert not np.array_equal(a[0].g_N, a[2].g_N)


def test_divergence_is_reported_not_returned(monkeypatch):
    # omega*dt = 10 > 2: the explicit spring of a too-light node is unstable.
    monkeypatch.setattr(rm, "NODE_OMEGA_DT", 10.0)
    with pytest.raises(DivergenceError, match="MuJoCo flagged a bad (acceleration|velocity|position)|diverged at t ="):
        simulate_one(Condition(MUSCLE, L(ke=66.0), single_stimulus(0.2), name="unstable"))


def test_massless_idealisation_error_is_measured():
    """The node-mass network (rig.theory.closed_form.network_tf) differs from Eq. (7) by O(dt)."""
    load = L(ke=66.0)
    t = np.arange(0, 0.3, 1e-5)
    errs = []
    for dt in (4e-5, 2e-5):
        nm = rm.node_masses(MUSCLE, load, dt)
        g_net = cf.twitch(MUSCLE, load, t, "g", node_masses=(nm.m1, nm.m2))
        g = cf.twitch(MUSCLE, load, t, "g")
        errs.append(np.max(np.abs(g_net - g)) / np.max(np.abs(g)))
    # ringing amplitude ~ (velocity jump) * dt: halves with dt (0.2 allows the decay term)
    assert errs[1] == pytest.approx(errs[0] / 2, rel=0.2)
    assert errs[1] < TWITCH_TOLERANCE


def test_massless_limit_of_network_is_the_paper():
    load = L(ke=66.0, M=300.0, D=1.0)
    s = 2j * math.pi * np.array([0.5, 5.0, 50.0])
    num, den = cf.network_tf(MUSCLE, load, 0.0, load.M, "g")
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), cf.G(MUSCLE, load, s),
                               rtol=1e-12)   # same polynomial algebra: round-off


@pytest.mark.slow
def test_verify_fails_when_the_engine_is_wrong(monkeypatch):
    """The check can fail: a 3 % error in the simulated series spring is caught."""
    original = rm.build_spec

    def skewed(muscle, load, dt=rm.DEFAULT_DT, integrator="implicitfast"):
        spec = original(muscle, load, dt, integrator)
        t = spec.tendon("ki_series")
        compat.set_tendon_stiffness(t, compat.tendon_stiffness(t) * 1.03)
        return spec

    monkeypatch.setattr(rm, "build_spec", skewed)
    # lever=False: the lever cases build their own model (not build_spec), so the skew
    # cannot reach them; leaving them out keeps the check and its failure the load case's
    rep = run_verify(duration_s=8.0, loads=[("elastic ke=220", L(ke=220.0))], lever=False)
    assert not rep.passed and rep.lever_cases == []
    assert rep.cases[0].to_dict()["max_gain_rel_error"] > GAIN_TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["implicitfast", "implicit"])
def test_both_supported_integrators_meet_the_twitch_tolerance(integrator):
    res = run_twitches(MUSCLE, [L(ke=220.0), L(ke=66.0, M=40.0)], integrator=integrator,
                       duration_s=0.4)
    # first-order integration at dt = 2e-5 s (same tolerance as rig verify)
    assert all(r.max_rel_error <= TWITCH_TOLERANCE for r in res)

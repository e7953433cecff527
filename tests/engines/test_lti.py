"""The lti engine against the MuJoCo engine, the paper's closed form and itself.

Golden values come from the MuJoCo engine (rig.engines.mujoco.simulate, the thing
the lti engine claims to reproduce), from the paper's algebra (rig.theory.closed_form)
or from plain numpy arithmetic (matrix powers, block means), never from the
lti engine's own output.
"""

import math
import time
import tracemalloc

import numpy as np
import pytest

from rig.theory import closed_form as cf
from rig.engines.lti import modal as lti_modal
from rig.model import builder as rm
from rig.errors import DivergenceError, ParameterError
from rig.engines.lti.rollout import simulate_lti, step_matrices, lti_form, stimulus_increment
from rig.model.params import Load, Muscle, preset
from rig.engines import Condition, simulate
from rig.model.stimulus import StimulusTrain, poisson_train, single_stimulus
from rig.workflows.verify import TWITCH_TOLERANCE

L = Load.from_paper_units
PLANTARIS = preset("plantaris")
TABLE1 = preset("table1")
STIFF = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)   # stiff and fast
SIGNALS = ("g_N", "f_N", "x_m", "x1_m", "active_N")
#: The issue's round-off criterion: engine vs exact map within 1e-10 of the peak.
ROUND_OFF = 1e-10
#: Tighter: the numerical form keeps the digits. Measured <= 5e-14 (MuJoCo 4.0.1) at
#: dt 1e-3..1e-5 s (MuJoCo itself is ~5e-15 from the exact map); a first version that
#: diagonalised Phi and stored its poles as doubles near 1 reached 6e-12 at 1e-5 s, so
#: this catches a form that loses digits near z = 1.
KEEPS_DIGITS = 1e-12

CASES = [
    ("plantaris isometric", PLANTARIS, Load.isometric()),
    ("plantaris elastic ke=66", PLANTARIS, L(ke=66.0)),
    ("plantaris stiff spring ke=1000", PLANTARIS, L(ke=1000.0)),
    ("plantaris inertial 300 g", PLANTARIS, L(ke=66.0, M=300.0)),
    ("plantaris light 1 g", PLANTARIS, L(ke=66.0, M=1.0)),
    ("plantaris damped D=1", PLANTARIS, L(ke=66.0, D=1.0)),
    ("table1 heavy 1500 g", TABLE1, L(ke=66.0, M=1500.0)),
    ("stiff fast ke=3000 20 g", STIFF, L(ke=3000.0, M=20.0)),
    ("stiff fast isometric", STIFF, Load.isometric()),
]


def worst_rel(a, b) -> float:
    """Worst |difference| over all signals, each relative to its own peak in `a`."""
    out = 0.0
    for key in SIGNALS:
        x, y = getattr(a, key), getattr(b, key)
        assert x.shape == y.shape
        peak = np.max(np.abs(x))
        if peak > 0:
            out = max(out, float(np.max(np.abs(x - y)) / peak))
        else:
            assert np.all(y == 0)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("dt", [1e-3, 1e-4, 2e-5, 1e-5])
def test_lti_equals_mujoco_at_round_off(dt):
    """Twitches and short trains, every integrator lti offers, log every step and every 7th."""
    conds = []
    for name, mu, ld in CASES:
        for integ in ("implicitfast", "implicit", "euler", "rk4"):
            # 0.1 s spans the slow modes' 1/|z - 1| ~ 0.08 s, where pole errors would peak
            conds.append(Condition(mu, ld, single_stimulus(0.1), dt=dt, integrator=integ,
                                   name=name))
        conds.append(Condition(mu, ld, poisson_train(40.0, 0.2, seed=7), dt=dt, name=name,
                               average_steps=7))
    ref = simulate(conds, nthread=2)
    got = simulate_lti(conds)
    for c, a, b in zip(conds, ref, got):
        err = worst_rel(a, b)
        assert err <= ROUND_OFF, (c.name, c.integrator, err)   # the criterion
        assert err <= KEEPS_DIGITS, (c.name, c.integrator, err)  # see KEEPS_DIGITS
        np.testing.assert_array_equal(a.time_s, b.time_s)
        np.testing.assert_array_equal(a.stimulus_counts, b.stimulus_counts)
        np.testing.assert_array_equal(a.stimulus_times_s, b.stimulus_times_s)


@pytest.mark.slow
@pytest.mark.parametrize("mu, ld, dt, seconds", [
    (PLANTARIS, L(ke=66.0), 2e-5, 4.0),
    (STIFF, L(ke=3000.0, M=20.0), 2e-4, 64.0),
    (TABLE1, L(ke=66.0, M=1500.0), 2e-4, 64.0),
], ids=["plantaris 4 s dt 2e-5", "stiff fast 64 s", "table1 1500 g 64 s"])
def test_long_poisson_train_equals_mujoco(mu, ld, dt, seconds):
    """Poisson trains at 20/s, average_steps = 50, as the frequency responses use them."""
    c = Condition(mu, ld, poisson_train(20.0, seconds, seed=3), dt=dt, average_steps=50)
    err = worst_rel(simulate([c], nthread=1)[0], simulate_lti([c])[0])
    assert err <= KEEPS_DIGITS, err   # round-off (see KEEPS_DIGITS); the issue asks 1e-10


@pytest.mark.parametrize("ld", [Load.isometric(), L(ke=66.0)], ids=["isometric", "elastic"])
def test_repeated_pole_alpha_equals_beta(ld):
    """beta chosen so the activation pole falls on the slow mechanical pole (defective)."""
    dt = 2e-5
    E = step_matrices(PLANTARIS, ld, dt)[0]
    mech = np.linalg.eigvals(E[:-1, :-1])                 # the mechanics alone (no a)
    slow = mech[np.argmin(np.abs(mech))].real
    mu = PLANTARIS.replace(beta=-math.log1p(slow) / dt)
    form = lti_form(mu, ld, dt)
    assert 2 in form.block_sizes                          # kept together, not diagonalised
    c = Condition(mu, ld, poisson_train(20.0, 0.5, seed=2), dt=dt)
    assert worst_rel(simulate([c])[0], simulate_lti([c])[0]) <= KEEPS_DIGITS  # round-off


@pytest.mark.parametrize("mu, ld", [
    (PLANTARIS, L(ke=66.0)), (STIFF, Load.isometric()), (TABLE1, L(ke=66.0, M=1500.0)),
    (PLANTARIS, L(ke=66.0, D=1.0))], ids=["elastic", "stiff isometric", "heavy", "damped"])
def test_lti_twitch_converges_to_the_paper_at_first_order(mu, ld):
    """Eq. (7) against the map at dt 2e-5 and 1e-5 s: the error is first order in dt."""
    errs = []
    for dt in (2e-5, 1e-5):
        rec = simulate_lti([Condition(mu, ld, single_stimulus(0.5), dt=dt)])[0]
        g = cf.twitch(mu, ld, rec.time_s, "g")
        errs.append(np.max(np.abs(rec.g_N - g)) / np.max(np.abs(g)))
    # first-order integration plus node-mass ringing: within rig verify's twitch tolerance
    assert errs[0] <= TWITCH_TOLERANCE
    # first order: halving dt halves the error (measured 0.4996-0.5003; 0.05 for 2nd-order terms)
    assert errs[1] / errs[0] == pytest.approx(0.5, abs=0.05)


def test_long_train_mean_force_is_rate_times_static_gain():
    """A 600 s record: its mean transducer force is rate * G(0) (Eq. 7 at s = 0)."""
    ld = L(ke=66.0)
    train = poisson_train(20.0, 600.0, seed=5)
    rec = simulate_lti([Condition(PLANTARIS, ld, train, dt=1e-4, average_steps=100)])[0]
    rate = train.times_s.size / train.duration_s
    g0 = float(np.real(cf.G(PLANTARIS, ld, 0.0)))         # N*s per impulse
    # edges (start-up, unfinished last twitches) ~ (1/alpha)/600 s, plus beta*dt/2: 1e-3
    assert np.mean(rec.g_N) == pytest.approx(rate * g0, rel=1e-3)


def test_long_record_memory_is_bounded():
    """600 s at dt 1e-4 s (6 M steps): memory is set by the chunk, not the record."""
    c = Condition(PLANTARIS, L(ke=66.0), poisson_train(20.0, 600.0, seed=1), dt=1e-4,
                  average_steps=100)
    tracemalloc.start()
    t0 = time.perf_counter()
    rec = simulate_lti([c])[0]
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert rec.g_N.size == 60_000
    # a per-step state history would take 6e6 * 5 * 16 B = 480 MB; the chunks ~10 MB
    assert peak < 40e6, peak
    assert wall < 10.0, wall     # ~0.1 s unloaded; generous for a shared 2-core machine


@pytest.mark.parametrize("avg", [1, 7, 50, 64, 100])
def test_chunk_size_does_not_change_a_bit(avg):
    times = np.array([0.0, 0.0, 0.013, 0.013, 0.25, 0.2501, 0.77])   # repeats on one step
    train = StimulusTrain(times_s=np.concatenate([times, poisson_train(30.0, 1.0, 4).times_s]),
                          duration_s=1.0)
    c = Condition(STIFF, L(ke=3000.0, M=20.0), train, dt=1e-4, average_steps=avg)
    ref = simulate_lti([c])[0]
    for chunk in (1, 5, 777):
        rec = simulate_lti([c], chunk_blocks=chunk)[0]
        for key in SIGNALS:
            np.testing.assert_array_equal(getattr(rec, key), getattr(ref, key))


@pytest.mark.parametrize("avg", [7, 50, 64, 100, 1000])
def test_block_means_are_the_means_of_the_steps(avg):
    """Averaged log = mean of the per-step log over full blocks (a partial last block is dropped)."""
    dt = 2e-5
    train = poisson_train(20.0, 0.9, seed=9)              # 45000 steps: not a multiple of most
    fine = simulate_lti([Condition(PLANTARIS, L(ke=66.0, M=300.0), train, dt=dt)])[0]
    rec = simulate_lti([Condition(PLANTARIS, L(ke=66.0, M=300.0), train, dt=dt,
                                  average_steps=avg)])[0]
    m = fine.time_s.size // avg
    assert rec.time_s.size == m
    for key in SIGNALS:
        x = getattr(fine, key)
        want = x[:m * avg].reshape(m, avg).mean(axis=1)
        # two evaluation paths (stride tables vs per-step states): round-off of ~avg sums
        np.testing.assert_allclose(getattr(rec, key), want, rtol=0,
                                   atol=1e-13 * np.max(np.abs(x)))
    np.testing.assert_array_equal(rec.stimulus_counts,
                                  fine.stimulus_counts[:m * avg].reshape(m, avg).sum(axis=1))


def test_same_inputs_same_outputs_whatever_else_is_run():
    conds = [Condition(PLANTARIS, L(ke=66.0), poisson_train(20.0, 2.0, seed=s), name=str(s),
                       average_steps=50) for s in (1, 2)]
    a = simulate_lti(conds)
    b = simulate_lti(conds[::-1])[::-1]
    c = simulate_lti(conds[:1])
    for key in SIGNALS:
        np.testing.assert_array_equal(getattr(a[0], key), getattr(b[0], key))
        np.testing.assert_array_equal(getattr(a[0], key), getattr(c[0], key))
        np.testing.assert_array_equal(getattr(a[1], key), getattr(b[1], key))
    assert not np.array_equal(a[0].g_N, a[1].g_N)


def test_recording_is_that_of_the_mujoco_engine():
    for ld in (Load.isometric(), L(ke=66.0, M=300.0)):
        c = Condition(PLANTARIS, ld, poisson_train(20.0, 0.2, seed=1), name="x",
                      average_steps=10)
        a, b = simulate([c])[0], simulate_lti([c])[0]
        assert b.meta["engine"] == "lti" and a.meta["engine"] == "mujoco"
        assert {k: v for k, v in b.meta.items() if k != "engine"} == \
            {k: v for k, v in a.meta.items() if k != "engine"}
        assert b.stimulus_counts.dtype == a.stimulus_counts.dtype
        np.testing.assert_array_equal(b.g_N, b.f_N if ld.is_isometric else -ld.ke * b.x_m)
        np.testing.assert_array_equal(b.f_N, PLANTARIS.ki * (b.x_m - b.x1_m))   # Eq. (20)
        assert np.all(b.x_m == 0) == ld.is_isometric      # the clamped load does not move


def test_stimulus_increment_is_one_to_within_eps_over_beta_dt():
    for dt in (1e-3, 2e-5, 1e-5):
        w = stimulus_increment(PLANTARIS, dt)
        # (1 - fl(e)) against -expm1: fl(e) carries eps/2 absolute, i.e. eps/(2 beta dt)
        assert abs(w - 1.0) <= np.finfo(float).eps / (PLANTARIS.beta * dt)


def test_progress_counts_steps_to_the_total():
    calls = []
    conds = [Condition(PLANTARIS, L(ke=66.0), single_stimulus(0.3), average_steps=7)] * 2
    simulate_lti(conds, progress=lambda d, t: calls.append((d, t)), chunk_blocks=100)
    total = 2 * 15000
    assert all(t == total for _, t in calls)
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == total and len(done) > 4


@pytest.mark.parametrize("kwargs, match", [
    ({"integrator": "discrete"}, "integrator = 'discrete' is not supported by the lti engine"),
    ({"average_steps": 0}, "average_steps = 0 is out of range"),
    ({"dt": 2e-3}, "dt = 0.002 s is out of range"),
])
def test_bad_conditions_are_refused(kwargs, match):
    # a bad average_steps is the Condition's own refusal (checked once, on construction)
    with pytest.raises(ParameterError, match=match):
        simulate_lti([Condition(PLANTARIS, L(ke=66.0), single_stimulus(0.1), **kwargs)])


def test_divergence_is_reported_not_returned(monkeypatch):
    # omega*dt = 10 > 2: the explicit spring of a too-light node is unstable (as test_engine)
    monkeypatch.setattr(rm, "NODE_OMEGA_DT", 10.0)
    c = Condition(PLANTARIS, L(ke=66.0), single_stimulus(0.2), name="unstable")
    assert lti_form(PLANTARIS, L(ke=66.0), c.dt).spectral_radius > 1.0
    with pytest.raises(DivergenceError, match=r"unstable: the simulation diverged .*\(lti engine\)"):
        simulate_lti([c])


@pytest.mark.parametrize("C_g, dt", [(1e7, 2e-5), (300.0, 1e-7)])
def test_refused_where_mujoco_flags_a_bad_acceleration(C_g, dt):
    """C*a/m1 beyond MuJoCo's 1e10: both engines refuse (issue 7's huge-C and tiny-dt cases)."""
    c = Condition(PLANTARIS.replace(C=C_g * 9.80665e-3), L(ke=66.0), single_stimulus(0.002),
                  dt=dt, name="hard")
    with pytest.raises(DivergenceError, match="bad acceleration"):
        simulate([c])
    with pytest.raises(DivergenceError, match=r"hard: .* exceeds MuJoCo's 1e\+10 .*lti engine"):
        simulate_lti([c])


def test_power_sums_are_the_matrix_powers():
    rng = np.random.default_rng(0)
    E = 0.01 * rng.standard_normal((4, 4)) + 1j * 0.01 * rng.standard_normal((4, 4))
    E[3, 2] = 0.0
    p = np.array([0, 1, 2, 3, 17, 64, 1000])
    Ep, Sp = lti_modal.power_sums(E, p)
    T = np.eye(4) + E
    for i, n in enumerate(p):
        want = np.linalg.matrix_power(T, int(n))
        want_sum = sum((np.linalg.matrix_power(T, r) for r in range(int(n))), np.zeros((4, 4)))
        scale = max(1.0, np.max(np.abs(want)))
        np.testing.assert_allclose(Ep[i] + np.eye(4), want, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(Sp[i], want_sum, rtol=0, atol=1e-12 * max(1, n) * scale)


def test_power_sums_keep_the_small_part_of_a_power_near_one():
    """(1 + mu)^p - 1 for tiny mu: the delta form keeps it; computing (1 + mu)^p would not."""
    mu = -1.234567e-7
    p = np.array([1, 64, 4096])
    Ep = lti_modal.power_sums(np.array([[mu]]), p)[0][:, 0, 0]
    want = np.expm1(p * np.log1p(mu))                     # relative accuracy ~ eps
    np.testing.assert_allclose(Ep.real, want, rtol=1e-13)  # ~log2(p) round-offs of E_p

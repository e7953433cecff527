"""rig.identify is never confidently wrong (issue 13): drift, lack of fit, shared noise, delays.

Recordings come from the rig (the lti engine: the exact map of MuJoCo's update, with the
engine's own discretisation error) with white noise seeded per load
(rig.workflows.experiments.add_noise), or from the exact sampled model
(rig.identify.synthetic_recording); drift, clipping and coloured noise are added to the
force afterwards. The truth is the muscle simulated.
"""

import functools
import math
from dataclasses import replace

import numpy as np
import pytest

from rig import Load, Muscle, preset
from rig.analysis.lpm import drift_dft, local_polynomial_response
from rig.engines import simulate
from rig.identify import identify, synthetic_recording
from rig.identify.api import as_input
from rig.identify.methods.residual import Prepared, projected_residual
from rig.theory.sampled import StimulusLayout, second_order_state_space, stimulus_dft
from rig.workflows.experiments import add_noise, response_condition

PLANTARIS = preset("plantaris")
#: The drift case of the issue (paper units 260/60/3/450/12).
DRIFTY = Muscle.from_paper_units(ki=260, kp=60, B=3, C=450, beta=12)


def rig_recording(muscle, load, *, seconds=16.0, seed=1, noise=0.05, noise_seed=None,
                  name=None):
    """rig response's recording (lti engine) with its seeded noise, as identify reads it."""
    cond = response_condition(muscle, load, duration_s=seconds, seed=seed,
                              name=name or f"seed{seed}")
    rec = simulate([cond], engine="lti")[0]
    return as_input(add_noise(rec, noise, seed, noise_seed=noise_seed))


def with_trend(rec, sds, power=1):
    """The recording plus ``sds`` force standard deviations of t**power over the record."""
    u = np.arange(rec.n_samples) / (rec.n_samples - 1)
    return replace(rec, force_N=rec.force_N + sds * np.std(rec.force_N) * u ** power)


def plantaris_pair(**kw):
    return [rig_recording(PLANTARIS, Load.from_paper_units(ke=20), seed=1, name="ke20", **kw),
            rig_recording(PLANTARIS, Load.isometric(), seed=2, name="iso", **kw)]


def inside(est, truth):
    return est.ci95[0] <= truth <= est.ci95[1]


# --------------------------------------------------------------------------- drift

def test_drift_columns_hold_a_polynomial_drift_exactly():
    """A ramp (d = 1) and a parabola (d = 2) with a zero model: nothing is left."""
    n = 4000
    lay = StimulusLayout(n, 1e-3, 1, np.array([], dtype=np.int64))
    bins = np.arange(1, n // 2 + 1)
    t = np.arange(n, dtype=float)
    zero = second_order_state_space(0.0, 30.0, 200.0)
    for degree, y in ((1, 0.3 + 2e-4 * t), (2, 0.3 + 2e-4 * t - 3e-8 * t ** 2)):
        Y = np.fft.rfft(y)[bins]
        pr = Prepared(lay, bins, Y, np.ones(bins.size), 2 * bins.size, degree)
        r, _ = projected_residual(pr, zero, 0.0)
        # the DFT of a degree-d polynomial lies in the d columns exactly: round-off
        assert np.linalg.norm(r) < 1e-10 * np.linalg.norm(Y), degree
    # one column is not enough for the parabola: drift_degree counts
    pr = Prepared(lay, bins, Y, np.ones(bins.size), 2 * bins.size, 1)
    assert np.linalg.norm(projected_residual(pr, zero, 0.0)[0]) > 1e-3 * np.linalg.norm(Y)


def test_local_polynomial_noise_is_not_inflated_by_a_ramp():
    """The LPM's noise estimate below 1 Hz: a 3-sd ramp used to inflate it 100s of times."""
    rec = synthetic_recording(DRIFTY, Load.from_paper_units(ke=30), duration_s=64, seed=3,
                              noise_fraction=0.05)
    sd_noise = 0.05 * np.std(rec.force_N) / math.sqrt(1 + 0.05 ** 2)
    y = with_trend(rec, 3.0).force_N
    n = y.size
    bins = np.arange(1, 6401)
    lay = StimulusLayout(n, 1e-3, 1, np.round(rec.stimulus_times_s / 1e-3).astype(np.int64))
    sp = local_polynomial_response(np.fft.rfft(y - y.mean())[bins], stimulus_dft(lay, bins),
                                   bins, interval_s=1e-3, record_s=n * 1e-3)
    low = sp.frequency_hz < 1.0
    ratio = np.mean(sp.noise_var[low]) / (n * sd_noise ** 2)
    # the estimate's own spread over 64 bins (dof 60 each, overlapping) is ~10 %; the
    # quadratics' misfit of the response near DC adds a little: within a factor 1.5
    assert 0.67 < ratio < 1.5, ratio
    # the drift term's DFT is the ramp's, exactly (rig.analysis.lpm.drift_dft)
    ramp = np.fft.fft(np.arange(n, dtype=float))[bins[:5]]
    assert np.allclose(ramp, -n * drift_dft(bins[:5], n), rtol=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["freq", "time"])
def test_a_ramp_of_three_sd_widens_instead_of_biasing(method):
    """The issue's case: 260/60/3/450/12 under ke 30, 150 g/mm and the clamp, 3 sd ramp.

    beta and B inside their intervals (before: beta 11.14 [10.92, 11.37] with freq, 20.1
    [18.9, 21.3] with time on these 16 s records), and as on the clean records to within
    a tenth of an interval: the ramp is projected out exactly."""
    loads = [Load.from_paper_units(ke=30), Load.from_paper_units(ke=150), Load.isometric()]
    clean = [rig_recording(DRIFTY, ld, seed=11 + i, name=f"r{i}") for i, ld in enumerate(loads)]
    a = identify(clean, method=method, nthread=1)
    b = identify([with_trend(r, 3.0) for r in clean], method=method, nthread=1)
    assert a.ok and b.ok
    for name in ("beta", "B"):
        est = b.parameters[name]
        assert inside(est, getattr(DRIFTY, name)), (name, est)
        half = (est.ci95[1] - est.ci95[0]) / 2
        assert abs(est.value - a.parameters[name].value) < 0.1 * half, name


@pytest.mark.slow
def test_clean_records_change_only_by_the_dof(monkeypatch):
    """No drift term (drift_degree 0) against the default (1): same answer to a small
    fraction of its interval; the joint fit's dof lower by one per recording."""
    import rig.identify.prepare as prepare
    recs = plantaris_pair()
    with_d = identify(recs, nthread=1)
    monkeypatch.setattr(prepare, "DRIFT_DEGREE", 0)
    without = identify(recs, nthread=1)
    assert with_d.ok and without.ok
    ja, jb = (r.primary.diagnostics["joint"] for r in (with_d, without))
    assert jb["dof"] - ja["dof"] == len(recs)
    for name in ("ki", "kp", "B", "C", "beta"):
        e, f = with_d.parameters[name], without.parameters[name]
        # one free ramp per recording costs a few of its ~6000 degrees of freedom: the
        # estimates move by far less than their intervals
        assert abs(e.value - f.value) < 0.2 * (f.ci95[1] - f.ci95[0]) / 2, name
        assert (e.ci95[1] - e.ci95[0]) / (f.ci95[1] - f.ci95[0]) == pytest.approx(1.0, abs=0.05)


@pytest.mark.slow
def test_a_quadratic_drift_fitted_as_a_ramp_does_not_fit():
    loads = [Load.from_paper_units(ke=30), Load.isometric()]
    recs = [with_trend(rig_recording(DRIFTY, ld, seed=21 + i, name=f"q{i}"), 3.0, power=2)
            for i, ld in enumerate(loads)]
    res = identify(recs, method="both", nthread=1)
    assert not res.ok
    for m in ("freq", "time"):
        lof = res.methods[m].diagnostics["lack_of_fit"]
        assert lof["p_value"] < 1e-3 and lof["statistic"] > 2.0, (m, lof)


# --------------------------------------------------------------------------- lack of fit

@pytest.mark.slow
def test_good_records_fit():
    res = identify(plantaris_pair(), nthread=1)
    d = res.to_dict()["diagnostics"]
    assert res.ok and d["lack_of_fit"]["p_value"] > 1e-3
    # the null mean of the statistic (noise alone through the same estimate) is near 1
    assert 0.97 < d["lack_of_fit"]["null_mean"] < 1.03
    for r in res.primary.diagnostics["per_recording"]:
        assert r["lack_of_fit"]["p_value"] > 1e-3, r


@functools.cache
def _held_allowed(fix: tuple):
    """identify with ``fix`` held and allow_misfit (two tests' run, done once a worker)."""
    return identify(plantaris_pair(), fix=dict(fix), nthread=1, allow_misfit=True)


@pytest.mark.slow
@pytest.mark.parametrize("fix", [{"C": "200"}, {"beta": "20"}], ids=["C=200", "beta=20"])
def test_a_wrongly_held_parameter_gives_no_answer(fix):
    """The issue: ki 466-470 +-1.5 % (truth 220) with --fix C=200, exit 0. Now no answer,
    the lack of fit named; with allow_misfit the fit, intervals widened by its scale."""
    recs = plantaris_pair()
    res = identify(recs, fix=fix, nthread=1)
    diag = res.to_dict()["diagnostics"]
    assert not res.ok and res.parameters["ki"].value is None
    assert diag["lack_of_fit"]["p_value"] < 1e-3 and diag["lack_of_fit"]["statistic"] > 5
    assert any("does not fit within the measured noise" in m for m in diag["messages"])
    # the adequacy rule's reasons name the held value among the causes
    (name,) = fix
    assert any(f"a held value ({name}) is" in m or "a held parameter" in m
               for m in diag["messages"]), diag["messages"]
    allowed = _held_allowed(tuple(fix.items()))
    assert allowed.ok and any("misfit allowed" in m for m in allowed.diagnostics["messages"])
    lof = allowed.primary.diagnostics["lack_of_fit"]
    assert allowed.primary.diagnostics["misfit_interval_factor"] == pytest.approx(
        math.sqrt(lof["statistic"] / lof["null_mean"]), rel=1e-12)


@pytest.mark.slow
def test_misfit_intervals_are_the_fit_s_times_its_scale(monkeypatch):
    import rig.identify.adequacy.checks as checks
    import rig.identify.adequacy.rule as rule
    recs = plantaris_pair()
    fit = _held_allowed((("C", "200"),))
    monkeypatch.setattr(checks, "LACK_OF_FIT_ALPHA", 0.0)     # no test: the plain intervals
    monkeypatch.setattr(rule, "FAMILY_ALPHA", 0.0)
    plain = identify(recs, fix={"C": "200"}, nthread=1)
    f = fit.primary.diagnostics["misfit_interval_factor"]
    for name in ("ki", "kp", "B", "beta"):
        a, b = fit.parameters[name], plain.parameters[name]
        assert a.value == pytest.approx(b.value, rel=1e-12)
        # log half-widths scale by the factor (Wald intervals in log space)
        assert math.log(a.ci95[1] / a.value) == pytest.approx(f * math.log(b.ci95[1] / b.value),
                                                              rel=1e-9)


@pytest.mark.slow
def test_a_clipped_transducer_gives_no_answer():
    """Clipped at half its peak the fit still matches its noise (the clipped part acts as
    noise), so the force itself is checked: many samples at the same extreme value."""
    recs = plantaris_pair()
    clipped = replace(recs[0], force_N=np.minimum(recs[0].force_N, 0.5 * recs[0].force_N.max()))
    res = identify([clipped, recs[1]], nthread=1)
    assert not res.ok
    assert any("clipped" in m for m in res.to_dict()["diagnostics"]["messages"])


def test_noise_free_rig_record_is_refused_not_confidently_wrong():
    """The issue's rig response --ke 20 --duration 4 --dt 2.5e-4 (MuJoCo, no noise): rates
    31.2 [30.8, 31.5] and 8.61 [8.26, 8.98] (truth 26.4, 13.05) with exit 0 before. The
    residual is all model error, ~200 times the noise estimate: no answer."""
    cond = response_condition(PLANTARIS, Load.from_paper_units(ke=20), duration_s=4.0,
                              dt=2.5e-4, name="rx")
    rec = as_input(simulate([cond])[0])
    res = identify([rec], nthread=1)
    d = res.to_dict()["diagnostics"]
    assert not res.ok and d["lack_of_fit"]["p_value"] < 1e-6 and d["lack_of_fit"]["statistic"] > 50
    assert "Eq. (8) does not fit" in res.primary.diagnostics["messages"][0]
    # 0.1 % noise swamps the model error at high frequency: then it fits, and is right
    noisy = as_input(add_noise(simulate([cond])[0], 0.001, 0))
    ok = identify([noisy], nthread=1)
    assert ok.ok
    fast, slow = (r.value for r in reversed(ok.primary.per_recording[0].rates))
    assert slow == pytest.approx(PLANTARIS.beta, rel=0.02)    # 0.5 % bias measured: 4x


def test_exact_noise_free_records_still_fit():
    """The exact model, no noise: the residual is the fit's own round-off, below the
    floor of the test's noise (1e-6 of the response per bin): an answer, exact."""
    recs = [synthetic_recording(DRIFTY, ld, duration_s=8, seed=i, name=f"e{i}")
            for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    res = identify(recs, nthread=1)
    assert res.ok and res.to_dict()["diagnostics"]["lack_of_fit"]["statistic"] < 1e-6
    assert res.muscle.beta == pytest.approx(DRIFTY.beta, rel=1e-6)


# --------------------------------------------------------------------------- delays, bounds

@pytest.mark.slow
def test_delays_that_cannot_be_are_reported():
    recs = plantaris_pair()
    msgs = identify(recs, fix={"beta": "20"}, nthread=1).to_dict()["diagnostics"]["messages"]
    assert any("delay is negative" in m for m in msgs)
    late = [synthetic_recording(DRIFTY, ld, duration_s=8, seed=i, noise_fraction=0.05,
                                delay_s=0.015, name=f"l{i}")
            for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    res = identify(late, nthread=1)
    # a 15 ms delay fits (not fatal: a nuisance the lack-of-fit test judges), but is named
    assert res.ok and any("longer than" in m for m in res.diagnostics["messages"])
    assert not any("delay" in m for m in identify(recs, nthread=1).diagnostics["messages"])


@pytest.mark.parametrize("delay", [0.999, 0.5, 0.7])
def test_absurd_held_delays_give_no_answer_not_an_exception(delay):
    """A held delay near a second on 16 s records (before: OverflowError, or a
    ParameterError from the paper's lines after the work): no answer, reasons given,
    no interval with an infinite end reported as a number."""
    res = identify(plantaris_pair(), delay=delay, nthread=1)
    assert not res.ok and res.diagnostics["messages"]
    d = res.to_dict()
    for r in d["per_recording"]:
        for e in r["rates_per_s"] + [r["G0_g_s_per_impulse"]]:
            assert e["ci95"] is None or None not in e["ci95"], e


def test_pure_noise_with_a_held_delay_gives_no_answer():
    rng = np.random.default_rng(0)
    recs = [replace(r, force_N=rng.standard_normal(r.n_samples)) for r in plantaris_pair()]
    res = identify(recs, delay=0.0, nthread=1)      # before: OverflowError
    assert not res.ok and any("not told from noise" in m for m in res.diagnostics["messages"])


# --------------------------------------------------------------------------- shared noise

def _pair_one_train(noise_seed):
    loads = [Load.from_paper_units(ke=20), Load.isometric()]
    return [rig_recording(PLANTARIS, ld, seed=7, noise_seed=noise_seed, name=f"s{i}")
            for i, ld in enumerate(loads)]


@pytest.mark.slow
def test_noise_shared_between_recordings_is_found_and_allowed_for(monkeypatch):
    """One train and one noise stream (rig response --seed 7 --noise-seed 5 under two loads):
    the residuals correlate ~1, the message says so, and the joint covariance is the
    sandwich (k's interval 5 times narrower than the independent-noise formula's: over
    30 seeds its standardised errors spread 0.19 without, 0.95 with it)."""
    import rig.identify.methods.joint as joint
    shared = identify(_pair_one_train(5), nthread=1)
    rc = shared.primary.diagnostics["residual_correlation"]
    assert shared.ok and rc["significant"] and rc["pairs"][0]["correlation"] > 0.99
    assert any("correlated" in m for m in shared.diagnostics["messages"])
    indep = identify(_pair_one_train(None), nthread=1)
    monkeypatch.setattr(joint, "CORRELATION_ALPHA", 0.0)   # never significant: no sandwich
    naive = identify(_pair_one_train(5), nthread=1)

    def width(r, n):
        return math.log(r.parameters[n].ci95[1] / r.parameters[n].ci95[0])
    assert width(shared, "k") < 0.5 * width(naive, "k")
    assert shared.parameters["beta"].value == naive.parameters["beta"].value
    # independent streams (the default: derived from the seed and the load)
    rc = indep.primary.diagnostics["residual_correlation"]
    # |z| < 3.29 under independence but for a 1e-3 chance: the seeds are pinned
    assert not rc["significant"] and abs(rc["pairs"][0]["z"]) < 3.29

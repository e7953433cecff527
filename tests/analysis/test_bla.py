"""The linearity meter: BLA, noise and nonlinear distortion (rig.analysis.bla).

Golden values are derived here, not read from the estimator: the aliasing
floor of the block-averaged force from the closed form (Eq. 7) and the
Dirichlet kernel written out; the noise the rig added from its standard
deviation and Parseval; the F distribution of the detection statistic; the
coverage of the intervals by simulation of chi-square variables.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rig.analysis import bla
from rig.engines import simulate
from rig.errors import ParameterError
from rig.model.params import Load, preset
from rig.model.periodic import PeriodicLayout, periodic_poisson_design
from rig.theory import closed_form as cf
from rig.workflows.experiments import add_noise
from rig.workflows.linearity import periodic_condition

KE66 = 66 * 9.80665e-3 / 1e-3            # 66 g/mm in N/m
DT, AVG, FS = 2e-5, 50, 1000.0           # the rig's default step, block and analysis rate
T, P, M, NB = 8.0, 2, 4, 8               # the design; today's 8 lines per band
MUSCLE, LOAD = preset("plantaris"), Load(ke=KE66)
NU_T, NU_N = 2 * NB * (M - 1), 2 * NB * M * (P - 1)


@pytest.fixture(scope="module")
def linear():
    """Noise-free lti recording of the periodic design, and the design."""
    cond, design = periodic_condition(MUSCLE, LOAD, periods=P, realisations=M, duration_s=T,
                                      dt=DT, seed=3)
    return simulate(cond, engine="lti"), design


def spectra_of(y, design):
    return bla.periodic_spectra(y, design.layout, design.period_times_s, FS,
                                average_steps=AVG, step_s=DT)


def dirichlet(f, n, step):
    """|mean of n steps' phasors|: the block mean's gain, written as the Dirichlet kernel."""
    x = np.pi * np.asarray(f, dtype=float) * step
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.abs(np.sin(n * x) / (n * np.sin(x)))
    return np.where(np.abs(np.sin(x)) < 1e-15, 1.0, out)


def predicted_floor_sq(f):
    """Aliasing spread of one realisation's response, (N*s/impulse)^2 per line.

    The block mean of AVG steps, sampled at FS, folds the lines f + l*FS of the
    step grid's band (|f + l FS| < 1/(2 DT)) onto f; after the division by the
    block's gain at f they are sum_{l != 0} D(f_l)^2/D(f)^2 |G(f_l)|^2 times the
    input's power per line (a Poisson train is white and its lines uncorrelated).
    """
    f = np.asarray(f, dtype=float)
    total = np.zeros_like(f)
    for j in range(-int(0.5 / DT / FS) - 1, int(0.5 / DT / FS) + 2):
        fl = f + j * FS
        if j == 0:
            continue
        ok = np.abs(fl) < 0.5 / DT
        g = np.abs(cf.G(MUSCLE, LOAD, 2j * np.pi * np.abs(fl)))
        total += np.where(ok, (dirichlet(fl, AVG, DT) / dirichlet(f, AVG, DT)) ** 2 * g ** 2, 0)
    return total


# --------------------------------------------------------------------------- the design

def test_design_repeats_each_train_exactly_and_realisations_differ():
    d = periodic_poisson_design(20.0, 2.0, 3, 2, seed=5, dt=DT, average_steps=AVG)
    lay = d.layout
    assert (lay.samples_per_period, lay.n_samples) == (2000, 2 * 4 * 2000)
    k = d.train.step_indices(DT)
    n_steps = 2000 * AVG
    for m in range(2):
        per = [np.sort(k[(k >= (m * 4 + p) * n_steps) & (k < (m * 4 + p + 1) * n_steps)])
               - (m * 4 + p) * n_steps for p in range(4)]
        for p in range(1, 4):                           # the same steps in every period
            np.testing.assert_array_equal(per[p], per[0])
        np.testing.assert_allclose(per[0] * DT, d.period_times_s[m], rtol=0, atol=1e-12)
    assert d.period_times_s[0].size != d.period_times_s[1].size or \
        not np.allclose(d.period_times_s[0], d.period_times_s[1])
    # about rate*T stimuli a period: 40 +- 4 sd of a Poisson count
    assert all(abs(t.size - 40) < 4 * np.sqrt(40) for t in d.period_times_s)
    # the layout's meta names every period's samples, contiguous over the record
    segs = lay.to_meta()["segments"]
    assert [s["first_sample"] for s in segs][1:] == [s["stop_sample"] for s in segs][:-1]
    assert segs[-1]["stop_sample"] == lay.n_samples
    assert [s["transient"] for s in segs[:4]] == [True, False, False, False]
    assert PeriodicLayout.from_meta(lay.to_meta()) == lay


def test_design_refuses_a_period_off_the_sample_grid_and_bad_counts():
    with pytest.raises(ParameterError, match=r"period \(--duration\) = 2.0005 s is not a whole"):
        periodic_poisson_design(20.0, 2.0005, 2, 2, dt=DT, average_steps=AVG)
    with pytest.raises(ParameterError, match="periods = 0 is out of range"):
        periodic_poisson_design(20.0, 2.0, 0, 2, dt=DT)
    lay = PeriodicLayout(2.0, periods=1, realisations=2, samples_per_period=10)
    with pytest.raises(ParameterError, match="periods >= 2"):
        bla.periodic_spectra(np.zeros(lay.n_samples), lay, [np.array([0.1])] * 2, 5.0)


def test_a_train_that_does_not_repeat_is_refused():
    lay = PeriodicLayout(1.0, periods=2, realisations=1, samples_per_period=100)
    t = np.array([0.1, 1.2, 2.3, 2.5])      # period 1 has 0.2 s, period 2 has 0.3 and 0.5 s
    with pytest.raises(ParameterError, match="realisation 1, period 2: its stimuli differ"):
        bla.period_times_from_record(t, lay, 100.0)
    good = bla.period_times_from_record(np.array([0.1, 1.2, 2.2]), lay, 100.0)
    np.testing.assert_allclose(good[0], [0.2], atol=1e-12)


# --------------------------------------------------------------------------- statistics

@pytest.mark.parametrize("nu1, nu2, s1, s2", [(NU_T, NU_N, 2.0, 1.0), (NU_T, NU_N, 1.2, 1.0),
                                              (6, 8, 3.0, 1.0), (16, 128, 10.0, 1.0)])
def test_distortion_interval_covers_95_percent(nu1, nu2, s1, s2):
    rng = np.random.default_rng(11)
    n = 40_000
    a = s1 * rng.chisquare(nu1, n) / nu1
    b = s2 * rng.chisquare(nu2, n) / nu2
    lo, hi = bla.difference_interval(a, nu1, b, nu2)
    cover = np.mean((lo <= s1 - s2) & (s1 - s2 <= hi))
    # MLS intervals are near-exact; 4 sd of a binomial proportion at n = 40000 is 0.0044
    assert abs(cover - 0.95) < 0.0044 + 0.003      # + 0.003: the method's own approximation


# --------------------------------------------------------------------------- linear rig

def test_noise_free_linear_rig_distortion_sits_on_the_aliasing_floor(linear):
    rec, design = linear
    sp = spectra_of(rec.g_N, design)
    est = bla.best_linear_approximation(sp, bins_per_band=NB)
    n_lines = est.G.size * NB
    f = sp.frequency_hz[:n_lines]
    w = predicted_floor_sq(f).reshape(-1, NB)           # per line, per band
    power = np.mean([t.size for t in design.period_times_s])   # E|U|^2 of a Poisson line
    q = est.s2_total_out / (power * w.mean(axis=1))
    # s2_tot is a weighted chi-square: Satterthwaite's dof for the band's unequal lines
    nu_eff = 2 * (M - 1) * w.sum(axis=1) ** 2 / (w ** 2).sum(axis=1)
    upper = stats.chi2.ppf(1 - 1e-3 / q.size, nu_eff) / nu_eff
    assert np.all(q <= upper), np.max(q / upper)
    # the prediction itself: 0.5 .. 200 Hz, mean of 200 bands; 0.1 allows the few-% spread
    # of the Poisson input's white level and the discrete map's gain at the aliases
    assert abs(np.mean(q) - 1.0) < 0.1
    # relative to the BLA the floor is tiny at low frequency and grows as f^2 (Eq. 17)
    rel = np.sqrt(est.distortion_var) / est.gain
    lowband = (est.frequency_hz > 0.5) & (est.frequency_hz < 5)
    assert np.all(rel[lowband] < 1e-6)
    # the rig's floor (rig.analysis.bla.aliasing_floor) is this prediction, and with it
    # in the rule the noise-free linear rig shows no distortion
    lib = bla.aliasing_floor(f, lambda x: cf.G(MUSCLE, LOAD, 2j * np.pi * x),
                             sample_interval_s=1 / FS, step_s=DT, average_steps=AVG)
    np.testing.assert_allclose(lib ** 2, w.ravel(), rtol=1e-9)   # two codings of one sum
    est = bla.best_linear_approximation(sp, bins_per_band=NB, floor_gain=lib)
    nd = bla.detect_nonlinear_distortion(est)
    assert nd["detected"] is False and nd["band_hz"] is None
    # without the floor a noise-free record has nothing to hold the floor against
    assert bla.detect_nonlinear_distortion(
        bla.best_linear_approximation(sp, bins_per_band=NB))["detected"] is True


def test_noise_free_bla_is_the_input_weighted_closed_form(linear):
    rec, design = linear
    sp = spectra_of(rec.g_N, design)
    est = bla.best_linear_approximation(sp, bins_per_band=NB)
    n_lines = est.G.size * NB
    u2 = np.abs(sp.U[:, :n_lines]) ** 2
    g = cf.G(MUSCLE, LOAD, 2j * np.pi * sp.frequency_hz[:n_lines])
    expected = ((u2.sum(0) * g).reshape(-1, NB).sum(1) / u2.sum(0).reshape(-1, NB).sum(1))
    band = est.frequency_hz <= 50.0
    err = np.abs(est.G[band] / expected[band] - 1.0)
    # the engine's own error against the massless closed form at dt = 2e-5 s (node masses
    # and the integrator: predicted_max_rel_error 0.1 %) bounds it, not the estimator
    assert np.max(err) < 2e-3


def test_noise_level_matches_the_noise_the_rig_added(linear):
    rec, design = linear
    noisy = add_noise(rec, 0.02, 0, noise_seed=4)
    sigma = noisy.meta["noise_sd_N"]
    sp = spectra_of(noisy.g_N, design)
    est = bla.best_linear_approximation(sp, bins_per_band=NB)
    n = design.layout.samples_per_period
    # white noise of sd sigma per sample: its DFT/fs over N samples has variance
    # N sigma^2 / fs^2 per line; / |b|^2 (the block gain divided out); / P (period mean)
    pred = n * sigma ** 2 / FS ** 2 / P / dirichlet(est.frequency_hz, AVG, DT) ** 2
    sel = (est.frequency_hz >= 0.5) & (est.frequency_hz <= 50.0)
    ratio = est.s2_noise_out[sel] / pred[sel]
    # pooled over 50 bands of 64 dof: sd of the mean sqrt(2/3200) = 0.025, 4 sd allowed
    assert abs(np.mean(ratio) - 1.0) < 0.1
    lo, hi = (stats.chi2.ppf(q, NU_N) / NU_N for q in (1e-4, 1 - 1e-4))
    assert np.all((ratio > lo) & (ratio < hi))
    # and in the gain's units: one realisation's line, at the band's mean input power
    ubar = (np.abs(sp.U[:, :est.G.size * NB]) ** 2).reshape(M, -1, NB).mean(axis=(0, 2))
    np.testing.assert_allclose(est.noise_var, est.s2_noise_out / ubar, rtol=1e-12)


def test_noisy_linear_rig_pinned_seeds_not_detected_and_p_values_uniform(linear):
    rec, design = linear
    pooled = []
    for s in range(8):
        noisy = add_noise(rec, 0.01, 0, noise_seed=s)
        est = bla.best_linear_approximation(spectra_of(noisy.g_N, design), bins_per_band=NB)
        nd = bla.detect_nonlinear_distortion(est)
        assert nd["detected"] is False, (s, nd)
        sel = (est.frequency_hz >= 0.5) & (est.frequency_hz <= 50.0)
        pooled.append(est.p_value[sel])
        # the statistic is the variance ratio the p-value says it is
        np.testing.assert_allclose(est.p_value, stats.f.sf(est.ratio, NU_T, NU_N), rtol=1e-12)
    p = np.concatenate(pooled)
    # under a linear rig with Gaussian noise, R ~ F(48, 64) exactly: the p-values of
    # 400 bands (independent lines, independent noise) are uniform
    assert stats.kstest(p, "uniform").pvalue > 0.01
    # and so is the lowest decile of them (the tail the family-wise rule lives in)
    assert abs(np.mean(p < 0.1) - 0.1) < 4 * np.sqrt(0.09 / p.size)


@pytest.mark.slow
def test_h1_form_beats_the_mean_of_ratios_on_a_poisson_train(linear):
    rec, design = linear
    sp0 = spectra_of(rec.g_N, design)
    truth = {form: bla.best_linear_approximation(sp0, form=form).G for form in ("h1", "ratio")}
    err = {"h1": [], "ratio": []}
    for s in range(30):
        sp = spectra_of(add_noise(rec, 0.01, 0, noise_seed=100 + s).g_N, design)
        for form in err:
            err[form].append(bla.best_linear_approximation(sp, form=form).G - truth[form])
    var = {k: np.mean(np.abs(np.array(v)) ** 2, axis=0) for k, v in err.items()}
    # predicted from the input spectra: sigma^2/sum|U|^2 vs sigma^2 * mean(1/|U|^2)/M per
    # band (sigma^2 flat within a band: white noise), so the ratio needs no sigma
    n_lines = truth["h1"].size * NB
    u2 = (np.abs(sp0.U[:, :n_lines]) ** 2).reshape(M, -1, NB)
    pred_h1 = 1.0 / u2.sum(axis=(0, 2))
    pred_ratio = (1.0 / u2).sum(axis=(0, 2)) / (M * NB) ** 2
    sel = slice(0, 50)                                 # 0.5 .. 50 Hz
    assert np.all(pred_h1 <= pred_ratio)               # arithmetic vs harmonic mean
    gain = np.mean(var["ratio"][sel] / var["h1"][sel])
    predicted = np.mean(pred_ratio[sel] / pred_h1[sel])
    # 30 seeds x 50 bands: the pooled variance ratio is known to ~10 %; allow 25 %
    assert gain == pytest.approx(predicted, rel=0.25)
    assert predicted > 2.0                             # a Poisson train's uneven lines


@pytest.mark.parametrize("eps", [0.003, 0.01, 0.03])
def test_a_static_nonlinearity_after_the_rig_is_detected(linear, eps):
    """A Wiener system (the linear rig, then y = g (1 + eps g/rms)): distortion grows with eps."""
    rec, design = linear
    g = rec.g_N
    rms = float(np.std(g))
    noise = 0.01 * rms * np.random.default_rng(1).standard_normal(g.size)
    levels = []
    for e in (0.0, eps, 3 * eps):
        est = bla.best_linear_approximation(spectra_of(g * (1 + e * g / rms) + noise, design))
        nd = bla.detect_nonlinear_distortion(est)
        assert nd["detected"] is (e > 0), (e, nd)
        sel = (est.frequency_hz >= 0.5) & (est.frequency_hz <= 50.0)
        levels.append(np.median(np.sqrt(est.distortion_var[sel]) / est.gain[sel]))
    assert levels[0] < levels[1] < levels[2]
    # a quadratic term's distortion scales as eps: three times eps, about three times the
    # level (noise-free ratio 3; 1.8 .. 4.5 leaves room for the noise's share at small eps)
    assert 1.8 < levels[2] / levels[1] < 4.5


def test_estimator_refuses_a_design_it_cannot_split():
    U = np.ones((1, 16), dtype=complex)
    sp = bla.PeriodicSpectra(np.arange(1, 17) / 4.0, U, np.ones((1, 2, 16), dtype=complex), 4.0)
    with pytest.raises(ParameterError, match="allowed: both >= 2"):
        bla.best_linear_approximation(sp)
    sp = bla.PeriodicSpectra(np.arange(1, 17) / 4.0, np.ones((2, 16), dtype=complex),
                             np.ones((2, 2, 16), dtype=complex), 4.0)
    with pytest.raises(ParameterError, match="bins_per_band = 32 exceeds the 16 lines"):
        bla.best_linear_approximation(sp, bins_per_band=32)
    with pytest.raises(ParameterError, match="form = 'mean'"):
        bla.best_linear_approximation(sp, form="mean")


# --------------------------------------------------------------------------- nonlinear variants

#: Strengths in the paper's units (rig.model.nonlinearity): low, moderate, high, about 3, 10
#: and 30 % of the linear element's force at its typical excursion on this train (x2 ~ 1 mm,
#: x1 ~ -4 mm, x1' ~ 35 mm/s, active state ~ 1.7 impulses, load force ~ 80 g rms); kp2 < 0
#: stiffens the shortened parallel spring; vmax stays above the run's 204 mm/s shortening.
VARIANTS = {"ki2": [2.2, 7.0, 22.0], "ki3": [2.2, 7.0, 22.0], "kp2": [-0.7, -2.2, -7.0],
            "kp3": [0.17, 0.56, 1.7], "B2": [0.0035, 0.012, 0.035],
            "B3": [1e-4, 3.3e-4, 1e-3], "fv_vmax": [2000.0, 700.0, 300.0],
            "act_max": [5.0, 3.5, 2.5], "friction": [1.0, 3.0, 10.0]}
#: MuJoCo runs at dt = 1e-4 s (a tenth of a block): 5x fewer steps than the default, and the
#: step's error in the linear part repeats in every realisation, so it moves the BLA, not the
#: distortion; the detection rule's floor is that of the stepped model (linearity.stepped_gain).
DT_V, AVG_V, TV = 1e-4, 10, 2.0
INERTIAL = Load(ke=KE66, M=0.3)          # friction needs a moving load mass: 300 g


def periodic_runs(load, nonlinearities, seed=3):
    """MuJoCo recordings (with their layout) of one periodic design under several variants."""
    from dataclasses import replace

    pairs = [periodic_condition(MUSCLE, load, periods=P, realisations=M, duration_s=TV,
                                dt=DT_V, seed=seed, nonlinearity=nl) for nl in nonlinearities]
    recs = simulate([c for c, _ in pairs], engine="mujoco", nthread=2)
    return [replace(r, meta={**r.meta, "periodic": d.layout.to_meta()})
            for r, (_, d) in zip(recs, pairs)], pairs[0][1]


def distortion_level(res):
    """Median over 0.5-50 Hz of one realisation's distortion std relative to the BLA gain."""
    b = res.bla
    sel = (b.frequency_hz >= 0.5) & (b.frequency_hz <= 50.0)
    return float(np.median(np.sqrt(b.distortion_var[sel]) / b.gain[sel]))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(VARIANTS))
def test_each_variant_is_detected_and_its_distortion_grows_with_strength(name):
    from rig.model.nonlinearity import Nonlinearity
    from rig.workflows.linearity import periodic_response_result

    load = INERTIAL if name == "friction" else LOAD
    nls = [Nonlinearity()] + [Nonlinearity.from_paper_units(**{name: s})
                              for s in VARIANTS[name]]
    recs, _ = periodic_runs(load, nls)
    clean = [periodic_response_result(r) for r in recs]
    noisy = [periodic_response_result(add_noise(r, 0.01, 3)) for r in recs]
    # strength 0 (every variant off: today's model) shows no distortion, with or without noise
    assert not clean[0].nonlinear_distortion["detected"], clean[0].nonlinear_distortion
    assert not noisy[0].nonlinear_distortion["detected"], noisy[0].nonlinear_distortion
    # a moderate strength is found under 1 % noise
    assert noisy[2].nonlinear_distortion["detected"], noisy[2].nonlinear_distortion
    # and the noise-free level grows with the strength: monotone over the three
    levels = [distortion_level(r) for r in clean]
    assert levels[0] < levels[1] < levels[2] < levels[3], levels
    # the linear run sits on the aliasing floor, orders below the weakest variant
    assert levels[0] < 0.1 * levels[1], levels


@pytest.mark.slow
def test_distortion_level_matches_the_independent_ode_on_the_same_trains():
    """The reported distortion variance against rig.theory.reference on the same periodic trains.

    The ODE solution (no MuJoCo, no node masses, no timestep) is sampled at the
    step times of each realisation's measured period, block-averaged as the rig
    logs it, and its realisation-to-realisation scatter about its own BLA is
    computed here with a plain loop: that variance must lie in the rig's
    reported 95 % interval.
    """
    from rig.model.nonlinearity import Nonlinearity
    from rig.theory.reference import solve_reference
    from rig.workflows.linearity import periodic_response_result

    nl = Nonlinearity.from_paper_units(kp3=0.56)
    (rec,), design = periodic_runs(LOAD, [nl])
    est = periodic_response_result(rec).bla
    n = design.layout.samples_per_period
    steps = n * AVG_V
    k = np.arange(1, est.G.size * NB + 1)
    f = k / TV
    boxcar = np.exp(2j * np.pi * np.outer(f, np.arange(AVG_V) * DT_V)).mean(axis=1)
    U, Y = [], []
    for tm in design.period_times_s:               # transient period, then one measured
        t_eval = TV + np.arange(steps) * DT_V
        ref = solve_reference(MUSCLE, LOAD, np.concatenate([tm, tm + TV]), t_eval, nl)
        y = ref.g_N.reshape(n, AVG_V).mean(axis=1)
        Y.append(np.fft.rfft(y)[k] / (1.0 / (DT_V * AVG_V)) / boxcar)
        U.append(np.array([np.exp(-2j * np.pi * fk * tm).sum() for fk in f]))
    U, Y = np.array(U), np.array(Y)
    dev_var = np.zeros(f.size)
    for j in range(f.size):                        # per line: scatter about the line's BLA
        g = np.vdot(U[:, j], Y[:, j]) / np.vdot(U[:, j], U[:, j]).real
        dev_var[j] = sum(abs(Y[m, j] - g * U[m, j]) ** 2 for m in range(M)) / (M - 1)
    ubar = (np.abs(U) ** 2).reshape(M, -1, NB).mean(axis=(0, 2))
    ref_var = dev_var.reshape(-1, NB).mean(axis=1) / ubar
    sel = (est.frequency_hz >= 0.5) & (est.frequency_hz <= 50.0)
    lo, hi = (c[sel] for c in est.distortion_var_ci)
    assert np.all((lo <= ref_var[sel]) & (ref_var[sel] <= hi))
    # the same trains give the same realisations: beyond the interval, the two agree to the
    # rig's integration error of the nonlinear part at dt = 1e-4 s (measured 1.4 %, 2.1 % at
    # most; 5 % allowed)
    assert np.median(np.abs(ref_var[sel] / est.distortion_var[sel] - 1.0)) < 0.05


# --------------------------------------------------------------------------- a lab's files

LAB_FS, LAB_T, LAB_P, LAB_M = 1000.0, 2.0, 2, 4


def lab_realisations(tmp_path, *, saturate: bool, seed: int = 21):
    """One CSV per realisation from an independent generator (no rig code).

    A two-rate low-pass (Eq. 7's form, rates 13 and 34 1/s) sampled by impulse
    invariance and driven by stimulus counts on the 1 kHz sample grid (a
    Bernoulli lattice train at 20/s, not rig.model.periodic), one leading
    period and LAB_P periods of the same train; optionally a saturating
    transducer y_s tanh(y/y_s) (y_s = 2 rms); 1 % white noise; the clock of
    each file starts at 12.5 s (a lab's clock need not start at 0).
    """
    from scipy import signal

    rng = np.random.default_rng(seed)
    r1, r2, g0 = 13.0, 34.0, 0.3
    p1, p2 = np.exp(-r1 / LAB_FS), np.exp(-r2 / LAB_FS)
    k = g0 * r1 * r2 / (r2 - r1)
    b, a = [0.0, k * (p1 - p2)], [1.0, -(p1 + p2), p1 * p2]
    n = int(LAB_T * LAB_FS)
    paths = []
    for m in range(LAB_M):
        counts = np.tile((rng.random(n) < 20.0 / LAB_FS).astype(int), LAB_P + 1)
        y = signal.lfilter(b, a, counts.astype(float))
        if saturate:
            ys = 2.0 * np.std(y)
            y = ys * np.tanh(y / ys)
        y = y + 0.01 * np.std(y) * rng.standard_normal(y.size)
        t = 12.5 + np.arange(y.size) / LAB_FS
        rows = "\n".join(f"{t[i]:.6f},{y[i]:.9f},{counts[i]}" for i in range(y.size))
        p = tmp_path / f"{'sat' if saturate else 'lin'}-{m}.csv"
        p.write_text(f"# realisation {m + 1}, periodic design\ntime_s,force_N,stimulus\n"
                     + rows + "\n")
        paths.append(p)
    return paths


@pytest.mark.slow
def test_lab_csv_files_give_the_rig_s_verdicts(tmp_path, linear):
    from rig.io.inputs import read_lab_csv
    from rig.model.nonlinearity import Nonlinearity
    from rig.workflows.linearity import periodic_response_result

    verdicts = {}
    for saturate in (False, True):
        recs = [read_lab_csv(p, ke=KE66) for p in lab_realisations(tmp_path, saturate=saturate)]
        sp = bla.spectra_from_records([(r.force_N, r.stimulus_times_s) for r in recs],
                                      1.0 / recs[0].interval_s, LAB_T, LAB_P)
        verdicts[saturate] = bla.detect_nonlinear_distortion(
            bla.best_linear_approximation(sp))["detected"]
    # the rig's own recordings (1 % noise): linear, and with a saturating active state
    (sat,), _ = periodic_runs(LOAD, [Nonlinearity.from_paper_units(act_max=3.5)])
    rig_sat = periodic_response_result(add_noise(sat, 0.01, 3)).nonlinear_distortion
    from dataclasses import replace

    rec, design = linear
    rec = replace(rec, meta={**rec.meta, "periodic": design.layout.to_meta()})
    lin = periodic_response_result(add_noise(rec, 0.01, 3)).nonlinear_distortion
    assert verdicts == {False: lin["detected"], True: rig_sat["detected"]}
    assert verdicts == {False: False, True: True}


def test_a_lab_record_too_short_for_its_periods_is_refused(tmp_path):
    y = np.zeros(6000)
    with pytest.raises(ParameterError, match="realisation 2 has 4000 samples; one transient"):
        bla.spectra_from_records([(y, [0.1, 2.1, 4.1]), (y[:4000], [0.1, 2.1])], 1000.0,
                                 2.0, 2)
    with pytest.raises(ParameterError, match="allowed: >= 2"):
        bla.spectra_from_records([(y, [0.1])], 1000.0, 2.0, 2)

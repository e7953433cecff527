"""The exact sampled model of rig.identify against independent paths.

Golden values come from scipy.signal's partial fractions of the paper's
transfer function (rig.theory.closed_form.tf_G, Eq. 7) summed over the stimuli, or
from the closed form of a repeated pole, never from the engine itself.
"""

import math

import numpy as np
import pytest
import scipy.signal

from rig import Load, Muscle
from rig.theory import closed_form as cf
from rig.identify.methods.residual import Prepared, projected_residual
from rig.theory.sampled import (
    StimulusLayout,
    model_dft,
    muscle_state_space,
    second_order_state_space,
    simulate,
    stimulus_dft,
)
from rig.analysis.lpm import local_polynomial_response

STIFF_FAST = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
TABLE1 = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)
LOADS = [Load.from_paper_units(ke=20), Load.from_paper_units(ke=1000), Load.isometric(),
         Load.from_paper_units(ke=66, M=40), Load.from_paper_units(ke=66, M=1500),
         Load.from_paper_units(ke=66, D=2.0), Load.from_paper_units(ke=66, M=300, D=1.0)]


def residue_response(muscle, load, t):
    """h(t) (N per impulse) from scipy.signal.residue of Eq. (7); 0 for t <= 0."""
    num, den = cf.tf_G(muscle, load)
    r, p, _ = scipy.signal.residue(num, den)
    tt = np.clip(t, 0.0, None)
    h = np.real(np.sum(r[:, None] * np.exp(np.outer(p, tt)), axis=0))
    return np.where(t > 0, h, 0.0)


@pytest.mark.parametrize("muscle", [STIFF_FAST, TABLE1], ids=["stiff-fast", "table1"])
@pytest.mark.parametrize("load", LOADS, ids=lambda ld: str(ld.to_paper_units()))
def test_state_space_is_eq7(muscle, load):
    """c (sI - A)^-1 b equals Eq. (7) for every kind of load."""
    s = 2j * np.pi * np.array([0.0, 0.3, 3.0, 30.0, 300.0])
    G = muscle_state_space(muscle, load).transfer(s)
    # round-off of a 2x2 to 4x4 solve against polynomial evaluation
    np.testing.assert_allclose(G, cf.G(muscle, load, s), rtol=1e-12)


@pytest.mark.parametrize("load", LOADS, ids=lambda ld: str(ld.to_paper_units()))
def test_simulate_matches_partial_fractions_with_delay(load):
    """Lab-like stimuli on the sample clock, a fractional delay: engine == residue sum."""
    fs, n = 1000.0, 3000
    rng = np.random.default_rng(7)
    counts = rng.poisson(25.0 / fs, n)
    delay = 0.0023                     # 2.3 samples: a whole and a fractional part
    lay = StimulusLayout(n, 1 / fs, 1, np.repeat(np.arange(n), counts))
    y = simulate(muscle_state_space(TABLE1, load), lay, delay)
    h = residue_response(TABLE1, load, np.arange(n) / fs - delay)
    ref = np.convolve(counts, h)[:n]
    # partial fractions lose ~1e-13 to cancellation between residues; the engine is exact
    assert np.max(np.abs(y - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_simulate_off_grid_stimuli_and_block_offset():
    """Stimuli on a finer grid than the samples (a rig recording), sample offset included."""
    fs, n, sub = 500.0, 2000, 20
    dt = 1 / fs / sub
    rng = np.random.default_rng(3)
    pos = np.sort(rng.integers(0, n * sub, 60))
    load = Load.from_paper_units(ke=66, M=300)
    offset = 0.37e-3
    lay = StimulusLayout(n, 1 / fs, sub, pos, offset_s=offset)
    y = simulate(muscle_state_space(STIFF_FAST, load), lay, 0.0)
    t = np.arange(n) / fs + offset
    ref = sum(residue_response(STIFF_FAST, load, t - p * dt) for p in pos)
    assert np.max(np.abs(y - ref)) <= 1e-10 * np.max(np.abs(ref))   # as above


def test_repeated_rates_need_no_special_case():
    """alpha == beta exactly: h = G0 a**2 t exp(-a t) (the limit of Eq. 8's partial fractions)."""
    G0, a = 0.05, 30.0
    ss = second_order_state_space(G0, 2 * a, a * a)
    n, fs = 2000, 1000.0
    lay = StimulusLayout(n, 1 / fs, 1, np.array([0, 0, 700]))
    y = simulate(ss, lay, 0.0)
    t = np.arange(n) / fs

    def h(tt):
        return np.where(tt > 0, G0 * a * a * tt * np.exp(-a * np.clip(tt, 0, None)), 0.0)

    ref = 2 * h(t) + h(t - 0.7)
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(ref)           # round-off


def _cut_record(muscle, load, n, pre, seed, delay=0.0):
    """A record cut out of a longer train (not at rest at either end)."""
    fs = 1000.0
    rng = np.random.default_rng(seed)
    counts = rng.poisson(20.0 / fs, n + pre)
    pos = np.repeat(np.arange(n + pre), counts)
    h = residue_response(muscle, load, np.arange(n + pre) / fs - delay)
    y = scipy.signal.fftconvolve(counts.astype(float), h)
    inside = pos[pos >= pre] - pre
    return y[pre:pre + n], StimulusLayout(n, 1 / fs, 1, inside)


@pytest.mark.parametrize("load", [LOADS[0], LOADS[2], LOADS[4]],
                         ids=["ke20", "isometric", "1500g"])
def test_dft_identity_with_transient(load):
    """A record that starts and ends mid-train: Y - forced lies in the transient's span."""
    y, lay = _cut_record(TABLE1, load, 4000, 3000, seed=2, delay=0.0017)
    bins = np.arange(1, 2001)
    Y = np.fft.rfft(y - y.mean())[bins]
    pr = Prepared(lay, bins, Y, np.ones(bins.size), 2 * bins.size)
    res, xi = projected_residual(pr, muscle_state_space(TABLE1, load), 0.0017)
    # the residue path's round-off (1e-13 of the force) over 4000 samples
    assert np.linalg.norm(res) <= 1e-9 * np.linalg.norm(Y)
    # and the transient is not negligible: without it the residual is large
    md = model_dft(muscle_state_space(TABLE1, load), lay, 0.0017, bins)
    assert np.linalg.norm(Y - md.forced) > 1e-3 * np.linalg.norm(Y)


def test_time_method_residual_is_the_trace_residual():
    """Parseval: the all-bin, equal-weight residual equals the time-domain least squares
    of the trace with a free offset and a free initial state (computed here directly)."""
    load = Load.from_paper_units(ke=100)
    y, lay = _cut_record(STIFF_FAST, load, 3000, 2000, seed=4)
    y = y + 1e-3 * np.random.default_rng(5).standard_normal(y.size)
    trial = STIFF_FAST.replace(B=STIFF_FAST.B * 1.05)     # a model that does not fit exactly
    ss = muscle_state_space(trial, load)
    n = y.size
    forced = simulate(ss, lay, 0.0)
    empty = StimulusLayout(n, lay.interval_s, 1, np.array([], dtype=np.int64))
    free = [simulate(ss, empty, 0.0, x0=e) for e in np.eye(ss.n)]
    A = np.column_stack([np.ones(n)] + free)
    coef, *_ = np.linalg.lstsq(A, y - forced, rcond=None)
    ssr_time = float(np.sum((y - forced - A @ coef) ** 2))
    bins = np.arange(1, n // 2 + 1)
    scale = np.full(bins.size, math.sqrt(2.0 / n))
    scale[-1] = math.sqrt(1.0 / n)                        # n even: the Nyquist bin once
    pr = Prepared(lay, bins, np.fft.rfft(y)[bins], scale, 2 * bins.size - 1)
    res, _ = projected_residual(pr, ss, 0.0)
    # the free response over 3 s decays to exp(-13*3) ~ 1e-17: identical up to round-off
    assert float(res @ res) == pytest.approx(ssr_time, rel=1e-8)


def test_lpm_exact_on_a_record_not_at_rest():
    """Noise-free: the local polynomial estimate equals the sampled response."""
    load = Load.from_paper_units(ke=66)
    y, lay = _cut_record(TABLE1, load, 64000, 4000, seed=9, delay=0.002)
    bins = np.arange(1, 3201)                              # to 50 Hz
    Y = np.fft.rfft(y - y.mean())[bins]
    sp = local_polynomial_response(Y, stimulus_dft(lay, bins), bins, interval_s=1e-3,
                                   record_s=64.0)
    one = StimulusLayout(64000, 1e-3, 1, np.array([0]))
    H = 1e-3 * model_dft(muscle_state_space(TABLE1, load), one, 0.002, bins).forced
    band = sp.frequency_hz >= 0.5
    # the local quadratics' own error over 13 bins (0.2 Hz) of a response with
    # corners near 2 and 4 Hz; it grows toward DC, where the transient is largest
    assert np.max(np.abs(sp.H[band] / H[band] - 1.0)) < 1e-4
    assert np.min(sp.coherence) > 0.999999                # no noise: coherence 1


@pytest.mark.parametrize("sub", [1, 7, 50])
def test_group_dft_of_a_delay_is_the_direct_sum(sub):
    # the shift of the D = 0 FFT (rig.theory.stimulus_layout's module doc) against the
    # definition F[k, j] = sum over the stimuli at position j of exp(-2j pi k n_i / N),
    # summed stimulus by stimulus; stimuli before, inside and beyond the record, so some
    # move in and out with D, repeats included
    rng = np.random.default_rng(sub)
    N = 401
    pos = np.concatenate([rng.integers(-6 * sub, (N + 6) * sub, 120), [3 * sub, 3 * sub]])
    lay = StimulusLayout(N, 1e-3, sub, pos)
    bins = np.arange(2, 150)
    for D in (0, 1, sub - 1, sub, 5 * sub + 3, -1, -4 * sub - 2, 0):
        n, j = np.divmod(pos + D, sub)
        want = np.zeros((bins.size, sub), dtype=complex)
        for ni, ji in zip(n, j):
            if 0 <= ni < N:
                want[:, ji] += np.exp(-2j * np.pi * ((bins * ni) % N) / N)   # exact angle
        # round-off of the D = 0 FFT and of sums of ~120 unit phasors (a few 1e-14)
        assert np.abs(lay.group_dft(int(D), bins) - want).max() < 1e-12


@pytest.mark.parametrize("load", LOADS, ids=lambda ld: str(ld.to_paper_units()))
@pytest.mark.parametrize("sub, delay", [(1, 0.0023), (7, 0.00031)], ids=["lab", "sub-grid"])
def test_the_time_domain_recursion_is_the_dft_identity(load, sub, delay, monkeypatch):
    """simulate's modal recursion (rig.theory.modal) against its DFT form on the same
    layout: two algorithms of one exact map, with a start from a state too."""
    import rig.theory.sampled as sampled
    fs, n = 1000.0, 5000
    rng = np.random.default_rng(11)
    pos = np.sort(rng.integers(-50, n * sub, 90))
    lay = StimulusLayout(n, 1 / fs, sub, pos, offset_s=0.1e-3)
    ss = muscle_state_space(TABLE1, load)
    x0 = rng.standard_normal(ss.n) * np.abs(ss.b).max()
    time_domain = [simulate(ss, lay, delay), simulate(ss, lay, delay, x0=x0)]
    monkeypatch.setattr(sampled, "modal_response", lambda *a, **k: None)
    dft = [simulate(ss, lay, delay), simulate(ss, lay, delay, x0=x0)]
    for y, ref in zip(time_domain, dft):
        # both round-off (the DFT's padding decays to exp(-40)): 1e-11 of the force
        assert np.max(np.abs(y - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_the_modal_form_declines_nearly_repeated_rates():
    """alpha == beta: the eigenvectors are dependent; modal_response declines (None)
    and simulate takes the DFT form (test_repeated_rates_need_no_special_case)."""
    from rig.theory.modal import modal_response
    a = 30.0
    ss = second_order_state_space(0.05, 2 * a, a * a)
    assert modal_response(ss.A, ss.c, 1e-3, np.zeros((10, 2))) is None
    distinct = second_order_state_space(0.05, 50.0, 400.0)       # rates 10 and 40 1/s
    assert modal_response(distinct.A, distinct.c, 1e-3, np.zeros((10, 2))) is not None

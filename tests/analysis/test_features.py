"""Tests of rig.analysis.features: peak, time to peak and oscillation period of a twitch.

Golden values: the period is 2 pi/|Im p| of the complex pole pair of Eq. (7)
(rig.theory.closed_form.oscillation_period_s) or, for engine traces, of the engine's
own transition matrix (mujoco.mjd_transitionFD, an independent linearisation
of the compiled model); the peak and time to peak come from the residues of
Eq. (7) written out by hand here (y = sum r_k exp(p_k t), y' = 0 solved by
brentq). Muscles beyond the plantaris preset: the Table-1 means and a stiff
fast muscle; loads light (40 g), medium, heavy (1500 g), damped, overdamped,
elastic and isometric.
"""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np
import pytest
import scipy.optimize
import scipy.signal

from rig.theory import closed_form as cf
from rig.analysis import features as ft
from rig.errors import ParameterError
from rig.workflows.experiments import twitch_condition
from rig.model.builder import build
from rig.model.params import Load, Muscle, preset
from rig.engines import simulate

MUSCLES = {"plantaris": preset("plantaris"), "table1": preset("table1"),
           "stiff": Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)}
OSCILLATING = {"40g": dict(ke=66, M=40), "300g": dict(ke=66, M=300),
               "1500g": dict(ke=66, M=1500), "300g_D1": dict(ke=66, M=300, D=1)}
#: Loads whose twitch has only real poles (for the stiff muscle, M300 D10 has a
#: pair with damping ratio 0.9955: see test_near_critical_pair_shows_no_oscillation).
NOT_OSCILLATING = {"elastic66": dict(ke=66), "elastic1000": dict(ke=1000), "isometric": None,
                   "damped_D1": dict(ke=66, D=1), "overdamped_300g_D10": dict(ke=66, M=300, D=10)}
DTS = (2e-5, 1e-4)                          # default and coarse timestep, s


def _load(spec) -> Load:
    return Load.isometric() if spec is None else Load.from_paper_units(**spec)


ALL_LOADS = {**OSCILLATING, **NOT_OSCILLATING}


@functools.lru_cache(maxsize=None)
def closed_trace(mname: str, lname: str, dt: float = 1e-4):
    """(t, Eq. 7 twitch) over 1 s, cached: several tests read the same trace."""
    t = np.arange(0.0, 1.0, dt)
    return t, cf.twitch(MUSCLES[mname], _load(ALL_LOADS[lname]), t)


def hand_twitch(m: Muscle, ld: Load):
    """Eq. (7) by hand: (y(t), y'(t), poles) from the residues of G(s), SI; y and y'
    take scalars or arrays of t (s)."""
    if ld.is_isometric:                     # limit ke -> inf of Eq. (8)
        num, P = [m.ki * m.C], [m.B, m.kp + m.ki]
    else:
        num = [ld.ke * m.ki * m.C]
        P = [ld.M * m.B, ld.M * (m.ki + m.kp) + ld.D * m.B,
             ld.D * (m.ki + m.kp) + m.B * (m.ki + ld.ke),
             m.kp * m.ki + m.kp * ld.ke + m.ki * ld.ke]
    den = np.trim_zeros(np.polymul([1.0, m.beta], P), "f")
    r, p, _ = scipy.signal.residue(num, den)

    def y(t):
        return np.real(np.exp(np.multiply.outer(t, p)) @ r)

    def dy(t):
        return np.real(np.exp(np.multiply.outer(t, p)) @ (r * p))
    return y, dy, p


def hand_peak(m: Muscle, ld: Load) -> tuple[float, float]:
    """(time to peak s, peak N) of Eq. (7): the root of y' beside the grid maximum of |y|."""
    y, dy, _ = hand_twitch(m, ld)
    grid = np.linspace(1e-5, 1.0, 100001)
    i = int(np.argmax(np.abs(y(grid))))
    ts = scipy.optimize.brentq(dy, grid[i - 1], grid[i + 1], xtol=1e-15)
    return ts, float(y(ts))


def engine_period_s(m: Muscle, ld: Load, dt: float) -> float:
    """2 pi dt/|arg z| of the complex eigenvalue pair of the engine's step map."""
    rig = build(m, ld, dt=dt)
    data = mujoco.MjData(rig.model)
    nx = 2 * rig.model.nv + rig.model.na
    A = np.zeros((nx, nx))
    mujoco.mjd_transitionFD(rig.model, data, 1e-6, True, A, None, None, None)
    z = np.linalg.eigvals(A)
    z = z[np.abs(z.imag) > 1e-12]
    assert z.size == 2, z
    return float(2 * math.pi * dt / abs(np.angle(z[0])))


# --------------------------------------------------------------------------- closed form

@pytest.mark.parametrize("mname", MUSCLES)
@pytest.mark.parametrize("lname", OSCILLATING)
def test_closed_form_period_is_the_poles(mname, lname):
    m, ld = MUSCLES[mname], _load(OSCILLATING[lname])
    feats = ft.twitch_features(*closed_trace(mname, lname))
    # 1e-9: the closed-form twitch is a sum of four exponentials, which the matrix
    # pencil fits exactly; left are round-off of the expm propagation (~1e-13)
    assert feats["oscillation_period_s"] == pytest.approx(cf.oscillation_period_s(m, ld),
                                                          rel=1e-9)


@pytest.mark.parametrize("mname", MUSCLES)
@pytest.mark.parametrize("lname", list(OSCILLATING) + list(NOT_OSCILLATING))
def test_closed_form_peak_and_time_to_peak(mname, lname):
    m, ld = MUSCLES[mname], _load(ALL_LOADS[lname])
    dt = 1e-4
    feats = ft.twitch_features(*closed_trace(mname, lname, dt))
    ts, ys = hand_peak(m, ld)
    # dt/100: vertex of a parabola through three samples errs by O(dt^2 y'''/y''),
    # ~1e-7 s here; the low-pass passes these periods with gain 1 +- 1e-6
    assert feats["time_to_peak_s"] == pytest.approx(ts, abs=dt / 100)
    # 1e-6: the vertex value errs by O((omega dt)^3) ~ 1e-7 and the low-pass by 1e-6
    assert feats["peak"] == pytest.approx(ys, rel=1e-6)


@pytest.mark.parametrize("mname", ["plantaris", "table1"])
@pytest.mark.parametrize("lname", NOT_OSCILLATING)
def test_real_poles_give_no_period(mname, lname):
    m, ld = MUSCLES[mname], _load(NOT_OSCILLATING[lname])
    assert cf.oscillation_period_s(m, ld) is None            # all poles real
    assert ft.twitch_features(*closed_trace(mname, lname))["oscillation_period_s"] is None


def test_near_critical_pair_shows_no_oscillation():
    """Stiff muscle, 300 g with D = 10 g*s/mm: the poles have a complex pair, but with
    damping ratio 0.9955 it decays by exp(-2 pi zeta/sqrt(1 - zeta^2)) = e^-66 per cycle,
    so no extremum of the twitch can show it: the trace reports no period."""
    m, ld = MUSCLES["stiff"], _load(NOT_OSCILLATING["overdamped_300g_D10"])
    p = cf.poles(m, ld)
    pair = p[p.imag > 0]
    zeta = float(-pair.real[0] / abs(pair[0]))
    assert zeta > 0.99 and 2 * math.pi * zeta / math.sqrt(1 - zeta ** 2) > 60
    trace = closed_trace("stiff", "overdamped_300g_D10")
    assert ft.twitch_features(*trace)["oscillation_period_s"] is None


def test_table1_1500g_extrema_are_tilted_but_the_period_is_not():
    """The issue's case: Table-1 mean muscle, 1500 g on 66 g/mm. The closed-form twitch
    has maxima at 86, 249 and 411 ms; their spacing is ~5 % short of 2 pi/|Im p| and that
    of the minima ~5 % long (the decaying active state tilts them), so no extremum
    spacing gets within 1 %; the trace's pole pair does."""
    m, ld = MUSCLES["table1"], _load(OSCILLATING["1500g"])
    y, dy, _ = hand_twitch(m, ld)
    grid = np.linspace(1e-4, 0.6, 60001)
    d = dy(grid)
    roots = [scipy.optimize.brentq(dy, grid[i], grid[i + 1], xtol=1e-15)
             for i in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))]
    maxima = [r for r in roots if y(r + 1e-4) < y(r)]
    minima = [r for r in roots if y(r + 1e-4) > y(r)]
    T = cf.oscillation_period_s(m, ld)
    # the numbers, to the 0.5 ms they are quoted to
    np.testing.assert_allclose(1e3 * np.array(maxima[:3]), [86.0, 249.0, 411.0], atol=0.5)
    assert np.all(np.diff(maxima[:3]) / T < 0.97)            # 163.5, 161.9 ms vs 170.8 ms
    assert np.all(np.diff(minima[:2]) / T > 1.03)            # 179.3 ms
    t = np.arange(0.0, 1.0, 2e-5)
    feats = ft.twitch_features(t, cf.twitch(m, ld, t))
    # 1e-9: as in test_closed_form_period_is_the_poles
    assert feats["oscillation_period_s"] == pytest.approx(T, rel=1e-9)
    assert feats["time_to_peak_s"] == pytest.approx(maxima[0], abs=2e-7)   # dt/100


# --------------------------------------------------------------------------- engine traces

@pytest.fixture(scope="module")
def engine():
    """Engine twitches of every muscle x load x dt, simulated in one parallel call: 1 s
    (the default twitch record) where the twitch oscillates, 0.5 s where it cannot."""
    keys, conds = [], []
    for mname, m in MUSCLES.items():
        for lname, spec in ALL_LOADS.items():
            for dt in DTS:
                keys.append((mname, lname, dt))
                conds.append(twitch_condition(m, _load(spec), dt=dt,
                                              duration_s=1.0 if lname in OSCILLATING else 0.5))
    recs = simulate(conds)
    out = {}
    for k, r in zip(keys, recs):
        out[k] = (r, ft.twitch_features(r.time_s, r.g_N))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("mname", MUSCLES)
@pytest.mark.parametrize("lname", OSCILLATING)
def test_engine_period(engine, mname, lname, dt):
    m, ld = MUSCLES[mname], _load(OSCILLATING[lname])
    _, feats = engine[(mname, lname, dt)]
    got = feats["oscillation_period_s"]
    # 1e-6: the engine is linear, so its trace is a sum of powers of its step map's
    # eigenvalues, which the pencil fits exactly; the finite-difference step map
    # (eps 1e-6) carries ~1e-10 in its entries, ~1e-7 in an eigenvalue angle of ~1e-3
    assert got == pytest.approx(engine_period_s(m, ld, dt), rel=1e-6)
    p = cf.poles(m, ld)
    pair = p[p.imag > 0][0]
    # |p| dt/2: a first-order integrator's step map differs from exp(p dt) by
    # p^2 dt^2/2, which moves the pole by p * (p dt/2) (0.2-1.9 % at dt = 1e-4, far
    # below the 5 % tilt of the extrema spacing)
    assert got == pytest.approx(cf.oscillation_period_s(m, ld), rel=abs(pair) * dt / 2)


@pytest.mark.slow
@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("mname", MUSCLES)
@pytest.mark.parametrize("lname", NOT_OSCILLATING)
def test_engine_no_period(engine, mname, lname, dt):
    rec, feats = engine[(mname, lname, dt)]
    assert feats["oscillation_period_s"] is None
    if lname.startswith("elastic") and dt == 1e-4:
        # the trace does ring: the node mass's 6-sample mode, measured by the
        # detector y[n] - (y[n-3] + y[n+3])/2 (gain 2 at 6 samples per period, ~0 on
        # the smooth twitch), is above 0.1 % of the peak
        y = rec.g_N
        ring = np.max(np.abs(y[3:-3] - 0.5 * (y[:-6] + y[6:]))) / 2
        assert ring > 1e-3 * np.max(np.abs(y))


@pytest.mark.slow
@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("mname", MUSCLES)
@pytest.mark.parametrize("lname", list(OSCILLATING) + list(NOT_OSCILLATING))
def test_engine_peak_and_time_to_peak(engine, mname, lname, dt):
    m, ld = MUSCLES[mname], _load(ALL_LOADS[lname])
    _, feats = engine[(mname, lname, dt)]
    ts, ys = hand_peak(m, ld)
    # one step: the first-order integrator shifts the twitch by a fraction of a step
    # (up to 0.7 dt here); the node-mass ringing put a raw-sample vertex 1.7 steps off
    assert feats["time_to_peak_s"] == pytest.approx(ts, abs=dt)
    # 0.5 %: the verify matrix's twitch tolerance, which the integration error meets
    # (<= 0.36 % at dt = 1e-4); the ringing alone is up to 1.6 % of the peak there
    assert feats["peak"] == pytest.approx(ys, rel=5e-3)


# --------------------------------------------------------------------------- pieces

def test_matrix_pencil_recovers_poles_and_amplitudes():
    h = 1e-3
    poles = np.array([-13.0, -40.0, -15.0 + 120.0j, -15.0 - 120.0j])
    amps = np.array([1.0, -0.7, 0.3 - 0.2j, 0.3 + 0.2j])
    n = np.arange(300)
    x = np.real(np.exp(np.outer(n * h, poles)) @ amps)
    p, a = ft.matrix_pencil_poles(x, h)
    order = np.argsort(p.imag + 1e-3 * p.real)
    want = np.argsort(poles.imag + 1e-3 * poles.real)
    # 1e-9: exact for a sum of exponentials up to round-off in the SVD and eig
    np.testing.assert_allclose(p[order], poles[want], rtol=1e-9)
    np.testing.assert_allclose(a[order], amps[want], rtol=1e-7)   # least squares, same data


def test_lowpass_stops_the_node_ringing_and_passes_the_twitch():
    for h in (2e-5, 1e-4, 1e-3):
        k = ft.lowpass_kernel(h, 1e-3)
        w, H = scipy.signal.freqz(k, worN=[math.pi / 3, 2 * math.pi * h / 0.015])
        assert abs(H[0]) < 1e-6                   # 6 samples per period: the design's 120 dB
        assert abs(abs(H[1]) - 1) < 2e-6          # a 15 ms period: 1 +- the design's 1e-6
        assert k.size % 2 == 1 and math.isclose(k.sum(), 1.0, rel_tol=1e-12)


def test_closed_form_reexports_twitch_features():
    assert cf.twitch_features is ft.twitch_features


@pytest.mark.parametrize("t, y, match", [
    (np.arange(5.0), np.zeros(4), "equal length"),
    (np.array([0.0, 1.0]), np.zeros(2), "equal length"),
    (np.array([0.0, 1.0, 3.0, 4.0]), np.zeros(4), "uniformly spaced"),
    (np.arange(4.0)[::-1], np.zeros(4), "uniformly spaced"),
    (np.arange(4.0), np.array([0.0, np.nan, 1.0, 0.0]), "finite"),
])
def test_bad_traces_raise(t, y, match):
    with pytest.raises(ParameterError, match=match):
        ft.twitch_features(t, y)


def test_bad_min_period_raises():
    with pytest.raises(ParameterError, match="min_period_s"):
        ft.twitch_features(np.arange(10.0), np.ones(10), min_period_s=0.0)

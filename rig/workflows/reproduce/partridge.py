"""Partridge's experiment: a weak spring with masses over a factor >= 28 (Eqs. 18-22).

Low-frequency movement amplitude: mean |X| (H1 of the muscle length x) over
(0, 0.2] Hz, where the closed form is within 0.2 % of X(0) (Eq. 18) for every
mass; the muscle's force F: mean |F| over 1-3 Hz, above the zero of Eq. (21)
at sqrt(ke/M). High-frequency slopes of log|G|, log|F| against log f over a
band chosen from the recordings themselves (:func:`slope_band_hz`): the
lowest candidate band over which the measured log-log slopes of the heaviest
mass have settled, so that nothing here uses the simulated muscle's
parameters. The closed form is only put beside the estimates.

Results in the paper's units (mm*s and g*s per impulse, Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.theory import closed_form as cf
from rig.model import units
from rig.errors import ParameterError
from rig.model.params import Muscle
from rig.analysis.spectra import FrequencyResponse, estimate_frequency_response_full_record
from rig.workflows.reproduce.common import mass_key as _key
from rig.workflows.reproduce.protocol import Protocol

#: Low-frequency bands, Hz (see the module docstring).
PARTRIDGE_X_BAND_HZ = (0.0, 0.2)
PARTRIDGE_F_BAND_HZ = (1.0, 3.0)
#: High-frequency band: upper edge (the estimator's f_max, well below the
#: 500 Hz Nyquist frequency of the 1 kHz log) and candidate lower edges, Hz.
SLOPE_F_HI_HZ = 200.0
SLOPE_F_LO_CANDIDATES_HZ = (20.0, 30.0, 50.0, 80.0, 100.0)
#: A band has settled when the slopes of its half-octave sub-bands spread by
#: at most this (for |G| and for |F|): the curve is then a straight line in
#: log-log to within what the checks resolve (their tolerance is 0.2), and
#: the band's slope is its asymptote (Eqs. 19, 22) to about this much.
SLOPE_SETTLED_SPREAD = 0.05
#: Sub-band width, as a frequency ratio (half an octave).
SLOPE_SUBBAND_RATIO = math.sqrt(2.0)
#: Fewest estimate frequencies per sub-band for its slope to count.
SLOPE_SUBBAND_MIN_POINTS = 3


@dataclass(frozen=True)
class SlopeBand:
    """The high-frequency band chosen from the recordings.

    Attributes
    ----------
    f_lo_hz, f_hi_hz : float
        Band edges, Hz.
    settled : bool
        Whether the sub-band slopes spread by at most ``SLOPE_SETTLED_SPREAD``
        there; False means no candidate settled and the highest was taken.
    spread_G, spread_F : float
        Largest minus smallest half-octave slope of |G| and |F| over the band
        (nan where a sub-band held too few frequencies).
    """

    f_lo_hz: float
    f_hi_hz: float
    settled: bool
    spread_G: float
    spread_F: float

    @property
    def band(self) -> tuple:
        """``(f_lo_hz, f_hi_hz)``."""
        return self.f_lo_hz, self.f_hi_hz


def _estimate(rec, y, nb: int = 1) -> FrequencyResponse:
    return estimate_frequency_response_full_record(
        rec.stimulus_times_s, y, rec.sample_rate_hz, average_steps=rec.meta["average_steps"],
        step_s=rec.meta["dt_s"], bins_per_band=nb, f_max_hz=SLOPE_F_HI_HZ)


def _band_mean(f, v, band):
    sel = (f > band[0]) & (f <= band[1])
    if not sel.any():
        raise ParameterError(f"band {band} Hz holds no frequency of the estimate; allowed: a "
                             "longer record")
    return float(np.mean(v[sel]))


def _log_slope(f, v, f_lo, f_hi):
    sel = (f >= f_lo) & (f <= f_hi) & (v > 0)
    return float(np.polyfit(np.log(f[sel]), np.log(v[sel]), 1)[0])


def subband_slopes(frequency_hz, gain, f_lo_hz: float, f_hi_hz: float) -> np.ndarray:
    """Log-log slopes of ``gain`` over consecutive half-octave sub-bands of [f_lo, f_hi].

    The band is cut into round(log(f_hi/f_lo)/log(sqrt 2)) (at least 2) equal
    sub-bands in log f; a sub-band with fewer than 3 positive gains gives nan.
    """
    f = np.asarray(frequency_hz, dtype=float)
    g = np.asarray(gain, dtype=float)
    n = max(2, int(round(math.log(f_hi_hz / f_lo_hz) / math.log(SLOPE_SUBBAND_RATIO))))
    edges = np.geomspace(f_lo_hz, f_hi_hz, n + 1)
    out = np.full(n, math.nan)
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        sel = (f >= a) & (f <= b) & (g > 0)
        if np.count_nonzero(sel) >= SLOPE_SUBBAND_MIN_POINTS:
            out[i] = np.polyfit(np.log(f[sel]), np.log(g[sel]), 1)[0]
    return out


def slope_band_hz(frequency_hz, gain_G, gain_F, candidates=SLOPE_F_LO_CANDIDATES_HZ,
                  f_hi_hz: float = SLOPE_F_HI_HZ,
                  max_spread: float = SLOPE_SETTLED_SPREAD) -> SlopeBand:
    """The lowest candidate band (f_lo, f_hi) over which measured slopes have settled.

    Parameters
    ----------
    frequency_hz : 1-D array, Hz
        Frequencies of the estimates.
    gain_G, gain_F : 1-D arrays
        Estimated |G| and |F| at those frequencies (any one unit each).
    candidates : tuple of float
        Lower edges to try, Hz, ascending.
    f_hi_hz : float
        Upper edge, Hz.
    max_spread : float
        Largest allowed spread of the half-octave slopes (:func:`subband_slopes`)
        of |G| and of |F| over the band.

    Returns
    -------
    SlopeBand
        The lowest settled candidate; the highest candidate with
        ``settled = False`` when none settles. Only the estimates are used:
        where the log-log curve becomes straight is read off the data, not
        off the muscle's poles, and the slope it then has is not looked at,
        so Eqs. (19) and (22) are tested, not assumed.
    """
    spreads = []
    for lo in candidates:
        sG = subband_slopes(frequency_hz, gain_G, lo, f_hi_hz)
        sF = subband_slopes(frequency_hz, gain_F, lo, f_hi_hz)
        spread = (float(np.ptp(sG)), float(np.ptp(sF)))        # nan if a sub-band is empty
        spreads.append(spread)
        if spread[0] <= max_spread and spread[1] <= max_spread:
            return SlopeBand(float(lo), float(f_hi_hz), True, *spread)
    return SlopeBand(float(candidates[-1]), float(f_hi_hz), False, *spreads[-1])


def analyse_partridge(muscle: Muscle, protocol: Protocol, recs, *, estimate=None) -> dict:
    """Eqs. (18), (19), (21), (22) from the weak-spring, varied-mass recordings.

    ``muscle`` (the truth) only gives the closed-form values put beside the
    estimates; the slope band comes from the recordings (:func:`slope_band_hz`).
    ``estimate(rec, y)``: the estimator of each signal's response (default the
    full record, one bin per estimate, up to ``SLOPE_F_HI_HZ``; a variant's
    reproduction passes one that copes with records not at rest,
    rig.workflows.reproduce.estimate.signal_response).
    """
    est_fn = _estimate if estimate is None else estimate
    est = [(est_fn(r, r.x_m), est_fn(r, r.f_N), est_fn(r, r.g_N)) for r in recs]
    _, eF_heavy, eG_heavy = est[int(np.argmax(protocol.partridge_masses_g))]
    chosen = slope_band_hz(eG_heavy.frequency_hz, np.abs(eG_heavy.H), np.abs(eF_heavy.H))
    band = chosen.band
    per = {}
    for m, rec, (eX, eF, eG) in zip(protocol.partridge_masses_g, recs, est):
        f = eX.frequency_hz
        s = 2j * np.pi * f
        X_cf, F_cf, G_cf = (np.abs(cf.X(muscle, rec.load, s)), np.abs(cf.F(muscle, rec.load, s)),
                            np.abs(cf.G(muscle, rec.load, s)))
        per[_key(m)] = {
            "low_freq_X_mm_s_per_impulse": 1e3 * _band_mean(f, np.abs(eX.H), PARTRIDGE_X_BAND_HZ),
            "low_freq_X_closed_form_mm_s_per_impulse": 1e3 * _band_mean(f, X_cf,
                                                                        PARTRIDGE_X_BAND_HZ),
            "X0_closed_form_mm_s_per_impulse": 1e3 * abs(float(cf.X(muscle, rec.load, 0.0).real)),
            "low_freq_F_g_s_per_impulse": units.force_from_si(
                _band_mean(f, np.abs(eF.H), PARTRIDGE_F_BAND_HZ)),
            "low_freq_F_closed_form_g_s_per_impulse": units.force_from_si(
                _band_mean(f, F_cf, PARTRIDGE_F_BAND_HZ)),
            "slope_G": _log_slope(f, np.abs(eG.H), *band),
            "slope_G_closed_form": _log_slope(f, G_cf, *band),
            "slope_F": _log_slope(f, np.abs(eF.H), *band),
            "slope_F_closed_form": _log_slope(f, F_cf, *band),
            "curves": {"frequency_hz": f.tolist(),
                       "X_sim_mm_s": (1e3 * np.abs(eX.H)).tolist(),
                       "F_sim_g_s": [units.force_from_si(v) for v in np.abs(eF.H)],
                       "G_sim_g_s": [units.force_from_si(v) for v in np.abs(eG.H)],
                       "X_closed_form_mm_s": (1e3 * X_cf).tolist(),
                       "F_closed_form_g_s": [units.force_from_si(v) for v in F_cf],
                       "G_closed_form_g_s": [units.force_from_si(v) for v in G_cf]},
        }
    keys = [_key(m) for m in protocol.partridge_masses_g]
    lo, hi = keys[int(np.argmin(protocol.partridge_masses_g))], keys[int(np.argmax(
        protocol.partridge_masses_g))]
    ratio = per[hi]["low_freq_X_mm_s_per_impulse"] / per[lo]["low_freq_X_mm_s_per_impulse"]
    ratio_cf = (per[hi]["low_freq_X_closed_form_mm_s_per_impulse"]
                / per[lo]["low_freq_X_closed_form_mm_s_per_impulse"])
    Fs = [per[k]["low_freq_F_g_s_per_impulse"] for k in keys]
    return {
        "ke_g_per_mm": protocol.partridge_ke_g_per_mm,
        "masses_g": list(protocol.partridge_masses_g),
        "mass_ratio": max(protocol.partridge_masses_g) / min(protocol.partridge_masses_g),
        "x_band_hz": list(PARTRIDGE_X_BAND_HZ), "f_band_hz": list(PARTRIDGE_F_BAND_HZ),
        "low_freq_amplitude_ratio": ratio,
        "low_freq_amplitude_ratio_closed_form": ratio_cf,
        "low_freq_amplitude_ratio_eq18": 1.0,
        "low_freq_F_ratio": Fs[keys.index(hi)] / Fs[keys.index(lo)],
        "low_freq_F_ratio_closed_form": (per[hi]["low_freq_F_closed_form_g_s_per_impulse"]
                                         / per[lo]["low_freq_F_closed_form_g_s_per_impulse"]),
        "low_freq_F_grows_with_mass": bool(all(b > a for a, b in zip(Fs, Fs[1:]))),
        "slope_band_hz": list(band), "slope_mass_g": float(max(protocol.partridge_masses_g)),
        "slope_band_settled": chosen.settled,
        "slope_band_spread": {q: (None if math.isnan(v) else v)
                              for q, v in (("G", chosen.spread_G), ("F", chosen.spread_F))},
        "slope_band_rule": (f"lowest lower edge of {list(SLOPE_F_LO_CANDIDATES_HZ)} Hz (upper "
                            f"edge {SLOPE_F_HI_HZ:g} Hz) over which the half-octave slopes of "
                            f"the heaviest mass's estimated |G| and |F| spread by <= "
                            f"{SLOPE_SETTLED_SPREAD:g}; from the recordings only"),
        "slope_G": per[hi]["slope_G"], "slope_G_closed_form": per[hi]["slope_G_closed_form"],
        "slope_G_eq19": -4.0,
        "slope_F": per[hi]["slope_F"], "slope_F_closed_form": per[hi]["slope_F_closed_form"],
        "slope_F_eq22": -2.0,
        "per_mass": per,
    }

"""Figs. 4-5: gain curves and twitches for 40, 300 and 1500 g on ke = 66 g/mm.

Fig. 4: the resonance peak is the most prominent local maximum (f > 0.5 Hz)
of the lightly smoothed estimated gain, refined by a parabola in log-log;
None where there is none. Fig. 5: the damped-oscillation period measured on
the simulated twitch (:func:`rig.analysis.features.twitch_features`: 2 pi/|Im p| of
the damped pole pair fitted to the trace, None where the trace does not
oscillate). The closed form's peak and period stand beside them.

Results in the paper's units (Hz, ms, g*s/impulse, g).
"""

from __future__ import annotations

import math

import numpy as np

from rig.theory import closed_form as cf
from rig.model import units
from rig.workflows.experiments import ResponseResult, TwitchResult
from rig.model.params import Muscle
from rig.workflows.reproduce.common import mass_key as _key
from rig.workflows.reproduce.common import rel as _rel
from rig.workflows.reproduce.paper import PAPER_FIG4, PAPER_FIG4_HZ, PAPER_FIG5_MS
from rig.workflows.reproduce.protocol import FIG4_KE_G_PER_MM, FIG4_MASSES_G

#: Peak search: frequencies above this, Hz; a local maximum counts when it
#: rises this fraction above the lowest gain before it (0.1 %: ten times the
#: estimate's gain error, far below the 40 g peak's prominence).
PEAK_F_MIN_HZ = 0.5
PEAK_F_MAX_HZ = 100.0
PEAK_MIN_PROMINENCE = 1e-3


def _parabola_vertex(x, y, i):
    if i <= 0 or i >= len(y) - 1:
        return x[i], y[i]
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    curv = y0 - 2 * y1 + y2
    if curv >= 0:
        return x[i], y1
    d = 0.5 * (y0 - y2) / curv
    # non-uniform x (band centres): interpolate the offset linearly
    xv = x[i] + d * (x[i + 1] - x[i]) if d >= 0 else x[i] + d * (x[i] - x[i - 1])
    return xv, y1 - 0.25 * (y0 - y2) * d


def gain_peak_hz(frequency_hz, gain, f_min_hz: float = PEAK_F_MIN_HZ,
                 f_max_hz: float = PEAK_F_MAX_HZ,
                 min_prominence: float = PEAK_MIN_PROMINENCE) -> float | None:
    """Resonance peak of an estimated gain curve, Hz, or None.

    The log gain is smoothed by a 3-point moving average; among its local
    maxima above ``f_min_hz`` the one rising most above the lowest gain
    before it is taken if that rise exceeds ``min_prominence`` (fraction);
    a parabola through log gain against log f refines it.
    """
    f = np.asarray(frequency_hz, dtype=float)
    g = np.asarray(gain, dtype=float)
    keep = (f >= f_min_hz) & (f <= f_max_hz) & (g > 0)
    f, lg = f[keep], np.log(g[keep])
    if f.size < 5:
        return None
    s = lg.copy()
    s[1:-1] = (lg[:-2] + lg[1:-1] + lg[2:]) / 3.0
    best, best_prom = None, min_prominence
    for i in range(1, s.size - 1):
        if s[i] > s[i - 1] and s[i] >= s[i + 1]:
            prom = math.exp(s[i] - s[:i].min()) - 1.0
            if prom > best_prom:
                best, best_prom = i, prom
    if best is None:
        return None
    i = best - 1 + int(np.argmax(lg[best - 1:best + 2]))   # the raw maximum near it
    xv, _ = _parabola_vertex(np.log(f), lg, i)
    return float(math.exp(xv))


def analyse_fig4(muscle: Muscle, fig4: list[ResponseResult]) -> dict:
    """Gain peaks of the Fig. 4 responses beside the closed form's and the paper's."""
    out = {"ke_g_per_mm": FIG4_KE_G_PER_MM, "masses_g": list(FIG4_MASSES_G), "peak_hz": {},
           "peak_closed_form_hz": {}, "peak_rel_error": {}, "damped_natural_frequency_hz": {},
           "peak_paper": PAPER_FIG4, "peak_paper_hz": PAPER_FIG4_HZ,
           "max_gain_rel_error_0p5_50_hz": {}, "curves": {}}
    for m, r in zip(FIG4_MASSES_G, fig4):
        key = _key(m)
        e = r.estimate
        pk = gain_peak_hz(e.frequency_hz, np.abs(e.H))
        pk_cf = cf.resonance_peak_hz(muscle, r.recording.load)
        p = cf.poles(muscle, r.recording.load)
        im = np.abs(p.imag)
        out["peak_hz"][key] = pk
        out["peak_closed_form_hz"][key] = pk_cf
        out["peak_rel_error"][key] = _rel(pk, pk_cf)
        out["damped_natural_frequency_hz"][key] = (float(im.max() / (2 * math.pi))
                                                   if im.max() > 1e-9 else None)
        out["max_gain_rel_error_0p5_50_hz"][key] = r.errors()["max_gain_rel_error"]
        keep = (e.frequency_hz > 0) & (e.frequency_hz <= 100.0)
        f = e.frequency_hz[keep]
        fl = np.geomspace(0.1, 100.0, 300)
        out["curves"][key] = {
            "frequency_hz": f.tolist(),
            "gain_sim_g_s_per_impulse": [units.force_from_si(v) for v in np.abs(e.H[keep])],
            "frequency_closed_form_hz": fl.tolist(),
            "gain_closed_form_g_s_per_impulse": [
                units.force_from_si(v) for v in np.abs(cf.G(muscle, r.recording.load,
                                                             2j * np.pi * fl))]}
    out["note"] = ("a peak is a local maximum of |G|; where the closed form has none (300 g "
                   "with beta below about 33 1/s: only a shoulder) the damped natural "
                   "frequency |Im p|/2pi of the complex pole pair is the 'resonance' the paper "
                   "quotes")
    return out


def analyse_fig5(twitches: list[TwitchResult]) -> dict:
    """Oscillation periods of the Fig. 5 twitches beside 2 pi/|Im p| and the paper's."""
    out = {"ke_g_per_mm": FIG4_KE_G_PER_MM, "period_ms": {}, "period_closed_form_ms": {},
           "period_rel_error": {}, "period_paper_ms": PAPER_FIG5_MS, "max_rel_error_vs_closed_form":
           {}, "traces": {}}
    for m, t in zip(FIG4_MASSES_G, twitches):
        key = _key(m)
        per = t.oscillation_period_s
        per_cf = t.oscillation_period_closed_form_s
        out["period_ms"][key] = None if per is None else 1e3 * per
        out["period_closed_form_ms"][key] = None if per_cf is None else 1e3 * per_cf
        out["period_rel_error"][key] = _rel(per, per_cf)
        out["max_rel_error_vs_closed_form"][key] = t.max_rel_error
        r = t.recording
        every = max(1, int(round(1e-3 / r.sample_interval_s)))   # 1 ms for the figure
        out["traces"][key] = {
            "time_ms": (1e3 * r.time_s[::every]).tolist(),
            "force_sim_g": [units.force_from_si(v) for v in r.g_N[::every]],
            "force_closed_form_g": [units.force_from_si(v) for v in t.force_closed_form_N[::every]]}
    return out

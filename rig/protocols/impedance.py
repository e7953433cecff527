"""The muscle's dynamic stiffness from a small random length perturbation on the lever.

The perturbation (:func:`multisine`): a random-phase multisine of period P
(``period_s``), equal amplitudes on every DFT bin k/P inside ``band_hz``, phases
uniform from ``numpy.random.default_rng((seed, 22))``, scaled to the rms
``rms_m``; periodic, so one period is an exact DFT segment and there is no
leakage. The lever (length mode, :mod:`rig.protocols.lever_run`) imposes it
for whole settling periods (:func:`settling_periods`: 15 time constants of the
slowest transient, 1/alpha_iso at rest, 1/min(alpha_iso, beta) with stimuli,
whose force (a tetanus's rise, tens of N) dwarfs a small perturbation's) that
are discarded, and ``duration_s`` more, which are analysed.

Conditions:

* at rest (no stimulus);
* ``active=True``: a tetanus at ``rate_hz`` from t = 0 all through
  (floor(f T) pulses at k/f); its force is periodic at the rate, so rate * P must
  be a whole number and the bins at its harmonics are not excited;
* ``rate_hz`` without ``active``: a Poisson train (rig.model.stimulus.poisson_train,
  seed ``seed``; the perturbation's phases come from a different stream), as
  ``rig response``'s, independent of the perturbation.

Estimate: the project's Welch H1 (rig.analysis.spectra.estimate_frequency_response)
from the length x (m) to the transducer force F (N) at the step rate, one
period per segment, boxcar window, no overlap, at the excited bins only. With
stimuli the force has two inputs, F = Hx X + Hu U; H1 = S_xF/S_xx uses the
length's cross-spectrum, so the stimuli (independent of x) act as output noise:
they lower the coherence, not the estimate's mean (Bendat & Piersol).

The closed form beside it: Hx(i w) = ki (B i w + kp)/(B i w + kp + ki)
(rig.theory.lever, Eq. 1 with x imposed). The fit (:mod:`rig.protocols.hx_fit`)
of ki, kp, B by weighted least squares on the complex estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rig.analysis.spectra import estimate_frequency_response
from rig.errors import ParameterError, check_range
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Muscle
from rig.model.stimulus import poisson_train
from rig.protocols.hx_fit import HxFit, fit_hx, step_error_bound
from rig.protocols.lever_run import check_variants, run_lever
from rig.protocols.lever_servo import check_bandwidth
from rig.protocols.trains import check_rate, train_times
from rig.theory.closed_form import alpha_isometric
from rig.theory.lever import Hx

__all__ = ["ImpedanceResult", "impedance", "multisine", "excited_bins"]

#: Default period of the multisine (and the frequency resolution 1/P), s.
PERIOD_S = 1.0
#: Phase stream of the perturbation: default_rng((seed, PHASE_STREAM)).
PHASE_STREAM = 22
#: The settling time holds this many time constants of the slowest transient (e^-15 = 3e-7).
SETTLE_TIME_CONSTANTS = 15.0


def settling_periods(muscle: Muscle, period_s: float, *, stimulated: bool) -> int:
    """Whole periods (>= 1) covering 15/alpha_iso at rest, 15/min(alpha_iso, beta) stimulated."""
    rate = alpha_isometric(muscle) if not stimulated else min(alpha_isometric(muscle),
                                                               muscle.beta)
    return max(1, math.ceil(SETTLE_TIME_CONSTANTS / rate / period_s - 1e-9))


def excited_bins(band_hz, period_s: float, dt: float, skip_rate_hz: float | None = None):
    """DFT bins k (frequency k/P) inside ``band_hz`` (Hz), less the harmonics of ``skip_rate_hz``."""
    try:
        lo, hi = (float(b) for b in band_hz)
    except (TypeError, ValueError):
        raise ParameterError(f"band_hz = {band_hz!r} is not (low, high) in Hz",
                             arguments=("band_hz",)) from None
    nyq = 0.5 / dt
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi <= nyq / 10.0):
        raise ParameterError(f"band_hz = ({lo:g}, {hi:g}) Hz is out of range; allowed: 0 < low "
                             f"< high <= {nyq / 10.0:g} Hz (a tenth of the step's Nyquist "
                             "1/(2 dt))", arguments=("band_hz",))
    k = np.arange(math.ceil(lo * period_s - 1e-9), math.floor(hi * period_s + 1e-9) + 1)
    k = k[k >= 1]
    if skip_rate_hz is not None:
        per = int(round(skip_rate_hz * period_s))           # the rate's harmonics: bins m*per
        k = k[k % per != 0]
    if k.size < 2:
        raise ParameterError(f"band_hz = ({lo:g}, {hi:g}) Hz holds {k.size} excited bin(s) at "
                             f"period_s = {period_s:g} s (bins k/period_s); allowed: a band "
                             "with >= 2 (the fit has 3 parameters)",
                             arguments=("band_hz", "period_s"))
    return k


def multisine(rms_m: float, bins, period_s: float, n_steps: int, dt: float,
              seed: int) -> np.ndarray:
    """x_k = sum_j A cos(2 pi k_j t/P + phi_j) at t = k dt, rms ``rms_m`` (m)."""
    rng = np.random.default_rng((seed, PHASE_STREAM))
    phi = rng.uniform(0.0, 2.0 * math.pi, np.size(bins))
    amp = rms_m * math.sqrt(2.0 / np.size(bins))          # each cosine's rms is A/sqrt(2)
    t = np.arange(n_steps) * dt
    x = np.zeros(n_steps)
    for k, p in zip(bins, phi):
        x += amp * np.cos(2.0 * math.pi * k * t / period_s + p)
    return x


@dataclass(frozen=True, eq=False)
class ImpedanceResult:
    """Dynamic stiffness per excited frequency (SI; the JSON in mN/mm = N/m).

    Attributes
    ----------
    frequency_hz : numpy.ndarray
        Excited bins, Hz.
    H : numpy.ndarray
        The H1 estimate, complex, N/m.
    coherence : numpy.ndarray
    H_sd : numpy.ndarray
        The estimate's random error, |H| eps (Bendat & Piersol), N/m, per real component.
    Hx_closed : numpy.ndarray
        Hx(2 pi i f) of the muscle's parameters, N/m.
    fit : HxFit
    rms_m, period_s, dt : float
    periods, settling_periods : int
        Analysed and discarded periods.
    band_hz : (float, float)
    stimulus : str
        "none", "tetanus" or "poisson".
    rate_hz : float or None
    seed : int
    run : LengthProgramResult
    nonlinearity : Nonlinearity
    muscle : Muscle
        The parameters the perturbation ran with (SI).
    lever_bandwidth_hz : float or None
        The lever's servo bandwidth, Hz (None: the ideal lever). H is the force
        over the length the muscle saw (the lab's measured length), so it is
        still Hx; the perturbation's rms there is |L| times the command's.
    """

    frequency_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    H_sd: np.ndarray
    Hx_closed: np.ndarray
    fit: HxFit
    rms_m: float
    period_s: float
    periods: int
    settling_periods: int
    band_hz: tuple
    stimulus: str
    rate_hz: float | None
    seed: int
    dt: float
    run: object
    nonlinearity: Nonlinearity
    muscle: Muscle
    lever_bandwidth_hz: float | None = None

    @cached_property
    def recording(self):
        """The run as a :class:`rig.io.recording.Recording` (:mod:`rig.protocols.recordings`)."""
        from rig.protocols.recordings import impedance_recording
        return impedance_recording(self)

    @property
    def gain_N_per_m(self) -> np.ndarray:
        """|H|, N/m."""
        return np.abs(self.H)

    @property
    def phase_deg(self) -> np.ndarray:
        """arg H, degrees (force leads length: > 0)."""
        return np.degrees(np.angle(self.H))

    def to_dict(self) -> dict:
        """JSON-ready: ``rows`` per frequency with Hx's closed form, and the ``fit``."""
        rows = [{"frequency_hz": float(f), "gain_mN_per_mm": float(abs(h)),
                 "phase_deg": float(np.degrees(np.angle(h))), "coherence": float(c),
                 "closed_gain_mN_per_mm": float(abs(hc)),
                 "closed_phase_deg": float(np.degrees(np.angle(hc)))}
                for f, h, c, hc in zip(self.frequency_hz, self.H, self.coherence,
                                       self.Hx_closed)]
        out = {"protocol": "impedance", "rms_mm": 1e3 * self.rms_m,
                "band_hz": [float(b) for b in self.band_hz], "period_s": self.period_s,
                "periods": self.periods, "seed": self.seed, "stimulus": self.stimulus,
                "rate_hz": self.rate_hz, "dt_s": self.dt,
                "perturbation": "random-phase multisine, equal amplitudes on the bins k/period "
                                "in the band (less the tetanus's harmonics), the settling "
                                "periods discarded",
                "settling_periods": self.settling_periods,
                "estimator": "Welch H1 = S_xF/S_xx (rig.analysis.spectra), one period per "
                             "segment, boxcar, no overlap; with stimuli they act as output "
                             "noise (the length's cross-spectrum)",
                "closed_form": "Hx(s) = ki (B s + kp)/(B s + kp + ki), Eq. (1) with x imposed",
                "rows": rows, "fit": self.fit.to_dict(),
                "nonlinearity": self.nonlinearity.to_dict()}
        if self.lever_bandwidth_hz is not None:
            out["lever_bandwidth_hz"] = self.lever_bandwidth_hz
        return out

    def __repr__(self) -> str:
        f = np.asarray(self.frequency_hz, dtype=float)
        g = np.abs(np.asarray(self.H))                  # N/m is mN/mm
        fit = ("" if self.fit is None else f"\n fit ki {self.fit.ki:.5g}, kp {self.fit.kp:.5g} "
               f"N/m, B {self.fit.B:.4g} N*s/m")
        return (f"<ImpedanceResult {f.size} frequencies, {f.min():g}-{f.max():g} Hz, rms "
                f"{1e3 * self.rms_m:g} mm ({self.stimulus})\n dynamic stiffness "
                f"{g.min():.5g}-{g.max():.5g} mN/mm" + fit + ">")

    def plot(self, ax=None):
        """Gain and phase against frequency with Hx and the fit; returns the axes."""
        from rig.protocols.fv_drawing import draw_impedance
        return draw_impedance(self, ax)


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} is out of range; allowed: an integer >= 0",
                             arguments=("seed",))
    return int(seed)


def _stimuli(active, rate_hz, period_s, total_s, seed, dt):
    if rate_hz is None:
        if active:
            raise ParameterError("active=True needs rate_hz (the tetanus's rate, Hz)",
                                 arguments=("active", "rate_hz"))
        return np.zeros(0), "none", None, None
    f = check_rate("rate_hz", rate_hz, dt)
    if not active:
        return poisson_train(f, total_s, seed=seed).times_s, "poisson", f, None
    if abs(f * period_s - round(f * period_s)) > 1e-9 or round(f * period_s) < 1:
        raise ParameterError(f"rate_hz = {f:g} Hz with period_s = {period_s:g} s: the tetanus's "
                             "lines must fall on the period's bins; allowed: rate_hz * period_s "
                             "a whole number", arguments=("rate_hz", "period_s"))
    return train_times(f, total_s), "tetanus", f, f


def impedance(muscle: Muscle, *, rms_m: float, band_hz=(1.0, 100.0), duration_s: float = 4.0,
              seed: int = 0, active: bool = False, rate_hz: float | None = None,
              period_s: float = PERIOD_S, dt: float = DEFAULT_DT,
              integrator: str = "implicitfast",
              nonlinearity: Nonlinearity | None = None,
              lever_bandwidth_hz: float | None = None) -> ImpedanceResult:
    """The muscle's dynamic stiffness from a small multisine length perturbation.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    rms_m : float
        The perturbation's rms, m (> 0; 3 sqrt(2) rms within the lever's range).
    band_hz : (float, float)
        Excited band, Hz (0 < low < high <= 1/(20 dt)).
    duration_s : float
        Analysed record, s: a whole number >= 2 of periods (:func:`settling_periods`
        more run first).
    seed : int
        The perturbation's phases and the Poisson train (separate streams).
    active : bool
        A tetanus at ``rate_hz`` all through.
    rate_hz : float, optional
        The tetanus's rate (``active``) or a Poisson train's mean rate, Hz (> 0, <= 1/dt).
    period_s : float
        The multisine's period, s (frequency resolution 1/period_s).
    dt, integrator : as the lever.
    nonlinearity : Nonlinearity, optional
        The muscle's variants (friction refused); the rms is checked against a
        polynomial's sign-preserving range before work.
    lever_bandwidth_hz : float, optional
        The lever's servo bandwidth f_c, Hz (0 < f_c <= 1/(10 dt);
        :mod:`rig.protocols.lever_servo`); default None, the ideal lever.

    Returns
    -------
    ImpedanceResult
    """
    if not isinstance(muscle, Muscle):
        raise TypeError(f"muscle = {muscle!r} is not a Muscle (rig.preset(...) or rig.Muscle(...))")
    nl = LINEAR if nonlinearity is None else nonlinearity
    dt = check_dt(dt)
    bw = check_bandwidth(lever_bandwidth_hz, dt)
    rms = check_range("rms_m", rms_m, "m")
    from rig.model.lever import LEVER_RANGE_M
    if 3.0 * math.sqrt(2.0) * rms > LEVER_RANGE_M:
        raise ParameterError(f"rms_m = {rms:g} m is out of range; allowed: 0 < rms_m <= "
                             f"{LEVER_RANGE_M / (3.0 * math.sqrt(2.0)):g} m (3 sqrt(2) rms "
                             "within the lever's range)", arguments=("rms_m",))
    P = check_range("period_s", period_s, "s")
    D = check_range("duration_s", duration_s, "s")
    periods = int(round(D / P))
    if abs(D / P - periods) > 1e-9 or periods < 2:
        raise ParameterError(f"duration_s = {D:g} s is out of range; allowed: a whole number "
                             f">= 2 of period_s = {P:g} s", arguments=("duration_s", "period_s"))
    per = int(round(P / dt))
    if abs(P / dt - per) > 1e-6:
        raise ParameterError(f"period_s = {P:g} s is not a whole number of steps (dt = {dt:g} s)",
                             arguments=("period_s",))
    s = _check_seed(seed)
    settle = settling_periods(muscle, P, stimulated=rate_hz is not None)
    total = (periods + settle) * P
    stim, kind, rate, skip = _stimuli(bool(active), rate_hz, P, total, s, dt)
    bins = excited_bins(band_hz, P, dt, skip)
    n = (periods + settle) * per
    x = multisine(rms, bins, P, n, dt, s)
    variants = check_variants(muscle, nonlinearity, x, stim, dt,
                              program=(("rms_m",), f"rms_m = {rms:g} m"),
                              lever_bandwidth_hz=bw)
    run = run_lever(muscle, x, stim, dt=dt, integrator=integrator, nonlinearity=variants,
                    lever_bandwidth_hz=bw)
    keep = slice(settle * per, n)                        # the settling periods are discarded
    fr = estimate_frequency_response(run.x_m[keep], run.force_N[keep], 1.0 / dt, segment_s=P,
                                     overlap=0.0, window="boxcar")
    idx = np.searchsorted(fr.frequency_hz, bins / P - 0.5 / P)
    f = fr.frequency_hz[idx]
    H, coh = fr.H[idx], fr.coherence[idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        eps = np.sqrt(np.clip(1.0 - coh, 0.0, None)) / (np.sqrt(coh) * math.sqrt(2.0 *
                                                                               fr.n_averages))
    sd = np.abs(H) * np.nan_to_num(eps, nan=0.0)
    fit = fit_hx(f, H, sd, step_error_bound(muscle, dt))
    return ImpedanceResult(frequency_hz=f, H=H, coherence=coh, H_sd=sd,
                           Hx_closed=Hx(muscle, 2j * math.pi * f), fit=fit, rms_m=rms,
                           period_s=P, periods=periods, settling_periods=settle,
                           band_hz=tuple(float(b) for b in band_hz), stimulus=kind,
                           rate_hz=rate, seed=s, dt=dt, run=run, nonlinearity=nl,
                           muscle=muscle, lever_bandwidth_hz=bw)

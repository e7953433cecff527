"""The frequency method on lever recordings: the five parameters fitted to both responses.

Each recording's force gives, by the local polynomial method with two
inputs (rig.analysis.lpm2, disjoint windows), Hx and Hu with their complex
covariance per line; the parameters are fitted to them by weighted least
squares, sharing the muscle across recordings:

    min  sum_lines 2 e^H C^-1 e,   e = H_hat - H_model(theta),

theta = (log ki, log kp, log B, log C, log beta, d_j / DELAY_UNIT_S), by
scipy.optimize.least_squares on the whitened residuals. The model is the
sampled one (rig.identify.lever.freq_model), so that a noise-free record is
fitted to the local polynomial's own error, not to the sampling's.

Intervals: cov = (J^T J)^-1 of the whitened residuals (the weights carry the
noise level, from the local polynomial's residual), 95 % intervals exp(log p
+- t sd) with Student's t on the noise estimate's degrees of freedom nu (a
delay's: d +- t sd). Lack of fit: the weighted sum of squares over its
degrees of freedom (4 per line with both inputs, 2 with one, less the
parameters) against F(dof, nu), the estimated covariances' own
distribution (module doc of rig.analysis.lpm2); p < 0.001 is a misfit
(the adequacy rule's threshold), which refuses the answer unless
``allow_misfit``.

What is identified follows the time method (rig.identify.lever.design):
a length that varies and stimuli: all five; a length alone: ki, kp and B
(C and beta null, with the reason); the length held in every recording: none
here (the isometric combinations are the time method's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.stats

from rig.analysis.lpm2 import HALF_WIDTH, lever_response
from rig.errors import ParameterError
from rig.identify.lever.design import as_lever_data, check_delay, regime_of
from rig.identify.lever.freq_model import hu_sampled, hx_sampled
from rig.model.params import Muscle

__all__ = ["LeverFreqFit", "fit_lever_freq"]

#: The local polynomial's degree for the transient (4 was tried: no better coverage, 2 dof less).
TRANSIENT_DEGREE = 2
#: rig.analysis.lpm2's leading-window trim, off: with it the lowest window kept carried its
#: misfit into the estimates (coverage over the five and k, 60 seeds, 2 % noise: rig 0.95,
#: own generator 0.94); without it, each window's noise at least its own residual, 0.98 and
#: 0.95, and narrower (rig plantaris beta 2.1 % half-width against 4.5 %).
TRIM = False
#: Which parameters each regime fits (logs).
FIT_NAMES = {"five": ("ki", "kp", "B", "C", "beta"), "passive": ("ki", "kp", "B")}
#: Lack of fit is declared below this p (rig.identify.adequacy's threshold).
LACK_OF_FIT_P = 1e-3
#: The smallest relative half-width an interval is given (round-off of a noise-free fit).
PRECISION = 1e-9
#: The delay is fitted in units of this, s (rig.identify.methods.eq8_fit's).
DELAY_UNIT_S = 0.01
#: Delays tried for the start, s: 0 to 20 ms by 0.5 ms (the time method's range).
DELAY_GRID_S = np.arange(0.0, 0.0201, 0.0005)
#: A line's covariance gets at least this relative part of |H|^2 on its diagonal:
#: a noise-free record's local-polynomial residual can be at round-off (1e-16).
COV_FLOOR = 1e-24
#: Length power below this fraction of its peak (window means) is outside the default band.
BAND_POWER = 1e-6
#: The start's linear fits take the lines whose relative sd is below this (a line outside
#: the length's band has an Hx of sd 1e15 times its value, and would steer an unweighted fit).
START_SD = 0.5
#: Stand-ins for C and beta in a passive fit (they do not enter Hx).
_PASSIVE = {"C": 1.0, "beta": 1.0}
_PASSIVE_WHY = ("no stimuli in any recording: Hx = ki (B s + kp)/(B s + kp + ki) alone, in "
                "which C and beta do not appear")
_ISO_WHY = ("the length is held in every recording: Hu alone gives the unordered rates and "
            "ki C/B only; the frequency method does not fit them (the time method does)")


# --------------------------------------------------------------------------- estimates

def _counts(d) -> np.ndarray:
    """Stimuli per sample (each at its nearest sample; outside the record: left out)."""
    h = d.t_s[1] - d.t_s[0]
    k = np.round(np.asarray(d.stimulus_times_s) / h).astype(np.int64)
    return np.bincount(k[(k >= 0) & (k < d.n)], minlength=d.n).astype(float)


def _band(d, band_hz, moves: bool) -> tuple[float, float]:
    """The band of one recording, Hz: given, or above the first window to where the length stops."""
    h = d.t_s[1] - d.t_s[0]
    if band_hz is not None:
        return float(band_hz[0]), float(band_hz[1])
    T = d.n * h
    hi = 0.1 / h
    if moves:
        P = np.abs(np.fft.rfft(d.x_model_m))[1:] ** 2
        w = np.convolve(P, np.ones(17) / 17, mode="same")
        top = np.nonzero(w >= BAND_POWER * w.max())[0]
        hi = min(hi, (top[-1] + 1 + 8) / T)
    return (2 * HALF_WIDTH + 1.5) / T, hi


def _responses(datas, band_hz):
    out = []
    for d in datas:
        moves = not d.held and float(np.ptp(d.x_m)) > 0
        stim = bool(d.stimulus_times_s.size)
        fr = lever_response(d.force_N, d.t_s[1] - d.t_s[0],
                            length_m=d.x_model_m if moves else None,
                            stimulus_counts=_counts(d) if stim else None,
                            band_hz=_band(d, band_hz, moves), transient_degree=TRANSIENT_DEGREE, trim=TRIM)
        out.append((fr, moves, stim))
    return out


# --------------------------------------------------------------------------- start

def _informative(fr, i: int) -> np.ndarray:
    """Lines where input i's estimate is within :data:`START_SD` of itself (the start's)."""
    sd = np.sqrt(np.abs(fr.H_cov[:, i, i]))
    return sd < START_SD * np.abs(fr.H[:, i])


def _start_hx(frs) -> dict | None:
    """ki, kp, B from Hx = (b1 s + b0)/(s + alpha), linear (Sanathanan-Koerner, 5 passes)."""
    use = [(fr, _informative(fr, 0)) for fr, mv, _ in frs if mv]
    s = np.concatenate([2j * np.pi * fr.frequency_hz[k] for fr, k in use])
    H = np.concatenate([fr.H[k, 0] for fr, k in use])
    if s.size < 3:
        return None
    w = 1.0 / np.maximum(np.abs(H), 1e-300)
    for _ in range(5):
        A = np.stack([s, np.ones_like(s), -H], axis=1) * w[:, None]
        rhs = H * s * w
        sol = np.linalg.lstsq(np.concatenate([A.real, A.imag]),
                              np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
        b1, b0, alpha = sol
        w = 1.0 / np.maximum(np.abs(H * (s + alpha)), 1e-300)
    ki = b1
    if not (ki > 0 and b0 > 0 and alpha > b0 / ki):
        return None
    B = ki / (alpha - b0 / ki)
    return {"ki": ki, "kp": b0 * B / ki, "B": B}


def _start_hu(fr, alpha: float, ki: float, B: float):
    """(C, beta, delay) from Hu e^(iwd) (s + alpha)(s + beta) = G, linear per delay (grid)."""
    k = _informative(fr, -1)
    if k.sum() < 2:
        return None
    s = 2j * np.pi * fr.frequency_hz[k]
    Hu = fr.H[k, -1]
    best = None
    for d in DELAY_GRID_S:
        P = Hu * np.exp(s * d) * (s + alpha)
        w = 1.0 / np.maximum(np.abs(P), 1e-300)
        A = np.stack([P, -np.ones_like(P)], axis=1) * w[:, None]
        rhs = -P * s * w
        Ar, rr = np.concatenate([A.real, A.imag]), np.concatenate([rhs.real, rhs.imag])
        sol, *_ = np.linalg.lstsq(Ar, rr, rcond=None)
        cost = float(np.sum((Ar @ sol - rr) ** 2))
        if sol[0] > 0 and sol[1] > 0 and (best is None or cost < best[0]):
            best = (cost, sol[1] * B / ki, sol[0], d)
    return None if best is None else best[1:]


# --------------------------------------------------------------------------- result

@dataclass(frozen=True, eq=False)
class LeverFreqFit:
    """The frequency method's answer (SI: N/m, N*s/m, N, 1/s, s).

    ``values`` and ``ci95`` per parameter (ki, kp, B, C, beta, and k of
    Eq. 16), None with its ``reasons`` entry where not given; ``lack_of_fit``
    the weighted sum of squares' test (statistic, dof, nu, p, rejected);
    ``delays_s`` / ``delay_ci95_s`` per recording (None: no stimuli, or held);
    ``responses`` per recording, the local polynomial estimate
    (rig.analysis.lpm2.MultiInputResponse); ``ok`` an answer was given.
    """

    ok: bool
    regime: str
    values: dict
    ci95: dict
    reasons: dict
    lack_of_fit: dict
    delays_s: tuple
    delay_ci95_s: tuple
    n_lines: int
    success: bool
    message: str
    log_cov: np.ndarray = field(repr=False, default=None)
    responses: tuple = field(repr=False, default=())

    @property
    def lack_of_fit_p(self) -> float:
        """The lack-of-fit test's p (nan without a fit)."""
        return float(self.lack_of_fit.get("p", math.nan))

    def muscle(self) -> Muscle | None:
        """The fitted muscle (all five given), else None."""
        v = self.values
        if any(v.get(n) is None for n in FIT_NAMES["five"]):
            return None
        return Muscle(ki=v["ki"], kp=v["kp"], B=v["B"], C=v["C"], beta=v["beta"])


def _null(regime, why, lines=0, frs=(), message=""):
    names = ("ki", "kp", "B", "C", "beta", "k")
    return LeverFreqFit(ok=False, regime=regime, values=dict.fromkeys(names),
                        ci95=dict.fromkeys(names), reasons=dict.fromkeys(names, why),
                        lack_of_fit={}, delays_s=(), delay_ci95_s=(), n_lines=lines,
                        success=False, message=message or why, responses=tuple(frs))


# --------------------------------------------------------------------------- fit

def fit_lever_freq(recordings, *, band_hz=None, delay="auto",
                   allow_misfit: bool = False) -> LeverFreqFit:
    """Fit ki, kp, B, C, beta (and a delay per stimulated recording) to Hx and Hu.

    Parameters
    ----------
    recordings : sequence of rig.io.input_recording.InputRecording
        Lever recordings of one muscle (``is_lever``), at least 3 samples each.
    band_hz : (float, float), optional
        The band of every recording, Hz (default: from bin 2R + 2, above the
        first window, whose transient misfit is always large (rig.analysis.lpm2),
        up to where the length's power falls below 1e-6 of its peak, at most
        fs/10; fs/10 without a length).
    delay : "auto" or float
        "auto": one delay fitted per recording with stimuli (rig recordings
        sampled every step: 0, held); a number holds it, s.
    allow_misfit : bool
        Give the answer although the lack-of-fit test rejects it.

    Returns
    -------
    LeverFreqFit

    Raises
    ------
    ParameterError
        A load's recording, nothing to identify from, a bad ``delay``, a band
        too narrow for one window.

    Examples
    --------
    A noise-free record (a multisine length, twitches 3 ms after their stimuli):

    >>> import numpy as np
    >>> from rig.io.input_recording import InputRecording
    >>> from rig.model.params import Load, preset
    >>> from rig.theory.lever import force_imposed
    >>> m, fs = preset("plantaris"), 2000.0
    >>> t = np.arange(16000) / fs
    >>> x = 1e-4 * np.sin(2 * np.pi * np.outer(np.arange(4, 401) / 8.0, t)
    ...                   + np.arange(397)[:, None] ** 2).sum(axis=0) / 14
    >>> stim = np.sort(np.random.default_rng(1).integers(0, 16000, 80)) / fs   # Poisson-like
    >>> F = force_imposed(m, t, x, stim + 0.003)
    >>> rec = InputRecording.from_arrays(F, fs, stim, Load.isometric(), length_m=x)
    >>> res = fit_lever_freq([rec])
    >>> res.ok, bool(abs(res.values["beta"] / m.beta - 1) < 1e-3)
    (True, True)
    """
    delay = check_delay(delay)
    recordings = list(recordings)
    loads = [r.file for r in recordings if not r.is_lever]
    if loads:
        raise ParameterError(f"{loads[0]} is a load's recording; the lever's frequency "
                             "method takes lever recordings only (the time method fits "
                             "mixes)", arguments=("recordings",))
    regime = regime_of(recordings)
    if regime == "isometric":
        return _null(regime, _ISO_WHY)
    datas = [as_lever_data(r, delay) for r in recordings]
    frs = _responses(datas, band_hz)
    n_lines = sum(fr.n_lines for fr, _, _ in frs)
    names = FIT_NAMES[regime]
    hx0 = _start_hx(frs)
    if hx0 is None:
        return _null(regime, "no start: the linear fit of Hx gives no positive ki, kp, B",
                     n_lines, [f for f, _, _ in frs])
    start = dict(hx0)
    fixed = [0.0 if not st or d.sampling == "stepped" else
             (None if delay == "auto" else float(delay)) for d, (_, _, st) in zip(datas, frs)]
    free = [i for i, f in enumerate(fixed) if f is None]
    d0 = []
    if regime == "five":
        alpha = (hx0["ki"] + hx0["kp"]) / hx0["B"]
        guesses = [_start_hu(fr, alpha, hx0["ki"], hx0["B"]) if st else None
                   for fr, _, st in frs]
        found = [g for g in guesses if g is not None]
        if not found:
            return _null(regime, "no start: the linear fit of Hu gives no positive C, beta",
                         n_lines, [f for f, _, _ in frs])
        start["C"] = float(np.median([g[0] for g in found]))
        start["beta"] = float(np.median([g[1] for g in found]))
        d0 = [guesses[i][2] if guesses[i] is not None else 0.0 for i in free]
    theta0 = np.concatenate([np.log([start[n] for n in names]),
                             np.asarray(d0, dtype=float) / DELAY_UNIT_S])
    whiten = []
    for fr, _, _ in frs:
        cov = fr.H_cov + COV_FLOOR * np.einsum("li,ij->lij", np.abs(fr.H) ** 2,
                                               np.eye(fr.n_inputs))
        whiten.append(np.linalg.inv(np.linalg.cholesky(cov)))
    npar = len(names)
    n_res = 2 * sum(fr.H.size for fr, _, _ in frs)

    def unpack(theta):
        v = dict(zip(names, np.exp(theta[:npar])))
        dv = list(fixed)
        for j, i in enumerate(free):
            dv[i] = float(theta[npar + j]) * DELAY_UNIT_S
        return v, dv

    def residuals(theta):
        try:
            return _residuals(theta)
        except (ValueError, ArithmeticError):         # a step far outside: overflow
            return np.full(n_res, 1e10)

    def _residuals(theta):
        v, dv = unpack(theta)
        mus = Muscle(ki=v["ki"], kp=v["kp"], B=v["B"], C=v.get("C", _PASSIVE["C"]),
                     beta=v.get("beta", _PASSIVE["beta"]))
        parts = []
        for i, (d, (fr, mv, st)) in enumerate(zip(datas, frs)):
            h = d.t_s[1] - d.t_s[0]
            stepped = d.integrator if d.sampling == "stepped" else None
            cols = []
            if mv:
                cols.append(hx_sampled(mus, h, fr.frequency_hz, stepped=stepped))
            if st:
                cols.append(hu_sampled(mus, h, fr.frequency_hz, dv[i] if stepped is None
                                       else 0.0, stepped=stepped))
            e = fr.H - np.stack(cols, axis=1)
            w = np.einsum("lij,lj->li", whiten[i], e).ravel()
            parts += [math.sqrt(2.0) * w.real, math.sqrt(2.0) * w.imag]
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 1e10)

    with np.errstate(all="ignore"):
        sol = scipy.optimize.least_squares(residuals, theta0, method="lm", x_scale="jac",
                                           xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                           max_nfev=200 * (theta0.size + 1))
    v, dv = unpack(sol.x)
    r, J = sol.fun, sol.jac
    p = J.shape[1]
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.inf)
    nu = float(np.median(np.concatenate([fr.dof for fr, _, _ in frs])))
    t = float(scipy.stats.t.ppf(0.975, nu))
    df1 = max(n_res - p, 1)
    stat = float(r @ r)
    lof_p = float(scipy.stats.f.sf(stat / df1, df1, nu))
    lof = {"statistic": stat, "dof": df1, "noise_dof": nu, "p": lof_p,
           "rejected": bool(lof_p < LACK_OF_FIT_P),
           "test": "weighted sum of squares / dof against F(dof, noise dof)"}
    refused = None
    if not sol.success:
        refused = f"the frequency fit did not converge ({sol.message})"
    elif lof["rejected"] and not allow_misfit:
        refused = (f"the model does not fit the responses within their covariances (lack of "
                   f"fit p = {lof_p:.3g} < {LACK_OF_FIT_P:g}); allow_misfit=True gives the "
                   "answer anyway")
    values, ci95, reasons = {}, {}, {}
    for j, n in enumerate(names):
        sd = max(math.sqrt(max(float(cov[j, j]), 0.0)), PRECISION / t)
        values[n], ci95[n], reasons[n] = (float(v[n]), (float(v[n] * math.exp(-t * sd)),
                                                        float(v[n] * math.exp(t * sd))), None)
    ki, kp = values["ki"], values["kp"]
    g = np.array([kp / (ki + kp), ki / (ki + kp)])
    sdk = max(math.sqrt(max(float(g @ cov[:2, :2] @ g), 0.0)), PRECISION / t)
    kk = ki * kp / (ki + kp)
    values["k"], ci95["k"], reasons["k"] = kk, (kk * math.exp(-t * sdk),
                                                kk * math.exp(t * sdk)), None
    for n in ("C", "beta"):
        if n not in names:
            values[n], ci95[n], reasons[n] = None, None, _PASSIVE_WHY
    if refused is not None:
        values, ci95 = dict.fromkeys(values), dict.fromkeys(ci95)
        reasons = dict.fromkeys(reasons, refused)
    dci = [None] * len(datas)
    for j, i in enumerate(free):
        sd = math.sqrt(max(float(cov[npar + j, npar + j]), 0.0)) * DELAY_UNIT_S
        sd = max(sd, PRECISION * DELAY_UNIT_S / t)
        dci[i] = (dv[i] - t * sd, dv[i] + t * sd)
    return LeverFreqFit(ok=refused is None, regime=regime, values=values, ci95=ci95,
                        reasons=reasons, lack_of_fit=lof,
                        delays_s=tuple(None if not st else float(x)
                                       for x, (_, _, st) in zip(dv, frs)),
                        delay_ci95_s=tuple(dci), n_lines=n_lines, success=bool(sol.success),
                        message=str(sol.message), log_cov=cov[:npar, :npar],
                        responses=tuple(fr for fr, _, _ in frs))

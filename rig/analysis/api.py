"""The analysis layer's two public entry points: a frequency response and its Eq. (8) fit.

:func:`frequency_response` takes a recording (a :class:`rig.Recording` or a
:class:`rig.InputRecording`) or the arrays themselves, and picks the
estimator: the full-record H1 (:mod:`rig.analysis.spectra`, exact for a
record that starts and ends at rest) when :func:`record_at_rest` says so,
the local polynomial method (:mod:`rig.analysis.lpm`, for records that do
not) otherwise. The choice is recorded in the result's ``method``.
:func:`fit_eq8` fits the paper's Eq. (8) to that result. Frequencies are in
Hz, forces in N, times in s.
"""

from __future__ import annotations

import numpy as np

from rig.analysis.fitting import SecondOrderFit, coherence_weights, fit_second_order
from rig.analysis.lpm import estimate_frequency_response_lpm
from rig.analysis.response import FrequencyResponse
from rig.analysis.spectra import estimate_frequency_response_full_record
from rig.errors import ParameterError

__all__ = ["AT_REST_TOLERANCE", "FULL_RECORD_F_MAX_HZ", "LPM_F_MAX_HZ", "TAIL_CHECK_FRACTION",
           "fit_eq8", "frequency_response", "record_at_rest", "tail_level"]

#: A record starts or ends at rest when its force there is within this fraction of its
#: largest (rig.workflows.experiments.check_tail applies the same rule, by tail_level).
AT_REST_TOLERANCE = 1e-3
#: The end of the record judged: this final fraction of the silence after the last stimulus.
TAIL_CHECK_FRACTION = 0.1
#: Highest frequency of the full-record estimate, Hz (the estimator's own default).
FULL_RECORD_F_MAX_HZ = 200.0
#: Highest frequency of the local polynomial estimate, Hz (rig identify's band).
LPM_F_MAX_HZ = 100.0
_METHODS = ("auto", "full-record", "local-polynomial")


def record_at_rest(stimulus_times_s, force_N, fs_hz: float) -> bool:
    """Whether a record starts and ends at rest, so that the full record is exact.

    It starts at rest when no stimulus comes before its first sample and that
    sample is within :data:`AT_REST_TOLERANCE` of the largest ``|force|``; it
    ends at rest when the last :data:`TAIL_CHECK_FRACTION` of the silence
    after the last stimulus stays within it too. Then the force is the
    complete response to the stimuli in the record, and ``Y = H U`` holds at
    every DFT bin (:func:`rig.analysis.spectra.estimate_frequency_response_full_record`).
    A DC offset or noise above that level, or a train that runs on, is not at
    rest.

    Parameters
    ----------
    stimulus_times_s : array_like
        Stimulus times from the first sample, s.
    force_N : array_like
        The record, N (any unit: the test is relative).
    fs_hz : float
        Sampling rate, Hz.

    Returns
    -------
    bool

    Examples
    --------
    >>> t = np.arange(2000) / 1000.0
    >>> twitch = np.where(t >= 0.1, np.exp(-20 * (t - 0.1)) - np.exp(-40 * (t - 0.1)), 0.0)
    >>> record_at_rest([0.1], twitch, 1000.0), record_at_rest([0.1], twitch + 0.01, 1000.0)
    (True, False)
    """
    y = np.asarray(force_N, dtype=float)
    t = np.asarray(stimulus_times_s, dtype=float).ravel()
    if y.size < 2 or t.size == 0 or t.min() < 0.0:
        return False
    peak = float(np.max(np.abs(y)))
    if not np.isfinite(peak) or peak == 0.0 or abs(y[0]) > AT_REST_TOLERANCE * peak:
        return False
    level, silence = tail_level(t, y, fs_hz)
    return bool(silence > 0.0 and level <= AT_REST_TOLERANCE)


def tail_level(stimulus_times_s, force_N, fs_hz: float) -> tuple[float, float]:
    """How far from rest a record ends: the force left at its end, and the silence before it.

    The end judged is the last :data:`TAIL_CHECK_FRACTION` of the silence after
    the last stimulus (so that a long train does not move it into the train).

    Returns
    -------
    (float, float)
        The largest ``|force|`` there over the record's largest (0 when the
        record is all zero), and the silence after the last stimulus, s (the
        record's length without stimuli).

    Examples
    --------
    >>> t = np.arange(2000) / 1000.0
    >>> y = np.where(t >= 0.1, np.exp(-20 * (t - 0.1)), 0.0)
    >>> level, silence = tail_level([0.1], y, 1000.0)
    >>> bool(level < 1e-14), round(silence, 3)             # exp(-20 * 1.71)
    (True, 1.9)
    """
    y = np.asarray(force_N, dtype=float)
    t = np.asarray(stimulus_times_s, dtype=float).ravel()
    last = float(t.max()) if t.size else 0.0
    silence = y.size / float(fs_hz) - last
    n_check = max(1, int(TAIL_CHECK_FRACTION * max(silence, 0.0) * fs_hz))
    peak = max(float(np.max(np.abs(y))), 1e-300)
    return float(np.max(np.abs(y[-n_check:]))) / peak, silence


def _signals(recording):
    """(stimulus times s, force N, fs Hz, average_steps, step s) of a recording."""
    if hasattr(recording, "g_N") and hasattr(recording, "sample_rate_hz"):     # rig.Recording
        meta = getattr(recording, "meta", {}) or {}
        return (recording.stimulus_times_s, recording.g_N, float(recording.sample_rate_hz),
                int(meta.get("average_steps", 1)), meta.get("dt_s"))
    if hasattr(recording, "force_N") and hasattr(recording, "interval_s"):     # InputRecording
        return (recording.stimulus_times_s, recording.force_N, 1.0 / float(recording.interval_s),
                int(recording.average_steps), recording.step_s)
    raise ParameterError(f"recording = {type(recording).__name__} is not a recording; allowed: "
                         "a rig.Recording, a rig.InputRecording, or force_N=, fs_hz= and "
                         "stimulus_times_s=")


def frequency_response(recording=None, *, force_N=None, fs_hz: float | None = None,
                       stimulus_times_s=None, method: str = "auto",
                       f_max_hz: float | None = None,
                       bins_per_band: int = 8) -> FrequencyResponse:
    """The frequency response from stimulus train to force: one type, whichever estimator.

    Parameters
    ----------
    recording : Recording or InputRecording, optional
        A simulated or recorded experiment (its block averaging, if any, is
        corrected). Give either this or the three arrays below.
    force_N : array_like, optional
        The transducer force per sample, N.
    fs_hz : float, optional
        Its sampling rate, Hz.
    stimulus_times_s : array_like, optional
        Stimulus times from the first sample, s.
    method : {"auto", "full-record", "local-polynomial"}
        ``"auto"``: the full record when :func:`record_at_rest`, else the
        local polynomial method.
    f_max_hz : float, optional
        Highest frequency, Hz (default :data:`FULL_RECORD_F_MAX_HZ` for the
        full record, :data:`LPM_F_MAX_HZ` for the local polynomial method).
    bins_per_band : int
        DFT bins averaged per full-record estimate (its frequency resolution).

    Returns
    -------
    FrequencyResponse
        ``H`` in N*s per impulse; ``method`` says which estimator made it.

    Raises
    ------
    ParameterError
        Neither a recording nor the arrays (or both), an unknown ``method``,
        or what the estimator refuses (a record too short, no stimuli).

    Examples
    --------
    A noise-free simulated train that ends with 2 s of rest:

    >>> import rig
    >>> muscle, load = rig.preset("plantaris"), rig.Load.from_paper_units(ke=20)
    >>> train = rig.poisson_train(20.0, 8.0, seed=1, tail_s=2.0)
    >>> rec = rig.simulate(rig.Condition(muscle, load, train, average_steps=50), engine="lti")
    >>> resp = rig.frequency_response(rec)
    >>> resp.method
    'full-record'
    >>> H = rig.closed_form.G(muscle, load, 2j * np.pi * resp.frequency_hz)
    >>> bool(np.max(np.abs(resp.H / H - 1)[resp.band_mask(0.5, 50.0)]) < 0.01)
    True

    The same force with noise is no longer at rest: the local polynomial method.

    >>> rng = np.random.default_rng(0)
    >>> noisy = rec.g_N + 0.05 * rec.g_N.std() * rng.standard_normal(rec.g_N.size)
    >>> rig.frequency_response(force_N=noisy, fs_hz=rec.sample_rate_hz,
    ...                        stimulus_times_s=rec.stimulus_times_s).method
    'local-polynomial'
    """
    if method not in _METHODS:
        raise ParameterError(f"method = {method!r} is not allowed; allowed: "
                             f"{', '.join(repr(m) for m in _METHODS)}")
    arrays = (force_N, fs_hz, stimulus_times_s)
    if recording is not None:
        if any(a is not None for a in arrays):
            raise ParameterError("give a recording or force_N=, fs_hz= and stimulus_times_s=, "
                                 "not both")
        times, y, fs, avg, step = _signals(recording)
    else:
        if any(a is None for a in arrays):
            raise ParameterError("give a recording, or all of force_N= (N), fs_hz= (Hz) and "
                                 "stimulus_times_s= (s)")
        times, y, fs, avg, step = stimulus_times_s, force_N, fs_hz, 1, None
    if method == "auto":
        method = "full-record" if record_at_rest(times, y, fs) else "local-polynomial"
    if method == "full-record":
        return estimate_frequency_response_full_record(
            times, y, fs, average_steps=avg, step_s=step, bins_per_band=bins_per_band,
            f_max_hz=FULL_RECORD_F_MAX_HZ if f_max_hz is None else f_max_hz)
    return estimate_frequency_response_lpm(times, y, fs, average_steps=avg, step_s=step,
                                           f_max_hz=LPM_F_MAX_HZ if f_max_hz is None else f_max_hz)


def fit_eq8(response: FrequencyResponse, *, f_lo_hz: float = 0.5, f_hi_hz: float = 50.0,
            weights="auto", alpha_is: str = "larger") -> SecondOrderFit:
    """Fit the paper's Eq. (8), ``G0 alpha beta / ((s + alpha)(s + beta))``, to a response.

    Parameters
    ----------
    response : FrequencyResponse
        From :func:`frequency_response` (or any estimator of the rig).
    f_lo_hz, f_hi_hz : float
        The band fitted, Hz (the paper's trains resolve about 0.5-50 Hz).
    weights : "auto", None or array_like
        ``"auto"``: the inverse variance of ``log H``, ``|H|**2 / H_var``,
        where the estimate gives ``H_var`` (local polynomial), else
        :func:`rig.analysis.fitting.coherence_weights`; None: equal weights;
        or one weight per frequency.
    alpha_is : {"larger", "smaller"}
        Which fitted rate is reported as alpha (Eq. 8 is symmetric in them;
        see :func:`rig.analysis.fitting.fit_second_order`).

    Returns
    -------
    SecondOrderFit
        ``alpha_per_s``, ``beta_per_s``, ``G0`` (N*s/impulse), ``rates_per_s``
        ascending, with standard errors.

    Raises
    ------
    ParameterError
        ``response`` not a FrequencyResponse, or what
        :func:`rig.analysis.fitting.fit_second_order` refuses (a band
        with fewer than 3 frequencies, bad weights).

    Examples
    --------
    Eq. (8) itself, as a noise-free estimate, gives its rates back:

    >>> import rig
    >>> from rig.analysis.eq8 import second_order_response
    >>> from rig.analysis.response import FrequencyResponse
    >>> f = np.linspace(0.5, 50.0, 200)
    >>> H = second_order_response(f, 0.05, 13.0, 35.0)
    >>> resp = FrequencyResponse(f, H, np.ones(f.size), 8.0, abs(H), abs(H), np.zeros(f.size))
    >>> fit = rig.fit_eq8(resp)
    >>> round(fit.alpha_per_s, 6), round(fit.beta_per_s, 6), round(fit.G0, 9)
    (35.0, 13.0, 0.05)
    """
    if not isinstance(response, FrequencyResponse):
        raise ParameterError(f"response = {response!r:.60} is of type {type(response).__name__}; "
                             "allowed: a rig FrequencyResponse (rig.frequency_response)",
                             arguments=("response",))
    if isinstance(weights, str):
        if weights != "auto":
            raise ParameterError(f"weights = {weights!r} is not allowed; allowed: 'auto', "
                                 "None or one weight per frequency")
        if response.H_var is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                w = np.abs(response.H) ** 2 / response.H_var
            weights = np.where(np.isfinite(w), w, 0.0)
        else:
            weights = coherence_weights(response.coherence)
    return fit_second_order(response.frequency_hz, response.H, weights=weights, f_lo_hz=f_lo_hz,
                            f_hi_hz=f_hi_hz, alpha_is=alpha_is)

"""Estimates of a reproduction under a variant: records that need not end at rest.

The linear rig's records start and end at rest (a silent tail after every
train), so the reproduction estimates them over the full record
(:func:`rig.workflows.experiments.response_result`), which is exact there.
A variant can leave a record that does not end at rest: friction holds the
load displaced, so the force never returns to zero and the full-record
estimator refuses it. Under a variant every estimate of the reproduction is
therefore made by the frequency-response type's own choice
(:func:`rig.analysis.api.frequency_response`, ``method="auto"``): the full
record when :func:`rig.analysis.api.record_at_rest` says the record starts
and ends at rest (the same estimate, the same frequencies, as the linear
path), the local polynomial method (:mod:`rig.analysis.lpm`) otherwise.
The linear reproduction does not come here: its path stays as it was.

Units: forces N, displacements m, frequencies Hz, responses per impulse.
"""

from __future__ import annotations

import numpy as np

from rig.analysis.api import frequency_response, record_at_rest
from rig.analysis.lpm import estimate_frequency_response_lpm
from rig.analysis.response import FrequencyResponse
from rig.analysis.spectra import estimate_frequency_response_full_record
from rig.io.recording import Recording
from rig.workflows.experiments import ResponseResult, result_of_estimate


def response_result_any_end(rec: Recording, bins_per_band: int) -> ResponseResult:
    """:func:`rig.workflows.experiments.response_result` for a record that may not end at rest.

    The transducer force's response by :func:`rig.analysis.api.frequency_response`
    (auto: the full record, ``bins_per_band`` bins per estimate, up to 200 Hz,
    when the record ends at rest; else the local polynomial method up to
    100 Hz), the closed form beside it and, for an elastic or isometric load,
    the same second-order fit (Eq. 8 form, equal weights over 0.5-50 Hz).

    Parameters
    ----------
    rec : Recording
        A simulated random-train recording (block-averaged samples allowed).
    bins_per_band : int
        DFT bins averaged per full-record estimate.

    Returns
    -------
    ResponseResult
        ``estimate.method`` says which estimator made it.

    Examples
    --------
    >>> import rig
    >>> from rig.workflows.experiments import response_condition
    >>> cond = response_condition(rig.preset("plantaris"), rig.Load.from_paper_units(ke=66),
    ...                           duration_s=4.0, seed=1)
    >>> r = response_result_any_end(rig.simulate(cond, engine="lti"), 2)
    >>> r.estimate.method                  # a linear record ends at rest
    'full-record'
    """
    return result_of_estimate(rec, frequency_response(rec, bins_per_band=bins_per_band))


def signal_response(rec: Recording, y: np.ndarray, *, bins_per_band: int = 1,
                    f_max_hz: float = 200.0) -> FrequencyResponse:
    """The response of any logged signal of ``rec`` (force N, position m), either end.

    The rule of :func:`rig.analysis.api.frequency_response` applied to ``y``:
    the full record when ``y`` starts and ends at rest
    (:func:`rig.analysis.api.record_at_rest`), else the local polynomial
    method; both correct the block averaging of the samples.

    Parameters
    ----------
    rec : Recording
        The recording ``y`` belongs to (stimulus times, sampling, averaging).
    y : numpy.ndarray
        One of its columns (``rec.x_m``, ``rec.f_N``, ``rec.g_N``).
    bins_per_band : int
        DFT bins per full-record estimate.
    f_max_hz : float
        Highest frequency, Hz (at most half the sampling rate).

    Returns
    -------
    FrequencyResponse
        Unit of ``y`` * s per impulse.
    """
    fs, avg, step = rec.sample_rate_hz, rec.meta["average_steps"], rec.meta["dt_s"]
    if record_at_rest(rec.stimulus_times_s, y, fs):
        return estimate_frequency_response_full_record(
            rec.stimulus_times_s, y, fs, average_steps=avg, step_s=step,
            bins_per_band=bins_per_band, f_max_hz=f_max_hz)
    return estimate_frequency_response_lpm(rec.stimulus_times_s, y, fs, average_steps=avg,
                                           step_s=step, f_max_hz=min(f_max_hz, fs / 2.0))

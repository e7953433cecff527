"""What ``rig identify`` refuses that a reader accepts: nothing to identify, or one recording twice.

A reader (rig.io.checks, rig.io.labcsv, rig.io.nwb) accepts any well-formed
recording, a twitch or a flat line included; identification needs more
(:func:`check_identifiable`): a force that varies, within a range float64
handles, and a train of stimuli at a rate a nerve delivers. And the joint fit
takes its recordings as independent (:func:`check_for_identify`): the same
data given twice would count its noise twice.

Examples
--------
>>> import numpy as np
>>> try:
...     check_identifiable("flat.csv", np.zeros(1000), 1e-3, [0.1, 0.2])
... except ValueError as exc:
...     print(str(exc)[:48])
flat.csv: the force is 0 N at every sample: noth
"""

from __future__ import annotations

import os

import numpy as np

from rig.io.checks import input_error

__all__ = ["FORCE_RANGE_N", "MIN_STIMULI", "SAME_SAMPLES", "STIMULUS_RATE_HZ",
           "check_for_identify", "check_identifiable", "check_rate"]

#: Fewest stimuli in the record: identify fits the response to a train (a
#: twitch, one stimulus, gives a singular local-polynomial design).
MIN_STIMULI = 5
#: Plausible mean stimulus rate over the record, stimuli/s: the rig's own trains
#: stop at 1000/s (a nerve's refractory period, ~1 ms); below 0.2/s a train is a
#: clock in milliseconds read as seconds (20/s becomes 0.02/s).
STIMULUS_RATE_HZ = (0.2, 1000.0)
#: The force's spread (peak to peak) and peak, N: a muscle transducer reads
#: micro- to kilo-newtons; outside 1e-30..1e30 N the fit's sums of squares leave
#: float64's range (1e+-308) or its noise floors (identify fails at 1e-100 N).
FORCE_RANGE_N = (1e-30, 1e30)

#: Two inputs hold the same samples when their forces (mean removed, up to a
#: sign) agree to this fraction of their range: a copy printed with 7 or more
#: significant digits; two records with independent noise differ by ~the noise.
SAME_SAMPLES = 1e-6


def check_identifiable(where, force_N, interval_s: float, stimulus_times_s) -> None:
    """Refuse a recording that carries nothing to identify from.

    Parameters
    ----------
    where : str
        The input, first in the message.
    force_N : numpy.ndarray
        Force per sample, N (finite).
    interval_s : float
        Sample interval, s.
    stimulus_times_s : numpy.ndarray
        Stimulus times from the first sample, s.

    Raises
    ------
    ParameterError
        A force all zero, constant, or outside :data:`FORCE_RANGE_N`; fewer
        than :data:`MIN_STIMULI` stimuli in the record; a mean stimulus rate
        outside :data:`STIMULUS_RATE_HZ`.
    """
    f = np.asarray(force_N, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        peak = float(np.max(np.abs(f)))
        spread = float(np.max(f) - np.min(f))
    lo, hi = FORCE_RANGE_N
    if peak == 0.0:
        raise input_error(where, "the force is 0 N at every sample: nothing to identify from "
                                 "(the wrong column, or a transducer not connected?)")
    if spread == 0.0 or spread <= 1e-12 * peak:
        raise input_error(where, f"the force is constant ({float(f[0]):.6g} N at every sample, "
                                 "to 12 digits): nothing to identify from")
    if not (peak <= hi and spread >= lo):
        raise input_error(where, f"the force has a peak of {peak:.3g} N and a spread of "
                                 f"{spread:.3g} N; allowed: {lo:g} to {hi:g} N (a force in N "
                                 "scaled by mistake?)")
    t = np.asarray(stimulus_times_s, dtype=float)
    duration = f.size * interval_s
    inside = int(np.count_nonzero((t >= 0.0) & (t < duration)))
    if inside < MIN_STIMULI:
        raise input_error(where, f"has {inside} stimul{'us' if inside == 1 else 'i'} in its "
                                 f"{duration:.6g} s record; identify fits the response to a "
                                 f"random train (at least {MIN_STIMULI} stimuli, e.g. rig "
                                 "response's Poisson train); a single twitch is rig twitch's "
                                 "comparison, not an identification")
    check_rate(where, inside, duration)


def check_rate(where, n_stimuli: int, duration_s: float) -> None:
    """Refuse a mean stimulus rate outside :data:`STIMULUS_RATE_HZ`.

    Parameters
    ----------
    n_stimuli : int
        Stimuli within the record.
    duration_s : float
        Record length, s.

    Raises
    ------
    ParameterError
        With the likely cause: a clock in milliseconds (too low), or counts
        that no nerve delivers (too high).
    """
    rate = n_stimuli / duration_s
    if not STIMULUS_RATE_HZ[0] <= rate <= STIMULUS_RATE_HZ[1]:
        cause = ("are the times in milliseconds?" if rate < STIMULUS_RATE_HZ[0] else
                 "a nerve cannot follow more than ~1000 stimuli/s")
        raise input_error(where, f"has a mean stimulus rate of {rate:.3g} stimuli/s over its "
                                 f"{duration_s:.6g} s record; allowed: {STIMULUS_RATE_HZ[0]:g} "
                                 f"to {STIMULUS_RATE_HZ[1]:g} /s ({cause})")


def check_for_identify(inputs) -> None:
    """Refuse inputs that identify cannot use, or that count one recording twice.

    Each input passes rig.io.checks.check_identifiable (a force that is not
    constant and within range, at least MIN_STIMULI stimuli, a plausible
    rate); no two hold the same samples (:data:`SAME_SAMPLES`, up to a
    sign): the fit takes recordings as independent, and the same noise
    counted twice would narrow the intervals by sqrt(2).

    Parameters
    ----------
    inputs : sequence of InputRecording

    Raises
    ------
    ParameterError
        Naming the input (both, for a duplicate).
    """
    seen = []
    for rec in inputs:
        check_identifiable(rec.file, rec.force_N, rec.interval_s, rec.stimulus_times_s)
        f = np.asarray(rec.force_N, dtype=float)
        z = f - f.mean()
        z = z / float(np.max(np.abs(z)))
        for other, oz in seen:
            if (other.n_samples == rec.n_samples
                    and abs(other.interval_s - rec.interval_s) <= 1e-9 * rec.interval_s
                    and min(float(np.max(np.abs(oz - z))),
                            float(np.max(np.abs(oz + z)))) <= 2 * SAME_SAMPLES):
                same = _same_file(other.file, rec.file)
                raise input_error(rec.file, (f"is given twice (also as {other.file})" if same
                                             else f"holds the same samples as {other.file}")
                                  + ": the fit takes each recording as independent, and one "
                                    "recording counted twice narrows the intervals by "
                                    "sqrt(2); give each recording once")
        seen.append((rec, z))


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False

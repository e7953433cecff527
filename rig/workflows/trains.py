"""The random train of a response experiment: its Condition and its silent tail.

The Poisson train lasts ``duration_s`` and the record goes on in silence
until every response has died out (:func:`default_tail_s`), logged at
ANALYSIS_INTERVAL_S; :func:`check_tail` says, after the run, whether it
did (the full-record estimator needs a record that ends at rest).
"""

from __future__ import annotations

import math

import numpy as np

from rig.analysis.api import AT_REST_TOLERANCE, tail_level
from rig.engines import Condition
from rig.errors import CheckFailed, ParameterError
from rig.io.recording import Recording
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Load, Muscle
from rig.model.stimulus import poisson_train
from rig.theory import closed_form as cf

#: Default random train: mean rate (impulses/s) and length (s).
RESPONSE_RATE_HZ = 20.0
RESPONSE_DURATION_S = 64.0
#: Shortest silent tail after the train, s (the slowest plantaris mode, 1500 g,
#: decays as exp(-5.0 t)); the default tail is the longer of this and
#: TAIL_TIME_CONSTANTS of the model's slowest mode (:func:`default_tail_s`).
RESPONSE_TAIL_S = 2.0
#: Time constants of the slowest mode in the default tail: exp(-10) = 4.5e-5 of
#: the force is left, below TAIL_TOLERANCE.
TAIL_TIME_CONSTANTS = 10.0
#: A response still above this fraction of its peak at the end of the record
#: was cut short (the tail was too short for the full-record estimator): the
#: at-rest rule of rig.analysis (record_at_rest, tail_level), one rule for both.
TAIL_TOLERANCE = AT_REST_TOLERANCE
#: Analysis sample interval, s: the force is logged as block means over it;
#: the estimator corrects the boxcar and takes the stimulus spectrum from the
#: exact stimulus times (rig.spectra.estimate_frequency_response_full_record).
ANALYSIS_INTERVAL_S = 1e-3


def default_tail_s(muscle: Muscle, load: Load) -> float:
    """Silent tail after a train, s: ``TAIL_TIME_CONSTANTS`` of the slowest mode, >= 2 s.

    The slowest mode is the pole of Eq. (7) (or of the isometric limit) nearest
    to the imaginary axis, -beta included.
    """
    slowest = float(np.min(np.abs(np.real(cf.poles(muscle, load)))))
    return max(RESPONSE_TAIL_S, TAIL_TIME_CONSTANTS / slowest) if slowest > 0 else math.inf


def analysis_average_steps(dt: float) -> int:
    """Steps per logged block so that samples are ANALYSIS_INTERVAL_S apart (>= 1)."""
    return max(1, int(round(ANALYSIS_INTERVAL_S / dt)))


def response_condition(muscle: Muscle, load: Load, *, dt: float = DEFAULT_DT,
                       duration_s: float = RESPONSE_DURATION_S,
                       rate_hz: float = RESPONSE_RATE_HZ, seed: int = 0,
                       tail_s: float | None = None,
                       integrator: str = "implicitfast", name: str = "response",
                       nonlinearity: Nonlinearity | None = None) -> Condition:
    """The Condition of a random-train experiment, logged at ANALYSIS_INTERVAL_S.

    The Poisson train lasts ``duration_s``; the record goes on for ``tail_s``
    of silence (default :func:`default_tail_s`) so that every response is complete.
    ``nonlinearity``: the variants (default none).
    """
    if tail_s is None:
        tail_s = default_tail_s(muscle, load)
    avg = analysis_average_steps(dt)
    return Condition(muscle, load, poisson_train(rate_hz, duration_s, seed, tail_s), dt=dt,
                     integrator=integrator, name=name, average_steps=avg,
                     nonlinearity=LINEAR if nonlinearity is None else nonlinearity)


def check_tail(rec: Recording) -> None:
    """Refuse a record whose (noise-free) force has not died out by its end.

    The check judges the end of the silence after the last stimulus
    (:func:`rig.analysis.api.tail_level`), so a long train does not move it
    into the train itself.

    Raises
    ------
    rig.errors.CheckFailed
        With a nonlinear variant on and a tail long enough for the linear
        model: the variant holds the force up (exit 1; nothing in the
        options predicts it).
    ParameterError
        Naming ``dt`` and ``max_error`` (the step integrates the decay too
        coarsely) or ``tail_s`` (too short a silence).
    """
    tail, silence = tail_level(rec.stimulus_times_s, rec.g_N, rec.sample_rate_hz)
    if tail > TAIL_TOLERANCE:
        need = default_tail_s(rec.muscle, rec.load)
        nl = Nonlinearity.from_dict(rec.meta.get("nonlinearity"))
        if not nl.is_linear and silence >= need * (1.0 - 1e-9):
            # a variant may leave the load held (friction) or slow the decay: not the step.
            # No rule on the options predicts it, so it is a check that failed, not bad input.
            raise CheckFailed(
                f"the force is still {100 * tail:.2g} % of its peak {silence:.4g} s after the "
                f"last stimulus with {nl.names()} on (a variant can hold the load displaced, "
                "as static friction does, or slow its decay): the full-record estimator needs "
                "a record that ends at rest; allowed: a smaller variant, or an estimator that "
                "copes with a record not at rest (rig.identify's local-polynomial method)",
                arguments=nl.active)
        if silence >= need * (1.0 - 1e-9):
            # the tail is long enough for the model's slowest mode: the step is to blame
            dt = rec.meta.get("dt_s")
            raise ParameterError(
                f"the force is still {100 * tail:.2g} % of its peak {silence:.4g} s after the "
                f"last stimulus, although {need:.3g} s (10 time constants of the slowest mode) "
                f"should silence it: the step dt = {dt:g} s integrates the decay too "
                'inaccurately; allowed: a smaller dt, or with dt="auto" a smaller max_error',
                arguments=("dt", "max_error"))
        raise ParameterError(
            f"tail_s = {silence:.4g} s of silence after the last stimulus is too short: the "
            f"force is still {100 * tail:.2g} % of its peak at the end of the record; allowed: "
            f"tail_s >= {need:.3g} s (10 time constants of the slowest mode; the default)",
            arguments=("tail_s",))

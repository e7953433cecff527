"""The model comparison on lever recordings: each model run on the rig's lever, residual in time.

A lever recording (a length channel: the rig's own, a ``.ddf`` file, a lab
CSV with a length column) is fitted by identify's lever method
(:mod:`rig.identify.lever`) in the time domain, F = Hx X + Hu U(t - d) + F0.
Its variant models are fitted the same way here, with **MuJoCo in the
loop**: each trial muscle, with the variant written into the lever model
(:func:`rig.engines.lever.run_length_program`), is driven by the recording's own
length and its stimuli shifted by identify's fitted delay, and its force is
compared with the recording's sample by sample.

The step. A rig recording sampled every step (identify's ``"stepped"``
sampling) is run at its own step: its engine's step error is the model's, so
that a noise-free recording comes back to round-off. A lab's recording
(``"closed"``) is run at the largest step no longer than :data:`FINE_DT_S`
that divides its sample interval, its length held linear between the
samples (the closed model's first-order hold), the force taken at the
samples. A held length (rig.identify.lever.design) is run at x = 0, as
identify models it.

The residual. Recording i's part is ``(g_i - F_i)/sigma_i`` less its mean
(the offset F0_i, a nuisance parameter, projected out), ``sigma_i`` its
noise: first the second-difference estimate identify's lever fit uses
(:func:`rig.identify.lever.fit.noise_sd`), then (:meth:`LeverProblem.remeasure_noise`)
the same estimate on the best-fitting model's residual, where no signal's
curvature adds to it. Under a right model each part has unit variance, so
``X = |r|^2`` is -2 log-likelihood up to a constant shared by the models:
:func:`rig.identify.variants.fit.fit_model` fits it as it fits the spring
recordings' residual, and :func:`rig.identify.variants.compare.compare_models`
compares the models by the same likelihood-ratio tests and BIC.

Not yet: lever recordings mixed with spring or mass recordings (refused by
the comparison), and the regimes that do not give all five parameters.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from rig.engines.lever import run_length_program
from rig.errors import DivergenceError, ParameterError
from rig.identify.lever.fit import noise_sd
from rig.identify.variants.problem import Parts
from rig.identify.variants.scales import peak_active_state
from rig.identify.variants.strengths import Scales
from rig.model.nonlinearity import LINEAR

__all__ = ["FINE_DT_S", "LeverPart", "LeverProblem", "lever_reach"]

#: Largest step a lab's lever recording is run at, s (the spring comparison's fine step).
FINE_DT_S = 2e-5
#: Trials whose simulated forces are kept (a pass's start and its Jacobian's columns).
CACHE_TRIALS = 32


@dataclass(eq=False)
class LeverPart:
    """One lever recording as the comparison runs it (SI).

    ``n_residual``, ``n_real`` its samples, ``n_lin`` 1 (the offset), ``mu0``
    1 (the residual is divided by ``sigma``), ``delta`` None (no defect: every
    trial runs at the fine step).
    """

    data: object
    dt: float
    sub: int
    x_steps: np.ndarray
    stimuli_s: np.ndarray
    sigma: float
    mu0: float = 1.0
    n_lin: int = 1
    delta: object = None

    @property
    def n_real(self) -> int:
        return int(self.data.n)

    @property
    def n_residual(self) -> int:
        return int(self.data.n)


def _part(data, delay_s: float) -> LeverPart:
    """The recording ``data`` (rig.identify.lever.model.LeverData) at its fine step."""
    if data.sampling not in ("stepped", "closed"):
        raise ParameterError(f"{data.name}: a load's recording beside lever recordings cannot "
                             "be compared yet; allowed: lever recordings only",
                             arguments=("inputs",))
    h = data.interval_s or FINE_DT_S
    if data.sampling == "stepped":
        dt = float(data.step_s)
        sub = max(1, int(round(h / dt)))
    else:
        sub = max(1, int(math.ceil(h / FINE_DT_S - 1e-9)))
        dt = h / sub
    t = np.arange(data.n * sub) * dt
    x = np.zeros(t.size) if data.held else np.interp(t, data.t_s - data.t_s[0], data.x_m)
    stim = np.asarray(data.stimulus_times_s, dtype=float) + float(delay_s)
    stim = stim[(stim >= 0.0) & (stim < t.size * dt)]
    return LeverPart(data=data, dt=dt, sub=sub, x_steps=x, stimuli_s=stim,
                     sigma=noise_sd(data.force_N))


class LeverProblem(Parts):
    """Lever recordings as one weighted residual of a trial model (module doc).

    The interface :func:`rig.identify.variants.fit.fit_model` takes
    (:class:`rig.identify.variants.problem.Problem`'s): ``parts``,
    ``forces``, ``residual``, ``per_recording``, ``set_defect``,
    ``evaluations``, ``n_real``, ``n_lin``, ``remeasure_noise``.

    Parameters
    ----------
    datas : sequence of rig.identify.lever.model.LeverData
        The recordings (identify's lever method's, :func:`rig.identify.lever.design.as_lever_data`).
    delays_s : sequence of float
        Each recording's delay, s (identify's fit).

    Each recording is run with its own integrator (a rig recording's; else
    implicitfast, :class:`rig.identify.lever.model.LeverData`).
    """

    def __init__(self, datas, delays_s):
        self.parts = [_part(d, dl) for d, dl in zip(datas, delays_s)]
        self.evaluations = 0
        self._cache: OrderedDict = OrderedDict()

    def run(self, p: LeverPart, muscle, nl):
        """The rig's lever run of one part (rig.engines.lever.LengthProgramResult)."""
        return run_length_program(muscle, p.x_steps, p.stimuli_s, p.dt,
                                  integrator=p.data.integrator, nonlinearity=nl)

    def forces(self, trials, fine: bool = False) -> list:
        """Force at each recording's samples (N), per trial ``(Muscle, Nonlinearity)``."""
        out = []
        for muscle, nl in trials:
            key = (muscle, LINEAR if nl is None else nl)
            if key not in self._cache:
                row = []
                for p in self.parts:
                    g = np.array(self.run(p, *key).force_N[::p.sub][:p.n_real], dtype=float)
                    g.flags.writeable = False
                    row.append(g)
                self.evaluations += 1
                self._cache[key] = row
                while len(self._cache) > max(CACHE_TRIALS, len(trials)):
                    self._cache.popitem(last=False)
            self._cache.move_to_end(key)
            out.append(self._cache[key])
        return out

    def residual(self, forces) -> np.ndarray:
        """``(g - F)/sigma`` of each recording, its mean (the offset) out, joined."""
        out = []
        for p, g in zip(self.parts, forces):
            e = (g - p.data.force_N) / p.sigma
            out.append(e - e.mean())
        return np.concatenate(out)

    def set_defect(self, muscle, nl) -> None:
        """Nothing to correct: every trial runs at the fine step (module doc)."""

    def remeasure_noise(self, forces) -> None:
        """Each ``sigma`` again: the second-difference estimate on ``forces``' residual."""
        for p, g in zip(self.parts, forces):
            p.sigma = noise_sd(np.asarray(g, dtype=float) - p.data.force_N)


def lever_reach(problem: LeverProblem, muscle) -> Scales:
    """The linear model's largest extensions, speed and active state on the recordings.

    From the rig's lever run of ``muscle`` on each recording: the parallel and
    series springs' extensions x1 and x2 (m), the contractile node's speed
    (differences of x1 per step, m/s) and the train's peak active state.
    """
    x1 = x2 = v1 = a = 0.0
    for p in problem.parts:
        try:
            r = problem.run(p, muscle, None)
        except DivergenceError:
            continue
        x1 = max(x1, float(np.max(np.abs(r.x1_m))))
        x2 = max(x2, float(np.max(np.abs(r.x2_m))))
        v1 = max(v1, float(np.max(np.abs(np.diff(r.x1_m)))) / p.dt)
        if p.stimuli_s.size:
            a = max(a, peak_active_state(p.stimuli_s, muscle.beta))
    return Scales(x1=x1, x2=x2, v1=v1, a=a)

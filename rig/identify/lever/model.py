"""The sampled model of a lever recording: force from the imposed length and the stimuli.

F = Hx(s) X(s) + Hu(s) U(s) + F0 (rig.theory.lever; Eq. 1 of
/work/shared/paper/EQUATIONS.md with the whole-muscle length x imposed), with

    Hx = ki (B s + kp)/(B s + kp + ki),   Hu = ki C/((s + beta)(B s + kp + ki)),

the muscle at rest at x = 0 before the first sample, and F0 the force's
unknown offset (a nuisance parameter). The stimuli act after a pure delay d
(electromechanical: the force starts a few ms after its stimulus), so Hu U
is driven by the stimuli at t_k + d: exact for impulses at any time
(rig.theory.lever.force_impulses). A recording whose length is held
(``held``: rig.identify.lever.design.LENGTH_HELD_M) is modelled at x = 0:
its measured length is the lever yielding to the force, not an input.
Three samplings of it:

* ``"closed"`` (:func:`force_closed`): rig.theory.lever.force_imposed, exact
  for x linear between the samples (a first-order hold) and for stimuli at
  any time: the model of a lab's recording (and of the independent generator);
* ``"stepped"`` (:func:`force_stepped`): the exact discrete map of MuJoCo's
  lever update, rig.theory.lever_map.length_map, for a rig recording (its
  samples one per step, ``average_steps`` 1): the rig's own step error is then
  in the model, so that noise-free recordings come back to round-off;
* ``"load"`` (:func:`force_load`): a load's recording (a spring, a mass, the
  clamp) fitted jointly with lever recordings of the same muscle: the
  transducer force g of Eq. (7) at its samples, exact (rig.theory.sampled.simulate
  of rig.theory.sampled.muscle_state_space; block means by their boxcar), from
  rest, no delay, the transducer's sign +1; a rig recording of a load
  (rig.identify.stepped.eligible) by the lti engine's exact map of MuJoCo's
  update instead (rig.identify.stepped.stepped_force: its step error in the
  model, as the lever's).

The stepped map is run as a cascade: the activation a (one first-order lag),
then the node (x1, v1) driven by x, a and the stimuli, mode by mode (its two
eigenvalues, ~1 - alpha dt and ~0, are far apart), each mode one
scipy.signal.lfilter pass: O(n) per evaluation, no Python loop over steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from rig.errors import ParameterError
from rig.model.params import Load, Muscle
from rig.theory.lever import force_imposed, force_impulses
from rig.theory.lever_map import length_map
from rig.theory.sampled import muscle_state_space, simulate

__all__ = ["LeverData", "force_closed", "force_stepped", "force_isometric", "force_load",
           "predict"]


@dataclass(frozen=True, eq=False)
class LeverData:
    """One lever recording as the fit sees it (SI).

    Attributes
    ----------
    name : str
        The recording (its file).
    t_s : numpy.ndarray
        Sample times from the first sample, s.
    x_m : numpy.ndarray
        Imposed length change per sample, m (rest at 0 before t_s[0]).
    force_N : numpy.ndarray
        Measured force per sample, N.
    stimulus_times_s : numpy.ndarray
        Stimulus times, s (may be empty).
    sampling : {"closed", "stepped", "load"}
        Which model samples it (module docstring).
    step_s : float or None
        The rig's step (``"stepped"``), s.
    integrator : str
        MuJoCo's integrator of a rig recording (``"stepped"``).
    load : Load or None
        A load's recording (``"load"``): its load.
    layout : rig.theory.sampled.StimulusLayout or None
        A load's recording: its stimuli against its samples.
    rig_recording : InputRecording or None
        A rig recording of a load whose stepped model the lti engine runs.
    held : bool
        The length is held (the model's x is 0; ``x_m`` keeps the measured yield).
    """

    name: str
    t_s: np.ndarray
    x_m: np.ndarray
    force_N: np.ndarray
    stimulus_times_s: np.ndarray
    sampling: str = "closed"
    step_s: float | None = None
    integrator: str = "implicitfast"
    load: Load | None = None
    layout: object = None
    rig_recording: object = None
    held: bool = False

    @property
    def n(self) -> int:
        """Samples."""
        return int(self.force_N.size)

    @property
    def interval_s(self) -> float:
        """The sample interval, s: the median step of ``t_s`` (0 for a single sample)."""
        return float(np.median(np.diff(self.t_s))) if self.t_s.size > 1 else 0.0

    @property
    def x_model_m(self) -> np.ndarray:
        """The length the model is driven by, m: ``x_m``, or zeros where ``held``."""
        return np.zeros_like(self.x_m) if self.held else self.x_m


def force_closed(muscle: Muscle, data: LeverData, delay_s: float = 0.0) -> np.ndarray:
    """F - F0 at the samples by the closed form (first-order hold, stimuli anywhere), N.

    The stimuli act at their times plus ``delay_s`` (s).
    """
    return force_imposed(muscle, data.t_s, data.x_model_m, data.stimulus_times_s + delay_s)


def _counts(data: LeverData) -> np.ndarray:
    """Stimuli per step of a rig recording (its stimuli are on the step grid)."""
    k = np.round(np.asarray(data.stimulus_times_s) / data.step_s).astype(np.int64)
    k = k[(k >= 0) & (k < data.n)]
    return np.bincount(k, minlength=data.n).astype(float)


def force_stepped(muscle: Muscle, data: LeverData) -> np.ndarray:
    """F - F0 by MuJoCo's lever map (rig.theory.lever_map, length mode), N.

    Row k is the state before step k (the engine's convention): z_0 at rest
    with a_0 = the stimuli of step 0, z_{k+1} = A z_k + b_x x_k + b_u c_{k+1},
    F_k = ki (x_k - x1_k). Equal to rig.theory.lever_map.run_lever_map's force
    to round-off (tests/identify/test_lever_model.py).
    """
    if data.step_s is None:
        raise ParameterError(f"{data.name}: the stepped model needs the rig's step dt_s",
                             arguments=("step_s",))
    lmap = length_map(muscle, data.step_s, data.integrator)
    A, bx = lmap.A, lmap.b_in
    bu = lmap.dmap.b * lmap.dmap.impulse_control
    c = _counts(data)
    # activation: a_0 = c_0, a_k = A_aa a_{k-1} + bu_a c_k
    w = bu[2] * c
    w[0] = c[0]
    a = scipy.signal.lfilter([1.0], [1.0, -A[2, 2]], w)
    # node: s_{k+1} = A_ss s_k + g_k, g_k = A_sa a_k + bx_s x_k + bu_s c_{k+1}, s_0 = 0
    nxt = np.append(c[1:], 0.0)
    g = (np.outer(A[:2, 2], a) + np.outer(bx[:2], data.x_model_m) + np.outer(bu[:2], nxt))
    lam, V = np.linalg.eig(A[:2, :2])
    q = np.linalg.solve(V, g.astype(complex))
    x1 = np.zeros(data.n)
    for i in range(2):
        qi = scipy.signal.lfilter([0.0, 1.0], [1.0, -lam[i]], q[i])
        x1 += (V[0, i] * qi).real
    return muscle.ki * (data.x_model_m - x1)


def force_isometric(gain: float, r1: float, r2: float, data: LeverData,
                    delay_s: float = 0.0) -> np.ndarray:
    """F - F0 at a held length: the stimuli's twitches G E(r1, r2, t - d), N (G = ki C/B).

    Hu = (ki C/B)/((s + beta)(s + alpha)) is symmetric in its two rates: with
    the length held, only G and the unordered pair {alpha, beta} are seen.
    Built on a muscle with B = 1, ki = kp = r1/2 (alpha = r1), beta = r2, by the
    closed form whatever the sampling: the stepped map's node mass depends on
    ki and kp apart, which a held length cannot tell (its step error, O(alpha
    dt), stays in this model).
    """
    surrogate = Muscle(ki=r1 / 2.0, kp=r1 / 2.0, B=1.0, C=2.0 * gain / r1, beta=r2)
    return force_impulses(surrogate, data.stimulus_times_s + delay_s, data.t_s)


def force_load(muscle: Muscle, data: LeverData) -> np.ndarray:
    """g - F0 of a load's recording: Eq. (7)'s transducer force at its samples, from rest, N.

    A rig recording's (``rig_recording``): the lti engine's stepped force.
    """
    if data.rig_recording is not None:
        from rig.identify.stepped import stepped_force
        return stepped_force(data.rig_recording, muscle)
    return simulate(muscle_state_space(muscle, data.load), data.layout)


def predict(muscle: Muscle, data: LeverData, offset_N: float = 0.0,
            delay_s: float = 0.0) -> np.ndarray:
    """The model's force at the recording's samples: its sampling's F plus the offset, N.

    ``delay_s`` (s) shifts the stimuli of a closed-form recording; the stepped
    and load samplings take none (their stimuli on the recording's own clock:
    a nonzero delay there is refused).
    """
    if data.sampling != "closed" and delay_s != 0.0:
        raise ParameterError(f"{data.name}: a delay of {delay_s:g} s on its {data.sampling!r} "
                             "model; allowed: 0 (its stimuli are on the recording's clock)",
                             arguments=("delay_s",))
    if data.sampling == "load":
        return force_load(muscle, data) + offset_N
    f = (force_stepped(muscle, data) if data.sampling == "stepped"
         else force_closed(muscle, data, delay_s))
    return f + offset_N

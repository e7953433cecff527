"""Where a recording's samples and stimuli fall on the simulation grid (for :mod:`.fit`).

A :class:`Plan` per recording holds one :class:`Step` per simulated step
size (dt, and dt/2 for the Richardson extrapolation) with the stimuli on
that grid and the weights that turn the grid's force into the recording's
samples:

* **Point samples** (a lab's acquisition): sample j is the force at grid
  point ``j * n_sub``.
* **Block means** (a rig recording logged with ``average_steps = W > 1``):
  the rig's sample j is the mean of its W steps at ``j*T + i*step_s``; here
  the grid is read at those times by linear interpolation (exact when the
  step is the rig's).
* **Ringing notch** (massless, undamped loads): a node of mass ``k dt**2``
  rings at omega = 1/dt, which semi-implicit Euler turns into a rotation by
  60 degrees a step (``cos theta = 1 - (omega dt)**2 / 2 = 1/2``), barely
  damped through the series spring: a first-order error of the massless
  idealisation (rig.model.builder.node_masses) that the paper's model does not have.
  The three-point filter ``g[i-1] - g[i] + g[i+1]`` has its zeros exactly
  there, gain 1 at 0 Hz and a second-order effect (``dt**2 g''``) on the
  slow response. Isometric loads (no load node) and loads with mass or
  damping (a physical, or damped, load node) are read unfiltered.

Stimuli between two grid points (a rig recording's, or an NWB event's, when
the step is coarser than their clock) are split between the two in
proportion to their distance: linear interpolation of the impulse, second
order in dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rig.errors import ParameterError
from rig.model.builder import check_dt
from rig.io.input_recording import InputRecording

__all__ = ["DEFAULT_MAX_STEP_S", "Plan", "STEP_TOLERANCE", "Step", "half_step",
           "plan_recordings"]

#: Largest step the default chooses, s.
DEFAULT_MAX_STEP_S = 1e-3
#: Relative tolerance for a step dividing a sample interval.
STEP_TOLERANCE = 1e-9
#: Largest pure delay accepted, s.
MAX_DELAY_S = 1.0


@dataclass(frozen=True, eq=False)
class Step:
    """One simulation step size for a recording.

    Attributes
    ----------
    n_sub : int
        Steps per sample interval.
    dt : float
        The step, s.
    lead : int
        Steps simulated before the first sample (the run starts at ``-lead * dt``).
    counts : numpy.ndarray of float
        Stimuli per grid point 0, 1, ... (point i at ``i * dt``); a stimulus
        between two points is split between them in proportion to its
        distance (linear interpolation: second order in dt).
    offsets, weights : numpy.ndarray
        Each sample ``j`` is ``sum(weights * g[j * n_sub + offsets])`` of the
        force ``g`` on the grid: a point sample, the ringing notch, or the
        block mean of a rig recording (module doc).
    """

    n_sub: int
    dt: float
    lead: int
    counts: np.ndarray
    offsets: np.ndarray
    weights: np.ndarray

    def n_steps(self, n_samples: int) -> int:
        """Steps to roll so that every grid point the samples read is simulated."""
        last = (n_samples - 1) * self.n_sub + int(self.offsets.max())
        return last + self.lead + 1


@dataclass(frozen=True, eq=False)
class Plan:
    """One recording on the simulation grid(s).

    Attributes
    ----------
    index : int
        Position among the inputs.
    rec : InputRecording
        The recording.
    interval_s : float
        Its sample interval, s.
    n_samples : int
        Samples fitted.
    steps : tuple of Step
        The step sizes simulated: one, or dt and dt/2 for the extrapolation.
    combine : tuple of float
        Weights of the steps' forces: ``(1,)``, or ``(-1, 2)`` (Richardson:
        ``2 g(dt/2) - g(dt)`` cancels the first-order error).
    notch : bool
        The load node's parasitic ringing is removed (module doc).
    block : bool
        Samples are block means (a rig recording with ``average_steps > 1``).
    placement_error_s : float
        Largest distance of a stimulus from the nearest grid point of the
        coarsest step, s (such stimuli are split, see :class:`Step`).
    basis : tuple of str
        Slow states whose free responses are eliminated (``act``, ``x1``, ``x``, ``v``).
    delay_s : float
        Pure delay added to every stimulus time (conduction, transducer), s.
    """

    index: int
    rec: InputRecording
    interval_s: float
    n_samples: int
    steps: tuple
    combine: tuple
    notch: bool
    block: bool
    placement_error_s: float
    basis: tuple
    delay_s: float = 0.0

    @property
    def dt(self) -> float:
        """The (coarsest) simulation step, s."""
        return self.steps[0].dt

    @property
    def n_sub(self) -> int:
        """Steps per sample at the coarsest step."""
        return self.steps[0].n_sub

    @property
    def n_linear(self) -> int:
        """Linear nuisances eliminated: one per free response, and the offset."""
        return len(self.basis) + 1


def _step(rec: InputRecording, n_sub: int, start_s: float, notch: bool,
          delay_s: float) -> Step:
    """The grid of ``n_sub`` steps per sample; the run starts ``start_s`` before sample 0."""
    T = float(rec.sample_interval_s)
    dt = T / n_sub
    n = rec.n_samples
    t = (np.asarray(rec.stimulus_times_s, dtype=float) + delay_s) / dt
    t = t[(t > -0.5) & (t < n * n_sub - 0.5)]
    lo = np.floor(t).astype(np.int64)
    frac = t - lo
    frac[np.abs(frac) < 1e-9] = 0.0
    frac[np.abs(frac - 1.0) < 1e-9] = 1.0
    counts = np.zeros(n * n_sub + 2)
    np.add.at(counts, np.clip(lo, 0, None), np.where(lo >= 0, 1.0 - frac, 0.0))
    np.add.at(counts, lo + 1, frac)
    if _block(rec):
        # the rig's sample j: the mean of its W steps at j*T + i*step_s, read from this
        # grid by linear interpolation (exact when dt == step_s)
        W, u = int(rec.average_steps), float(rec.step_s) / dt
        pos = np.arange(W) * u
        f = np.floor(pos + 1e-9).astype(np.int64)
        ph = np.clip(pos - f, 0.0, 1.0)
        base = np.zeros(int(f.max()) + 2)
        np.add.at(base, f, (1.0 - ph) / W)
        np.add.at(base, f + 1, ph / W)
        offsets = np.nonzero(base)[0]
        weights = base[offsets]
    else:
        offsets, weights = np.array([0]), np.array([1.0])
    if notch:
        # y[i-1] - y[i] + y[i+1] has zeros at exp(+-i pi/3), the ringing of a node of
        # mass k dt**2 (cos theta = 1 - (omega dt)**2 / 2 = 1/2), gain 1 at 0 Hz and
        # a second-order effect (dt**2 y'') on the slow response
        kern = {}
        for o, w in zip(offsets, weights):
            for d, c in ((-1, 1.0), (0, -1.0), (1, 1.0)):
                kern[o + d] = kern.get(o + d, 0.0) + c * w
        offsets = np.array(sorted(kern))
        weights = np.array([kern[o] for o in offsets])
    lead = max(1, int(round(start_s / dt)), 1 - int(offsets.min()))
    return Step(n_sub=int(n_sub), dt=dt, lead=lead, counts=counts, offsets=offsets,
                weights=weights)


def _plan(index: int, rec: InputRecording, dt: float | None, max_step_s: float,
          extrapolate: bool, notch: bool, delay_s: float) -> Plan:
    T = float(rec.sample_interval_s)
    if dt is None:
        n_sub = max(1, math.ceil(T / max_step_s * (1 - STEP_TOLERANCE)))
    else:
        dt = check_dt(dt)
        n_sub = round(T / dt)
        if n_sub < 1 or abs(n_sub * dt - T) > STEP_TOLERANCE * T:
            raise ParameterError(f"dt = {dt:g} s does not divide the sample interval "
                                 f"{T:g} s of {rec.file}; allowed: the interval over a whole "
                                 "number")
    step = check_dt(T / n_sub)
    n = rec.n_samples
    t = np.asarray(rec.stimulus_times_s, dtype=float) + delay_s
    inside = (t > -0.5 * step) & (t < (n * n_sub - 0.5) * step)
    if not inside.any():
        raise ParameterError(f"{rec.file}: no stimulus falls inside the record")
    err = float(np.max(np.abs(np.round(t[inside] / step) * step - t[inside])))
    load = rec.load
    basis = ("act", "x1") + (("x",) if (load.M > 0 or load.D > 0) else ()) \
        + (("v",) if load.M > 0 else ())
    notch = notch and not load.is_isometric and load.M == 0.0 and load.D == 0.0
    subs = (n_sub, 2 * n_sub) if extrapolate else (n_sub,)
    steps = tuple(_step(rec, k, _start_s(step, notch), notch, delay_s) for k in subs)
    return Plan(index=index, rec=rec, interval_s=T, n_samples=n, steps=steps,
                combine=(-1.0, 2.0) if extrapolate else (1.0,), notch=notch,
                block=_block(rec), placement_error_s=err, basis=basis, delay_s=delay_s)


def _block(rec: InputRecording) -> bool:
    return rec.average_steps > 1 and bool(rec.step_s)


def _start_s(step: float, notch: bool) -> float:
    """Where every step of a plan starts, s before sample 0: the same time for all (so that
    the free responses of dt and dt/2 start from the same state), early enough for the
    notch's g[-1] at the coarsest step."""
    return (2.0 if notch else 1.0) * step


def plan_recordings(inputs, dt: float | None, max_step_s: float, extrapolate: bool = False,
                    notch: bool = True, delay_s=0.0) -> list[Plan]:
    """A :class:`Plan` per recording (see :func:`rig.identify.sysid.identify_sysid` for ``dt``).

    ``notch=False`` reads the force as the rig logs it (for comparing with
    :func:`rig.engines.mujoco.simulate`); the notch applies to massless undamped loads
    only. ``delay_s``: one delay for all, or one per recording, s.
    """
    inputs = list(inputs)
    delays = list(delay_s) if np.ndim(delay_s) else [delay_s] * len(inputs)
    if len(delays) != len(inputs):
        raise ParameterError(f"delay_s: {len(delays)} delays for {len(inputs)} recordings; "
                             "give one, or one per recording")
    out = []
    for i, (r, d) in enumerate(zip(inputs, delays)):
        d = float(d)
        if not (math.isfinite(d) and 0.0 <= d <= MAX_DELAY_S):
            raise ParameterError(f"delay_s = {d!r} s is out of range; allowed: 0 to "
                                 f"{MAX_DELAY_S:g} s")
        out.append(_plan(i, r, dt, max_step_s, extrapolate, notch, d))
    return out


def half_step(plans) -> list[Plan]:
    """The same recordings, every step halved."""
    out = []
    for p in plans:
        steps = tuple(_step(p.rec, 2 * s.n_sub, _start_s(p.dt, p.notch), p.notch, p.delay_s)
                      for s in p.steps)
        out.append(replace(p, steps=steps))
    return out

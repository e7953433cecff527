"""The rig's MuJoCo model as :mod:`mujoco.sysid` sees it: builder, rollouts, residual.

Used by :mod:`rig.identify.sysid`. One :class:`Problem` holds, for one choice
of simulation step, a :class:`mujoco.sysid.ModelSequences` per recording and
the residual closure of :func:`mujoco.sysid.build_residual_fn` with three
hooks, all of them the rig's conventions (:mod:`rig.model`, :mod:`rig.simulate`):

* ``build_model``: the spec of :func:`rig.model.build_spec` for the trial
  muscle and the recording's load, so the node masses follow the trial ki and
  kp (``m = k dt**2``, :func:`rig.model.node_masses`) and nothing of the
  physics is restated here. Two changes make it fit for a fixed control
  signal: the actuator's gain is ``C / (1 - exp(-beta dt))`` and the control
  is the number of stimuli, so one stimulus still adds exactly C to the force
  (the rig writes the same product as control ``1 / (1 - exp(-beta dt))``
  times gain C, which would put beta into the data); and a fixed tendon of no
  stiffness, ``-ke x`` (Eq. 6) or for the isometric clamp ``-ki x1``
  (``g = ki x2``, Eq. 20), with a ``tendonpos`` sensor, reads the transducer
  force in N. Neither changes the motion.
* ``custom_rollout``: the forced response from rest, with the control of the
  step into grid point i carrying the stimuli of point i (so the active state
  at t_i holds them: the rig's convention), and beside it the free responses
  from one unit of each slow state (active state; x1; x where the load has
  mass or damping; dx/dt where it has mass), all in one ``mujoco.rollout``
  call. The simulation starts one step before the first sample; MuJoCo's
  sensors are computed from the state at the start of each step, so sensor
  row i + 1 is grid point i.
* ``modify_residual``: the force at the sample times (point samples, or the
  mean over each sample's steps for a rig recording logged as block means),
  the recording's sign applied, and the free responses plus a constant (the
  unknown state at the first sample, which a lab's running train leaves
  anywhere, and the DC offset) eliminated by linear least squares (variable
  projection): the residual is that of the best such fit, over the
  recording's weight.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from ..compat import set_tendon_stiffness
from ..errors import ParameterError
from ..model import build_spec, check_dt
from ..params import Muscle
from .inputs import InputRecording

__all__ = ["DEFAULT_MAX_STEP_S", "INTEGRATOR", "NAMES", "Plan", "Problem", "SYSID_HINT",
           "import_sysid", "muscle_from_x", "plan_recordings"]

#: The muscle parameters, in order.
NAMES = ("ki", "kp", "B", "C", "beta")
#: Largest step the default chooses, s.
DEFAULT_MAX_STEP_S = 1e-3
#: The rig's integrator (implicit tendon damping: the light dashpot node is stable).
INTEGRATOR = "implicitfast"
#: How to get mujoco.sysid.
SYSID_HINT = "pip install 'virtual-muscle-rig[sysid]'"
#: Name of the transducer tendon and sensor added to the spec.
TRANSDUCER = "transducer_force"
#: Relative tolerance for a step dividing a sample interval.
STEP_TOLERANCE = 1e-9
#: A fit has converged when this many iterations in a row each lower the cost by less
#: than STALL_REDUCTION of it (a rank-deficient problem drifts along its null space and
#: never meets the step tolerance).
STALL_ITERATIONS = 3
STALL_REDUCTION = 1e-9
#: Half-width of the central differences of the final Jacobian, log units.
CENTRAL_STEP = 1e-5


class _Stalled(Exception):
    """Raised from the optimizer's callback to end a fit whose cost no longer falls."""

    def __init__(self, x: np.ndarray) -> None:
        super().__init__("stalled")
        self.x = x


def import_sysid():
    """``mujoco.sysid``, or a ParameterError naming the extra to install."""
    try:
        import mujoco.sysid as sysid
    except ImportError as exc:
        raise ParameterError(f"method 'sysid' needs mujoco.sysid, which is not installed "
                             f"({exc}); install it with {SYSID_HINT}") from None
    # mujoco.sysid's __init__ swallows a missing dependency of its own and exports nothing
    if not all(hasattr(sysid, n) for n in ("ParameterDict", "ModelSequences", "optimize",
                                           "build_residual_fn")):
        raise ParameterError("method 'sysid' needs mujoco.sysid with its dependencies, which "
                             f"are not all installed; install them with {SYSID_HINT}")
    return sysid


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


def _step(rec: InputRecording, n_sub: int, lead_s: float, notch: bool) -> Step:
    T = float(rec.interval_s)
    dt = T / n_sub
    n = rec.n_samples
    t = np.asarray(rec.stimulus_times_s, dtype=float) / dt
    t = t[(t > -0.5) & (t < n * n_sub - 0.5)]
    lo = np.floor(t).astype(np.int64)
    frac = t - lo
    frac[np.abs(frac) < 1e-9] = 0.0
    frac[np.abs(frac - 1.0) < 1e-9] = 1.0
    counts = np.zeros(n * n_sub + 2)
    np.add.at(counts, np.clip(lo, 0, None), np.where(lo >= 0, 1.0 - frac, 0.0))
    np.add.at(counts, lo + 1, frac)
    if rec.average_steps > 1 and rec.step_s:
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
    lead = max(1, int(round(lead_s / dt)), 1 - int(offsets.min()))
    return Step(n_sub=int(n_sub), dt=dt, lead=lead, counts=counts, offsets=offsets,
                weights=weights)


def _plan(index: int, rec: InputRecording, dt: float | None, max_step_s: float,
          extrapolate: bool, notch: bool) -> Plan:
    T = float(rec.interval_s)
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
    t = np.asarray(rec.stimulus_times_s, dtype=float)
    inside = (t > -0.5 * step) & (t < (n * n_sub - 0.5) * step)
    if not inside.any():
        raise ParameterError(f"{rec.file}: no stimulus falls inside the record")
    err = float(np.max(np.abs(np.round(t[inside] / step) * step - t[inside])))
    load = rec.load
    basis = ("act", "x1") + (("x",) if (load.M > 0 or load.D > 0) else ()) \
        + (("v",) if load.M > 0 else ())
    notch = notch and not load.is_isometric and load.M == 0.0 and load.D == 0.0
    subs = (n_sub, 2 * n_sub) if extrapolate else (n_sub,)
    steps = tuple(_step(rec, k, step, notch) for k in subs)
    return Plan(index=index, rec=rec, interval_s=T, n_samples=n, steps=steps,
                combine=(-1.0, 2.0) if extrapolate else (1.0,), notch=notch,
                block=rec.average_steps > 1, placement_error_s=err, basis=basis)


def plan_recordings(inputs, dt: float | None, max_step_s: float, extrapolate: bool = False,
                    notch: bool = True) -> list[Plan]:
    """A :class:`Plan` per recording (see :func:`rig.identify.sysid.identify_sysid` for ``dt``).

    ``notch=False`` reads the force as the rig logs it (for comparing with
    :func:`rig.simulate.simulate`); the notch applies to massless undamped loads only.
    """
    return [_plan(i, r, dt, max_step_s, extrapolate, notch) for i, r in enumerate(inputs)]


def half_step(plans) -> list[Plan]:
    """The same recordings, every step halved."""
    out = []
    for p in plans:
        steps = tuple(_step(p.rec, 2 * s.n_sub, p.dt, p.notch) for s in p.steps)
        out.append(replace(p, steps=steps))
    return out


def muscle_from_x(x: np.ndarray, fixed: dict) -> Muscle:
    """The muscle of a log-parameter vector (free parameters in NAMES order), SI."""
    vals, i = {}, 0
    for n in NAMES:
        if n in fixed:
            vals[n] = fixed[n]
        else:
            vals[n] = float(np.exp(x[i]))
            i += 1
    return Muscle(**vals)


def fitting_spec(muscle: Muscle, load, dt: float) -> mujoco.MjSpec:
    """The rig's spec for ``muscle`` under ``load`` at step ``dt``, made fit for sysid (module doc)."""
    spec = build_spec(muscle, load, dt, INTEGRATOR)
    act = spec.actuator("active_state")
    act.gainprm[0] = muscle.C / -math.expm1(-muscle.beta * dt)
    for s in list(spec.sensors):
        spec.delete(s)
    tendon = spec.add_tendon(name=TRANSDUCER)
    set_tendon_stiffness(tendon, 0.0)
    if load.is_isometric:
        tendon.wrap_joint("x1", -muscle.ki)        # g = ki x2 = -ki x1 (x = 0), Eq. (20)
    else:
        tendon.wrap_joint("x", -load.ke)           # g = -ke x, Eq. (6)
    spec.add_sensor(name=TRANSDUCER, type=mujoco.mjtSensor.mjSENS_TENDONPOS,
                    objtype=mujoco.mjtObj.mjOBJ_TENDON, objname=TRANSDUCER)
    return spec


def _state(model: mujoco.MjModel, time_s: float, qpos: dict | None = None,
           qvel: dict | None = None, act: float = 0.0) -> np.ndarray:
    """A ``mjSTATE_FULLPHYSICS`` vector: joint positions/velocities by joint name."""
    data = mujoco.MjData(model)
    data.time = time_s
    data.act[0] = act
    for values, target, adr in ((qpos or {}, data.qpos, model.jnt_qposadr),
                                (qvel or {}, data.qvel, model.jnt_dofadr)):
        for name, v in values.items():
            target[adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, out, spec)
    return out


def basis_states(model: mujoco.MjModel, muscle: Muscle, plan: Plan, t0: float) -> list:
    """Initial states of the free responses (one unit of each slow state), at t = -dt.

    For a massless, undamped load the x1 response starts with the load node
    at its static balance, ``x = ki x1 / (ki + ke)``, so that only the slow
    mode is excited; the scale of each is immaterial (the fit is linear in them).
    """
    load = plan.rec.load
    out = []
    for b in plan.basis:
        if b == "act":
            out.append(_state(model, t0, act=1.0))
        elif b == "x1":
            q = {"x1": 1e-3}
            if not load.is_isometric and "x" not in plan.basis:
                q["x"] = muscle.ki / (muscle.ki + load.ke) * 1e-3
            out.append(_state(model, t0, qpos=q))
        elif b == "x":
            out.append(_state(model, t0, qpos={"x": 1e-3}))
        else:
            out.append(_state(model, t0, qvel={"x": 1e-2}))
    return out


class Problem:
    """The recordings at one choice of step, as mujoco.sysid residuals (module doc).

    Attributes
    ----------
    weights : numpy.ndarray
        Per recording, the scale its residual is divided by, N (default: the
        force's standard deviation).
    signs : numpy.ndarray
        Per recording, +1, or -1 for an inverted transducer.
    evaluations, steps : int
        Parameter vectors evaluated and MuJoCo steps taken so far.
    """

    integrator = INTEGRATOR

    def __init__(self, sysid, plans, fixed: dict, threads: int | None = None) -> None:
        self.sysid = sysid
        self.plans = list(plans)
        self.fixed = dict(fixed)
        self.free = [n for n in NAMES if n not in fixed]
        self.threads = max(1, int(threads or os.cpu_count() or 1))
        self.weights = np.array([float(np.std(p.rec.force_N)) or 1.0 for p in self.plans])
        self.signs = np.ones(len(self.plans))
        self.evaluations = 0
        self.steps = 0
        self.free_gain = False
        self.gains = np.ones(len(self.plans))
        self._by_spec, self._by_control, self._by_measured = {}, {}, {}
        self.sequences = []
        probe = Muscle(ki=1.0, kp=1.0, B=1.0, C=1.0, beta=1.0)
        for p in self.plans:
            st = p.steps[0]
            spec = fitting_spec(probe, p.rec.load, st.dt)
            model = spec.compile()
            nctrl = st.n_steps(p.n_samples) + 1       # and the row sysid's arrays drop
            ctrl = np.zeros((nctrl, 1))
            m = min(nctrl - st.lead + 1, st.counts.size)
            ctrl[st.lead - 1:st.lead - 1 + m, 0] = st.counts[:m]
            control = sysid.TimeSeries((np.arange(nctrl) - st.lead) * st.dt, ctrl)
            measured = sysid.TimeSeries(
                np.arange(p.n_samples) * p.interval_s, p.rec.force_N[:, None].astype(float),
                {TRANSDUCER: (sysid.SignalType.MjSensor, np.array([0]))})
            seq = sysid.ModelSequences(p.rec.file or f"recording {p.index}", spec,
                                       p.rec.file or str(p.index),
                                       _state(model, -st.lead * st.dt), control, measured)
            self._by_spec[id(seq.spec)] = p
            self._by_control[id(control)] = p
            self._by_measured[id(measured)] = p
            self.sequences.append(seq)
        self.residual_fn = sysid.build_residual_fn(
            models_sequences=self.sequences, build_model=self._build,
            custom_rollout=self._rollout, modify_residual=self._modify,
            n_threads=self.threads, resample_true=False)
        self._params = self._parameter_dict(np.zeros(len(self.free)), 1.0)

    # --- mujoco.sysid hooks ---------------------------------------------------------
    def _muscle(self, params) -> Muscle:
        return muscle_from_x(np.array([params[n].value[0] for n in self.free]), self.fixed)

    def _build(self, params, spec) -> mujoco.MjModel:
        plan = self._by_spec[id(spec)]
        if plan.index == 0:
            self.evaluations += 1
        return fitting_spec(self._muscle(params), plan.rec.load, plan.steps[0].dt).compile()

    def _roll_step(self, plan: Plan, k: int, models, muscles, datas) -> np.ndarray:
        """Forced and free forces at the samples for step ``k``: (n_models, n_samples, 1 + n_basis)."""
        st = plan.steps[k]
        nstep = st.n_steps(plan.n_samples)
        t0 = -st.lead * st.dt
        init, batch = [], []
        for model, muscle in zip(models, muscles):
            states = [_state(model, t0)] + basis_states(model, muscle, plan, t0)
            init += states
            batch += [model] * len(states)
        nb = 1 + len(plan.basis)
        ctrl = np.zeros((len(init), nstep, 1))
        m = min(nstep - st.lead + 1, st.counts.size)
        # the control of the step into grid point i carries the stimuli of point i
        ctrl[::nb, st.lead - 1:st.lead - 1 + m, 0] = st.counts[:m]
        _, sens = mj_rollout.rollout(batch, datas, np.array(init), ctrl)
        self.steps += len(init) * nstep
        g = sens[:, :, 0]                          # row r is grid point r - lead
        rows = np.arange(plan.n_samples) * st.n_sub + st.lead
        out = np.zeros((len(init), plan.n_samples))
        for o, w in zip(st.offsets, st.weights):
            out += w * g[:, rows + o]
        return out.reshape(len(models), nb, plan.n_samples).transpose(0, 2, 1)

    def _rollout(self, *, models, datas, control_signal, initial_states, param_dicts,
                 **_mappings):
        sysid = self.sysid
        plan = self._by_control[id(control_signal[0])]
        muscles = [self._muscle(pd) for pd in param_dicts]
        total = 0.0
        for k, c in enumerate(plan.combine):
            ms = models if k == 0 else [
                fitting_spec(mu, plan.rec.load, plan.steps[k].dt).compile() for mu in muscles]
            total = total + c * self._roll_step(plan, k, ms, muscles, datas)
        times = np.arange(plan.n_samples) * plan.interval_s
        return [sysid.SystemTrajectory(
            model=model, control=control_signal[i],
            sensordata=sysid.TimeSeries(times, total[i]), initial_state=initial_states[i],
            state=sysid.TimeSeries(times, np.column_stack([times, total[i]])))
            for i, model in enumerate(models)]

    def _modify(self, params, pred, measured, model, return_pred_all, state=None, **_kw):
        plan = self._by_measured[id(measured)]
        s = pred.data                              # forced, free responses at the samples
        y = self.signs[plan.index] * measured.data[:, 0]
        forced, design = s[:, 0], np.column_stack([s[:, 1:], np.ones(plan.n_samples)])
        if self.free_gain:
            design = np.column_stack([forced, design])
            target = y
        else:
            target = y - forced
        norms = np.linalg.norm(design, axis=0)
        norms[norms == 0.0] = 1.0
        coef, *_ = np.linalg.lstsq(design / norms, target, rcond=None)
        r = target - (design / norms) @ coef
        if self.free_gain:
            self.gains[plan.index] = coef[0] / norms[0]
        fitted = self.sysid.TimeSeries(measured.times,
                                       (self.signs[plan.index] * (y - r))[:, None],
                                       measured.signal_mapping)
        return r / self.weights[plan.index], fitted, measured

    # --- parameters, residuals, fits ------------------------------------------------
    def _parameter_dict(self, x0: np.ndarray, box: float):
        sysid = self.sysid
        pd = sysid.ParameterDict()
        i = 0
        for n in NAMES:
            if n in self.fixed:
                v = math.log(self.fixed[n])
                pd.add(sysid.Parameter(n, v, v - 1.0, v + 1.0, frozen=True))
            else:
                pd.add(sysid.Parameter(n, x0[i], x0[i] - box, x0[i] + box))
                i += 1
        return pd

    def residual(self, x: np.ndarray) -> np.ndarray:
        """The stacked weighted residual at log-parameters ``x`` (p,) or columns (p, m)."""
        res, _, _ = self.residual_fn(np.asarray(x, dtype=float), self._params)
        return np.concatenate(res)

    def start_gains(self, muscle: Muscle) -> np.ndarray:
        """Per recording, the least-squares gain of the forced force at ``muscle``."""
        x = np.array([math.log(getattr(muscle, n)) for n in self.free])
        self.free_gain = True
        try:
            self.residual(x)
        finally:
            self.free_gain = False
        return self.gains.copy()

    def set_signs(self, signs) -> None:
        """Set each recording's transducer sign (+1 or -1)."""
        self.signs = np.asarray(signs, dtype=float)

    def fit(self, x: np.ndarray, center: np.ndarray, box: float, max_iter: int,
            tick=None, xtol: float = 1e-8, ridge: float = 0.0) -> tuple[np.ndarray, dict]:
        """:func:`mujoco.sysid.optimize` from ``x`` in the box ``center +- box`` (log units).

        ``ridge > 0`` appends ``ridge * ||J(x)|| * (x - center)`` to the residual
        (``J`` the Jacobian at the stage's start): it pins the directions the
        recordings do not see (a rank-deficient problem) near the start.
        """
        params = self._parameter_dict(center, box)
        residual_fn = self.residual_fn
        if ridge > 0.0:
            ridge = ridge * float(np.linalg.norm(self.jacobian(x), 2))


            def residual_fn(xv, pd, **kw):
                res, preds, recs = self.residual_fn(xv, pd, **kw)
                d = xv - (center if xv.ndim == 1 else center[:, None])
                return list(res) + [ridge * d], preds, recs
        params.update_from_vector(np.clip(x, center - box, center + box))
        out = io.StringIO()
        state = {"n": 0, "flat": 0}

        def callback(trace):
            state["n"] = len(trace)
            if tick is not None:
                tick(len(trace))
            last = trace[-1]
            flat = last.reduction <= STALL_REDUCTION * max(float(last.objective), 1e-300)
            state["flat"] = state["flat"] + 1 if flat else 0
            if state["flat"] >= STALL_ITERATIONS:
                raise _Stalled(np.array(last.candidate, dtype=float).ravel())

        try:
            opt, _ = self.sysid.optimize(params, residual_fn, optimizer="mujoco",
                                         verbose=False, max_iters=int(max_iter), output=out,
                                         iter_callback=callback, xtol=xtol)
        except _Stalled as stop:
            return stop.x, {"converged": True, "iterations": state["n"],
                            "message": (f"the cost stopped falling ({STALL_ITERATIONS} "
                                        f"iterations each lowered it by < {STALL_REDUCTION:g} "
                                        "relative)")}
        last = [ln for ln in out.getvalue().splitlines() if ln.startswith("Terminated")]
        message = last[-1] if last else "no termination message"
        converged = ("norm(dx) < tol" in message) or ("norm(gradient) < tol" in message)
        return opt.as_vector(), {"converged": converged, "message": message,
                                 "iterations": max(0, state["n"] - 1)}

    def same_grid(self, other: "Problem") -> bool:
        """Both problems simulate every recording at the same steps."""
        return all([s.n_sub for s in a.steps] == [s.n_sub for s in b.steps]
                   for a, b in zip(self.plans, other.plans))

    def per_recording(self, r: np.ndarray) -> list:
        """Split a stacked residual into recordings."""
        cuts = np.cumsum([p.n_samples for p in self.plans])[:-1]
        return np.split(r, cuts)

    def residual_std(self, x: np.ndarray) -> np.ndarray:
        """Per recording, the standard deviation of its (unweighted) residual, N."""
        r = self.residual(x)
        return np.array([max(float(np.sqrt(np.sum(ri ** 2) / (ri.size - p.n_linear))) * w,
                             1e-12 * float(np.std(p.rec.force_N)))
                         for ri, p, w in zip(self.per_recording(r), self.plans, self.weights)])

    def jacobian(self, x: np.ndarray, h: float = CENTRAL_STEP) -> np.ndarray:
        """Central-difference Jacobian in log units (all 2p columns in one batched call)."""
        p = x.size
        X = np.concatenate([x[:, None] + h * np.eye(p), x[:, None] - h * np.eye(p)], axis=1)
        R = self.residual(X)
        return (R[:, :p] - R[:, p:]) / (2 * h)

    def final(self, x: np.ndarray) -> dict:
        """Residual, Jacobian and linear-nuisance count at ``x``."""
        return {"residual": self.residual(x), "jacobian": self.jacobian(x),
                "n_linear": int(sum(p.n_linear for p in self.plans))}

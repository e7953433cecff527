"""The rig's MuJoCo model as :mod:`mujoco.sysid` sees it: builder, rollouts, residual.

Used by :mod:`.fit`. One :class:`Problem` holds, for one choice
of simulation step, a :class:`mujoco.sysid.ModelSequences` per recording and
the residual closure of :func:`mujoco.sysid.build_residual_fn` with three
hooks, all of them the rig's conventions (:mod:`rig.model.builder`, :mod:`rig.engines.mujoco`):

* ``build_model``: :func:`rig.identify.sysid.spec.fitting_spec`, the rig's own spec
  (:func:`rig.model.builder.build_spec`) for the trial muscle and the
  recording's load, with a control of stimuli and a transducer sensor
  (:mod:`.spec`).
* ``custom_rollout``: for each trial (a finite-difference column), the
  forced response from rest, with the control of the step into grid point i
  carrying the stimuli of point i (so the active state at t_i holds them: the
  rig's convention), and beside it the free responses from one unit of each
  slow state (active state; x1; x where the load has mass or damping; dx/dt
  where it has mass), batched into ``mujoco.rollout`` calls; with the
  extrapolation, the same again at dt/2, combined as ``2 g(dt/2) - g(dt)``.
  The run starts ``lead`` steps before the first sample (the same time for
  both steps); MuJoCo computes its sensors from the state at the start of
  each step, so sensor row r is grid point ``r - lead``. The grid is read at
  the samples as :mod:`.plan` says (point samples, block means, notch).
* ``modify_residual``: the recording's sign applied, the free responses plus
  a constant (the unknown state at the first sample, which a lab's running
  train leaves anywhere, and the DC offset) are eliminated by linear least
  squares (variable projection), and the residual of that fit is divided by
  the recording's weight.
"""

from __future__ import annotations

import io
import math
import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from rig.model.params import Muscle
from rig.engines.mujoco import mujoco_warnings_captured
from rig.identify.fixed import NAMES
from rig.identify.sysid.plan import Plan
from rig.identify.sysid.spec import (INTEGRATOR, TRANSDUCER, basis_states, fitting_spec,
                                     muscle_from_x, slowest_decay, state_vector)

__all__ = ["Problem"]

#: A fit has converged when this many iterations in a row each lower the cost by less
#: than STALL_REDUCTION of it (a rank-deficient problem drifts along its null space and
#: never meets the step tolerance).
STALL_ITERATIONS = 3
STALL_REDUCTION = 1e-9
#: The free responses are rolled until their slowest mode has decayed by exp(-this).
HORIZON_DECAY = 40.0
#: Half-width of the central differences of the final Jacobian, log units.
CENTRAL_STEP = 1e-5


class _Stalled(Exception):
    """Raised from the optimizer's callback to end a fit whose cost no longer falls."""

    def __init__(self, x: np.ndarray) -> None:
        super().__init__("stalled")
        self.x = x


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
        self.weights = np.array([float(np.std(p.rec.g_N)) or 1.0 for p in self.plans])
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
                np.arange(p.n_samples) * p.interval_s, p.rec.g_N[:, None].astype(float),
                {TRANSDUCER: (sysid.SignalType.MjSensor, np.array([0]))})
            seq = sysid.ModelSequences(p.rec.file or f"recording {p.index}", spec,
                                       p.rec.file or str(p.index),
                                       state_vector(model, -st.lead * st.dt), control, measured)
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
        """Forced and free forces at the samples for step ``k``, (models, samples, 1 + basis).

        The free responses are rolled only until their slowest mode (the trial
        muscle's slowest pole under this load, Eq. 7) has decayed by
        ``exp(-HORIZON_DECAY)``; they are zero after that.
        """
        st = plan.steps[k]
        nstep = st.n_steps(plan.n_samples)
        t0 = -st.lead * st.dt
        nb = 1 + len(plan.basis)
        rows = np.arange(plan.n_samples) * st.n_sub + st.lead
        out = np.zeros((len(models), nb, plan.n_samples))
        ctrl = np.zeros((len(models), nstep, 1))
        m = min(nstep - st.lead + 1, st.counts.size)
        # the control of the step into grid point i carries the stimuli of point i
        ctrl[:, st.lead - 1:st.lead - 1 + m, 0] = st.counts[:m]
        forced = [state_vector(model, t0) for model in models]
        free = [basis_states(model, mu, plan, t0) for model, mu in zip(models, muscles)]
        decay = min(slowest_decay(mu, plan.rec.load) for mu in muscles)
        nfree = nstep if not decay > 0 else min(
            nstep, int(math.ceil(HORIZON_DECAY / decay / st.dt)) + st.lead + 1)
        for which, init, n, c in (("forced", forced, nstep, ctrl),
                                  ("free", [s for f in free for s in f], nfree,
                                   np.zeros((1, nfree, 1)))):
            batch = list(models) if which == "forced" else \
                [mdl for mdl, f in zip(models, free) for _ in f]
            _, sens = mj_rollout.rollout(batch, datas, np.array(init), c)
            self.steps += len(init) * n
            g = np.zeros((len(init), nstep))
            g[:, :n] = sens[:, :, 0]                  # row r is grid point r - lead
            val = np.zeros((len(init), plan.n_samples))
            for o, w in zip(st.offsets, st.weights):
                val += w * g[:, rows + o]
            if which == "forced":
                out[:, 0] = val
            else:
                out[:, 1:] = val.reshape(len(models), nb - 1, plan.n_samples)
        return out.transpose(0, 2, 1)

    def _rollout(self, *, models, datas, control_signal, initial_states, param_dicts,
                 **_mappings):
        sysid = self.sysid
        plan = self._by_control[id(control_signal[0])]
        muscles = [self._muscle(pd) for pd in param_dicts]
        total = 0.0
        # MuJoCo's warnings (bad qacc at a wild trial) to the rig, not stderr, while stepping
        with mujoco_warnings_captured():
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
        if not (np.all(np.isfinite(design)) and np.all(np.isfinite(target))):
            # a trial the integrator could not carry: a non-finite residual, which the
            # optimizer rejects (it retries with a shorter step)
            r = np.full(plan.n_samples, np.nan)
            return r, self.sysid.TimeSeries(measured.times, r[:, None],
                                            measured.signal_mapping), measured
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
            if n in self.fixed:         # held: frozen, at its SI value (may be kp = 0)
                v = self.fixed[n]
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

    def forced(self, muscle: Muscle) -> list:
        """Per recording, the model's force at the samples from rest (no sign, no
        nuisances), N: what the residual compares with the data."""
        x = np.array([math.log(getattr(muscle, n)) for n in self.free])
        pd = self._parameter_dict(x, 1.0)
        out = []
        for seq, _plan in zip(self.sequences, self.plans):
            model = self._build(pd, seq.spec)
            traj = self._rollout(models=[model], datas=[mujoco.MjData(model)],
                                 control_signal=[seq.control[0]],
                                 initial_states=[seq.initial_state[0]], param_dicts=[pd])
            out.append(np.array(traj[0].sensordata.data[:, 0]))
        return out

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
        weight = ridge * float(np.linalg.norm(self.jacobian(x), 2)) if ridge > 0.0 else 0.0

        def ridged(xv, pd, **kw):
            res, preds, recs = self.residual_fn(xv, pd, **kw)
            d = xv - (center if xv.ndim == 1 else center[:, None])
            return list(res) + [weight * d], preds, recs

        residual_fn = ridged if weight > 0.0 else self.residual_fn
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

    def per_recording(self, r: np.ndarray) -> list:
        """Split a stacked residual into recordings."""
        cuts = np.cumsum([p.n_samples for p in self.plans])[:-1]
        return np.split(r, cuts)

    def residual_std(self, x: np.ndarray) -> np.ndarray:
        """Per recording, the standard deviation of its (unweighted) residual, N."""
        r = self.residual(x)
        return np.array([max(float(np.sqrt(np.sum(ri ** 2) / (ri.size - p.n_linear))) * w,
                             1e-12 * float(np.std(p.rec.g_N)))
                         for ri, p, w in zip(self.per_recording(r), self.plans, self.weights)])

    def jacobian(self, x: np.ndarray, h: float = CENTRAL_STEP) -> np.ndarray:
        """Central-difference Jacobian in log units (all 2p columns in one batched call)."""
        p = x.size
        X = np.concatenate([x[:, None] + h * np.eye(p), x[:, None] - h * np.eye(p)], axis=1)
        R = self.residual(X)
        return (R[:, :p] - R[:, p:]) / (2 * h)

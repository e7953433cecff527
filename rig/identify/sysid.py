"""Time-domain identification with MuJoCo in the loop, through ``mujoco.sysid``.

:func:`identify_sysid` fits the five muscle parameters (ki, kp, B, C, beta;
``fix`` holds some) to every recording at once by running the rig's own
MuJoCo model (:func:`rig.model.build_spec`, ``models/muscle.xml``) under each
recording's load with the recorded stimuli, and comparing its transducer
force (Eq. 6, g = -ke x; the isometric clamp's g = -ki x1, Eq. 20) with the
recorded one sample by sample. The machinery is mujoco.sysid's (optional
extra ``[sysid]``): a :class:`~mujoco.sysid.ParameterDict` of log-parameters
(a held one frozen), one :class:`~mujoco.sysid.ModelSequences` per recording,
:func:`~mujoco.sysid.build_residual_fn` with the rig's model builder as its
``build_model`` and :func:`~mujoco.sysid.optimize` (MuJoCo's box-bounded
Levenberg-Marquardt, whose finite-difference columns roll out in one batched
``mujoco.rollout`` call). The model, the sampling and the nuisances are in
:mod:`.sysid_model`; this module runs the fit and reports it.

Intervals: Wald intervals in log space, ``exp(log v +- t se)``, from the
Gauss-Newton covariance ``s2 (J^T J)^-1`` of the weighted, projected residual
(the transient coefficients and offsets marginalised, Golub & Pereyra 1973),
each recording weighted by its own residual standard deviation (a refit after
the first fit), ``s2`` the pooled residual variance with ``n - p - n_linear``
degrees of freedom and Student's t. This is
:func:`mujoco.sysid.calculate_intervals`'s formula with the linear nuisances
counted in the degrees of freedom, done through the SVD of the scaled
Jacobian so that a rank-deficient one is detected instead of inverted.

What the loads determine is checked, not assumed: a parameter (or k, Eq. 16)
whose log-gradient has a component above :data:`NULL_COMPONENT_TOL` in a
direction whose singular value, over the largest, is below
:data:`RANK_TOL` (``cond(J^T J)`` above ``1 / RANK_TOL**2``) is reported as
null with the reason. One elastic load also leaves beta null: Eq. (8) is
symmetric in its two rates, so which one is beta is not determined globally,
even where the Jacobian is locally regular in it.

Discretisation. The model runs at a step ``dt`` (an integer fraction of each
recording's sample interval); semi-implicit Euler with nodes of mass
``k dt**2`` has a first-order error, which biases the estimate by roughly
``rate * dt / 2`` relative on the rates it resolves (about 4 % for the
isometric alpha of a stiff muscle, 78 1/s, at 1 ms). Every fit reports its own
estimate of that bias (``diagnostics.dt_bias``): the Gauss-Newton shift of
the estimate when the model is re-run at ``dt / 2`` at the optimum, doubled
(first order: the bias at dt is twice the change from dt to dt/2).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .. import closed_form as cf
from ..errors import ParameterError
from ..params import Muscle, preset
from .inputs import InputRecording
from .result import PARAMETER_KEYS, Estimate, clean
from .sysid_model import (DEFAULT_MAX_STEP_S, NAMES, Problem, half_step, import_sysid,
                          plan_recordings)

__all__ = ["DEFAULT_MAX_ITER", "NULL_COMPONENT_TOL", "RANK_TOL", "SysidResult",
           "identify_sysid"]

#: Levenberg-Marquardt iterations per stage (coarse, fine, reweighted).
DEFAULT_MAX_ITER = 60
#: Singular values of the column-scaled Jacobian below this fraction of the
#: largest count as zero: cond(J^T J) above 1 / RANK_TOL**2 = 1e14 is rank-deficient.
RANK_TOL = 1e-7
#: A parameter whose unit log-gradient has a larger component in the null space is not identified.
NULL_COMPONENT_TOL = 1e-3
#: The box, in log units either side of the start (a factor e**7 = 1100).
LOG_BOX = 7.0
#: Weights are refitted when the recordings' residual scales change, relative to one
#: another, by more than this factor.
REWEIGHT_CHANGE = 1.1
#: Weight of the ridge of a rank-deficient problem, relative to the Jacobian's norm
#: (its directions the data see have singular values near that norm: they move by
#: about RIDGE**2 of their distance from the start, far inside any interval).
RIDGE = 1e-3
#: Step tolerance of the first (coarse) stage, log units: the later stages refine.
COARSE_XTOL = 1e-4
#: The rig's largest step, s (rig.model.check_dt), and the first stage's.
MAX_DT_S = 1e-3


@dataclass(frozen=True)
class SysidResult:
    """Result of :func:`identify_sysid` (SI inside; :meth:`to_dict` gives the JSON).

    Attributes
    ----------
    ok : bool
        The fit converged and every free parameter the loads determine was given.
    parameters : dict
        name (ki, kp, B, C, beta, k) -> :class:`rig.identify.result.Estimate`, SI.
    muscle : Muscle or None
        The point estimate when every parameter was given, else None.
    diagnostics : dict
        JSON-ready: ``cond_JtJ``, ``singular_values``, ``iterations``,
        ``converged``, ``evaluations``, ``wall_s``, ``dt_s``, ``dt_bias``,
        per-recording ``sign``, ``residual_std_N``, ``placement_error_s``.
    """

    ok: bool
    parameters: dict
    muscle: Muscle | None
    diagnostics: dict = field(default_factory=dict)

    def parameters_dict(self, si: bool = False) -> dict:
        """``parameters`` (paper units) or ``parameters_si`` of the identify JSON."""
        out = {}
        for name, (paper_key, si_key, conv) in PARAMETER_KEYS.items():
            est = self.parameters[name]
            out[si_key if si else paper_key] = est.to_dict(float if si else conv)
        return out

    def to_dict(self) -> dict:
        """One entry of the identify JSON's ``methods``: parameters, SI, diagnostics."""
        return clean({"ok": bool(self.ok), "parameters": self.parameters_dict(),
                      "parameters_si": self.parameters_dict(si=True),
                      "diagnostics": self.diagnostics})


def _check_fix(fix) -> dict:
    fixed = {}
    for name, value in dict(fix or {}).items():
        if name not in NAMES:
            raise ParameterError(f"fix: {name!r} is not a muscle parameter; allowed: "
                                 f"{', '.join(NAMES)}")
        v = float(value)
        low_ok = v >= 0.0 if name == "kp" else v > 0.0
        if not (math.isfinite(v) and low_ok and not (name == "kp" and v == 0.0)):
            raise ParameterError(f"fix: {name} = {value!r} (SI) is out of range; allowed: a "
                                 "finite value > 0 (log-parametrised fit)")
        fixed[name] = v
    if len(fixed) == len(NAMES):
        raise ParameterError("fix holds all five parameters; nothing is left to fit")
    return fixed


def _scaled(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns scaled to unit length, and the lengths."""
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0.0] = 1.0
    return J / norms, norms


def _null_component(g: np.ndarray, Vnull: np.ndarray) -> float:
    n = float(np.linalg.norm(g))
    if n == 0.0 or Vnull.shape[1] == 0:
        return 0.0
    return float(np.linalg.norm(Vnull.T @ (g / n)))


def identify_sysid(inputs, *, fix: dict | None = None, dt: float | None = None,
                   max_iter: int = DEFAULT_MAX_ITER, seed: int = 0, progress=None,
                   start: Muscle | None = None, threads: int | None = None,
                   max_step_s: float = DEFAULT_MAX_STEP_S,
                   extrapolate: bool = True) -> SysidResult:
    """Fit ki, kp, B, C, beta to recordings with the rig's MuJoCo model in the loop.

    Parameters
    ----------
    inputs : sequence of InputRecording
        The recordings (each under its own load), e.g. from
        :func:`rig.identify.load_inputs` or :func:`rig.identify.synthetic_recording`.
    fix : dict, optional
        name -> SI value held (any of ki, kp, B, C, beta).
    dt : float, optional
        Simulation step, s (1e-5 to 1e-3); must divide every sample interval
        (a rig recording's stimuli are placed on it). Default: per recording,
        the interval over the smallest whole number that brings the step to
        ``max_step_s`` or below.
    max_iter : int
        Levenberg-Marquardt iterations per stage.
    seed : int
        Recorded in the diagnostics; the fit uses no random numbers (same
        inputs, same output).
    progress : callable, optional
        ``progress(done, total)`` after each iteration.
    start : Muscle, optional
        Starting muscle (SI), e.g. the frequency method's answer; default the
        Table-1 preset with C scaled to the recordings. Fixed values replace
        its entries.
    threads : int, optional
        MuJoCo rollout threads (default: the machine's cores).
    max_step_s : float
        Largest default step, s.

    Returns
    -------
    SysidResult

    Raises
    ------
    ParameterError
        mujoco.sysid missing (names ``pip install 'virtual-muscle-rig[sysid]'``),
        no inputs, a bad ``fix``, ``dt`` or ``max_iter``.
    """
    sysid = import_sysid()
    t0 = time.perf_counter()
    inputs = list(inputs)
    if not inputs or not all(isinstance(r, InputRecording) for r in inputs):
        raise ParameterError("inputs: give at least one rig.identify.InputRecording")
    if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
        raise ParameterError(f"max_iter = {max_iter!r} is out of range; allowed: an integer >= 1")
    fixed = _check_fix(fix)
    m0 = (start if start is not None else preset("table1")).replace(**fixed)
    plans = plan_recordings(inputs, dt, max_step_s, extrapolate)
    coarse = Problem(sysid, plan_recordings(inputs, None, MAX_DT_S), fixed, threads)
    fine = Problem(sysid, plans, fixed, threads)
    total, done = 3 * int(max_iter), [0]

    def tick(_n):
        done[0] += 1
        if progress is not None:
            progress(min(done[0], total), total)

    # The sign of each recording and the scale of C at the start (C is a pure gain).
    gains = coarse.start_gains(m0)
    signs = [1 if g >= 0 else -1 for g in gains]
    if "C" not in fixed:
        m0 = m0.replace(C=m0.C * float(np.exp(np.mean(np.log(np.abs(gains) + 1e-300)))))
    coarse.set_signs(signs)
    fine.set_signs(signs)
    free = [n for n in NAMES if n not in fixed]
    x0 = np.array([math.log(getattr(m0, n)) for n in free])
    # What the loads can see, at the start: a rank-deficient problem gets a small ridge
    # toward the start, so that the fit ends instead of drifting along its null space.
    sv0 = np.linalg.svd(_scaled(coarse.jacobian(x0))[0], compute_uv=False)
    ridge = RIDGE if sv0[-1] <= RANK_TOL * sv0[0] else 0.0
    # 1. one step per sample (at most MAX_DT_S), plain: cheap, and a loose tolerance;
    # 2. the step asked for (and its extrapolation), each recording weighted by its
    # residual scale from 1; 3. reweighted and refitted where that scale moved.
    x, st = coarse.fit(x0, x0, LOG_BOX, max_iter, tick, xtol=COARSE_XTOL, ridge=ridge)
    stages = [st]
    fine.weights = coarse.residual_std(x)
    if not fine.same_grid(coarse) or not st["converged"]:
        x, st = fine.fit(x, x0, LOG_BOX, max_iter, tick, ridge=ridge)
        stages.append(st)
    r_std = fine.residual_std(x)
    ratio = r_std / fine.weights
    if ratio.max() / ratio.min() > REWEIGHT_CHANGE:
        fine.weights = r_std
        x, st = fine.fit(x, x0, LOG_BOX, max_iter, tick, ridge=ridge)
        stages.append(st)
        r_std = fine.residual_std(x)
    if progress is not None:
        progress(total, total)
    converged = bool(stages[-1]["converged"])
    res, J = fine.residual(x), fine.jacobian(x)
    n_lin = sum(pl.n_linear for pl in plans)
    p = len(free)
    dof = res.size - p - n_lin
    s2 = float(res @ res) / dof
    Js, norms = _scaled(J)
    U, sv, Vt = np.linalg.svd(Js, full_matrices=False)
    cond = float((sv[0] / sv[-1]) ** 2) if sv[-1] > 0 else math.inf
    keep = sv > RANK_TOL * sv[0]
    Vnull = Vt[~keep].T
    cov = (Vt[keep].T / sv[keep] ** 2) @ Vt[keep] * s2 / np.outer(norms, norms)
    tq = float(stats.t.ppf(0.975, dof))
    # the step's bias: twice the Gauss-Newton shift to the model at dt/2 (module doc)
    half = Problem(sysid, half_step(plans), fixed, threads)
    half.weights, half.signs = fine.weights, fine.signs
    r_half = half.residual(x)
    shift = -((Vt[keep].T / sv[keep]) @ (U[:, keep].T @ r_half)) / norms
    order = 2 if extrapolate else 1
    bias = -shift * 2 ** order / (2 ** order - 1)
    values = {n: float(np.exp(x[i])) for i, n in enumerate(free)}
    values.update(fixed)
    muscle = Muscle(**values)
    loads = {(r.load.ke, r.load.M, r.load.D) for r in inputs}
    one_elastic = (len(loads) == 1 and inputs[0].load.M == 0.0 and inputs[0].load.D == 0.0
                   and not inputs[0].load.is_isometric)
    beta_ambiguous = one_elastic and "beta" not in fixed and not {"ki", "kp", "B"} <= set(fixed)
    msgs = []
    params = {}
    rank_reason = (f"not identifiable from these loads: the Jacobian is rank-deficient "
                   f"(cond(J^T J) = {cond:.3g} > {1 / RANK_TOL ** 2:.0e}); the parameter "
                   "moves along a direction the recordings do not see")
    for i, n in enumerate(free):
        g = np.zeros(p)
        g[i] = 1.0
        if n == "beta" and beta_ambiguous:
            params[n] = Estimate.null(
                "one elastic load: Eq. (8) is symmetric in its two rates, so which one is "
                "beta is not determined; give a recording under a second load or fix beta")
        elif _null_component(g, Vnull) > NULL_COMPONENT_TOL:
            params[n] = Estimate.null(rank_reason)
        elif not converged:
            params[n] = Estimate.null("the fit did not converge: " + stages[-1]["message"])
        else:
            se = math.sqrt(max(cov[i, i], 0.0))
            params[n] = Estimate(values[n], (values[n] * math.exp(-tq * se),
                                             values[n] * math.exp(tq * se)))
    for n in fixed:
        params[n] = Estimate(fixed[n], None, "held fixed", fixed=True)
    # k of Eq. (16): d log k / d log ki = kp/(ki+kp), d log k / d log kp = ki/(ki+kp)
    kval = cf.k_effective(muscle)
    gk = np.array([{"ki": muscle.kp, "kp": muscle.ki}.get(n, 0.0) for n in free]) \
        / (muscle.ki + muscle.kp)
    if "ki" in fixed and "kp" in fixed:
        params["k"] = Estimate(kval, None, "from the fixed ki and kp (Eq. 16)")
    elif params["ki"].value is None or params["kp"].value is None:
        if _null_component(gk, Vnull) > NULL_COMPONENT_TOL or not converged:
            params["k"] = Estimate.null("k (Eq. 16) needs ki and kp: "
                                        + (params["ki"].reason or params["kp"].reason or ""))
        else:                         # a combination the loads do see
            se = math.sqrt(max(float(gk @ cov @ gk), 0.0))
            params["k"] = Estimate(kval, (kval * math.exp(-tq * se), kval * math.exp(tq * se)),
                                   "determined although ki or kp alone is not")
    else:
        se = math.sqrt(max(float(gk @ cov @ gk), 0.0))
        params["k"] = Estimate(kval, (kval * math.exp(-tq * se), kval * math.exp(tq * se)))
    for i, n in enumerate(free):
        e = params[n]
        if e.ci95 is not None and abs(bias[i]) > 0.5 * math.log(e.ci95[1] / e.ci95[0]) / 2:
            msgs.append(f"{n}: the step's estimated bias ({100 * bias[i]:+.3g} %) exceeds half "
                        f"the 95 % interval's half-width; use a smaller dt")
    if ridge:
        msgs.append("the Jacobian at the start is rank-deficient: the fit was pinned near the "
                    f"start along the directions the recordings do not see (ridge {ridge:g})")
    ok = converged and all(params[n].value is not None for n in NAMES)
    if not converged:
        msgs.append("the fit did not converge: " + stages[-1]["message"])
    diag = {
        "method": "sysid", "engine": "mujoco", "integrator": fine.integrator,
        "converged": converged, "message": stages[-1]["message"],
        "iterations": int(sum(s["iterations"] for s in stages)),
        "iterations_per_stage": [int(s["iterations"]) for s in stages],
        "evaluations": int(coarse.evaluations + fine.evaluations + half.evaluations),
        "simulated_steps": int(coarse.steps + fine.steps + half.steps),
        "wall_s": time.perf_counter() - t0,
        "dt_s": max(pl.dt for pl in plans),
        "dt_per_recording_s": [pl.dt for pl in plans],
        "coarse_dt_per_recording_s": [pl.dt for pl in coarse.plans],
        "cond_JtJ": cond, "singular_values": [float(v) for v in sv],
        "rank": int(keep.sum()), "free": free, "fixed": sorted(fixed),
        "ridge": ridge,
        "residual_variance": s2, "dof": int(dof),
        "dt_bias": {n: float(bias[i]) for i, n in enumerate(free)},
        "dt_bias_note": ("estimated relative bias of each estimate from the step (twice the "
                         "Gauss-Newton shift to the model at dt/2); the intervals do not "
                         "include it"),
        "seed": int(seed), "start": m0.to_paper_units(),
        "per_recording": [{"file": pl.rec.file, "sign": int(signs[i]),
                           "dt_s": pl.dt, "steps_per_sample": pl.n_sub,
                           "block_mean": pl.block, "placement_error_s": pl.placement_error_s,
                           "n_linear": pl.n_linear,
                           "residual_std_N": float(r_std[i])}
                          for i, pl in enumerate(plans)],
        "messages": msgs,
    }
    return SysidResult(ok=ok, parameters=params, muscle=muscle if ok else None,
                       diagnostics=diag)

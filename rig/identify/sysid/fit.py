"""Time-domain identification with MuJoCo in the loop, through ``mujoco.sysid``.

:func:`identify_sysid` fits the five muscle parameters (ki, kp, B, C, beta;
``fix`` holds some) to every recording at once by running the rig's own
MuJoCo model (:func:`rig.model.builder.build_spec`, ``models/muscle.xml``) under each
recording's load with the recorded stimuli, and comparing its transducer
force (Eq. 6, g = -ke x; the isometric clamp's g = -ki x1, Eq. 20) with the
recorded one sample by sample. The machinery is mujoco.sysid's (optional
extra ``[sysid]``): a :class:`~mujoco.sysid.ParameterDict` of log-parameters
(a held one frozen), one :class:`~mujoco.sysid.ModelSequences` per recording,
:func:`~mujoco.sysid.build_residual_fn` with the rig's model builder as its
``build_model`` and :func:`~mujoco.sysid.optimize` (MuJoCo's box-bounded
Levenberg-Marquardt, whose finite-difference columns roll out in one batched
``mujoco.rollout`` call). The model, the sampling and the nuisances are in
:mod:`.model`; this module runs the fit and reports it.

Intervals and what may be reported (:mod:`.ident`): Wald intervals in
log space from the Gauss-Newton covariance of the weighted, projected residual
(the transient coefficients and offsets marginalised, Golub & Pereyra 1973;
:func:`mujoco.sysid.calculate_intervals`'s formula with the linear nuisances
counted in the degrees of freedom, through the SVD so that a rank-deficient
Jacobian is detected instead of inverted); ``cond(J^T J)`` of the fit is
reported, and a parameter is null, with its reason, where the loads do not
determine it (Eq. 7's structure; Eq. 8's symmetry for a single load; the
second muscle with the same response under a single load with mass) or the
fit's Jacobian is rank-deficient in it.

Stages: a first fit with one step per sample (plain, loose tolerance: cheap)
from the start (the Table-1 preset, or ``start``; C rescaled and each
recording's sign found by a linear fit of the forced force); then the step
asked for, each recording weighted by its residual scale from the first fit;
then, where those scales moved by more than :data:`REWEIGHT_CHANGE` relative
to one another, a reweighted refit. A problem whose Jacobian is rank-deficient
at the start gets a small ridge toward the start (:data:`RIDGE`), so that the
fit ends instead of drifting along the directions the data do not see.

Discretisation. The model runs at a step ``dt`` (an integer fraction of each
recording's sample interval, default at most 1 ms). Semi-implicit Euler with
nodes of mass ``k dt**2`` has a first-order error: a rate it resolves is off
by about ``rate * dt / 2`` relative (4 % for the isometric alpha of a stiff
muscle, 78 1/s, at 1 ms), and the load node rings at 60 degrees a step (the
notch of :mod:`.plan` removes that). Measured on noise-free records of
the exact continuous model (ki 500, kp 200 g/mm, B 9 g*s/mm, C 1000 g, beta
40 1/s; ke 50, 200 g/mm and isometric; 2 s each), the plain model at 1, 0.5
and 0.25 ms is off by up to 2.6, 1.3 and 0.67 % (ki; first order); the
extrapolated model ``2 g(dt/2) - g(dt)`` (``extrapolate=True``, the default:
second order, three times the cost) by up to 0.38, 0.058 and 0.011 %. Every
fit estimates its own remaining bias (``diagnostics.dt_bias``: the
Gauss-Newton shift of the estimate to the model at dt/2, times
``2**q / (2**q - 1)`` for order q) and, with ``correct_bias=True`` (the
default), subtracts it: left over on those records at 1 ms, at most 0.025 %
(extrapolated) and 0.30 % (plain). The intervals describe the noise, not the
step: at 5 % noise (1 s under each load) they held 283 of 300 times
(extrapolated, 50 seeds) and 230 of 240 (plain, 40 seeds);
``scripts/bench_sysid.py`` repeats such runs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from rig.errors import DivergenceError, ParameterError
from rig.model.params import Muscle, preset
from rig.io.input_recording import InputRecording
from rig.identify.result import parameter_lines, parameters_dict
from rig.io.jsonable import jsonable
from rig.identify.sysid.ident import RANK_TOL, estimates, linearise, scaled, structural
from rig.identify.fixed import NAMES, check_fix
from rig.identify.sysid.model import Problem
from rig.identify.sysid.spec import import_sysid
from rig.identify.sysid.plan import DEFAULT_MAX_STEP_S, half_step, plan_recordings

__all__ = ["DEFAULT_MAX_ITER", "SysidResult", "identify_sysid"]

#: Levenberg-Marquardt iterations per stage (coarse, fine, reweighted).
DEFAULT_MAX_ITER = 60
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
        return parameters_dict(self.parameters, si)

    def __repr__(self) -> str:
        d = self.diagnostics
        head = ("<SysidResult: " + ("answer given" if self.ok else "NO answer (see diagnostics)")
                + (f", {d['iterations']} iterations" if "iterations" in d else "")
                + (f", dt {d['dt_s']:g} s" if "dt_s" in d else ""))
        return "\n  ".join([head, *parameter_lines(self.parameters)]) + ">"

    def plot(self, ax=None):
        """Each estimate's 95 % interval relative to it, and the start (its Axes).

        :func:`rig.identify.drawing.draw_parameters`: the fit has no spectra to
        draw; this shows how far it moved from its start and how sure it is.
        ``ax``: None (a new Figure on its own Agg canvas) or one Axes.
        """
        from rig.identify.drawing import draw_parameters
        return draw_parameters(self.parameters, self.diagnostics.get("start"), ax,
                               title="sysid: estimates with their 95 % intervals")

    def to_dict(self, timing: bool = True) -> dict:
        """One entry of the identify JSON's ``methods``: parameters, SI, diagnostics.

        ``timing=False`` leaves out ``diagnostics.wall_s``, the one entry that
        differs between runs on the same inputs.
        """
        diag = dict(self.diagnostics)
        if not timing:
            diag.pop("wall_s", None)
        return jsonable({"ok": bool(self.ok), "parameters": self.parameters_dict(),
                      "parameters_si": self.parameters_dict(si=True), "diagnostics": diag})


def identify_sysid(inputs, *, fix: dict | None = None, dt: float | None = None,
                   max_iter: int = DEFAULT_MAX_ITER, seed: int = 0, progress=None,
                   start: Muscle | None = None, threads: int | None = None,
                   max_step_s: float = DEFAULT_MAX_STEP_S, extrapolate: bool = True,
                   correct_bias: bool = True, delay_s=0.0) -> SysidResult:
    """Fit ki, kp, B, C, beta to recordings with the rig's MuJoCo model in the loop.

    Parameters
    ----------
    inputs : sequence of InputRecording
        The recordings (each under its own load), e.g. from
        :func:`rig.identify.load_inputs` or :func:`rig.identify.synthetic_recording`.
    fix : dict, optional
        name -> value held (any of ki, kp, B, C, beta; not all five): a number
        in SI, or a string as ``--fix`` takes it (:func:`rig.identify.fixed.check_fix`).
    dt : float, optional
        Simulation step, s (up to 1e-3); must divide every sample interval.
        Default: per recording, the interval over the smallest whole number
        that brings the step to ``max_step_s`` or below.
    max_iter : int
        Levenberg-Marquardt iterations per stage (at most three stages).
    seed : int
        Recorded in the diagnostics; the fit draws no random numbers (same
        inputs, same output).
    progress : callable, optional
        ``progress(done, total)`` after each iteration.
    start : Muscle, optional
        Starting muscle (SI), e.g. the frequency method's answer; default the
        Table-1 preset. Fixed values replace its entries; C is rescaled to
        the recordings either way.
    threads : int, optional
        MuJoCo rollout threads (default: the machine's cores).
    max_step_s : float
        Largest default step, s.
    extrapolate : bool
        Compare the data with ``2 g(dt/2) - g(dt)`` (Richardson: second order
        in dt, three times the cost of ``g(dt)``) instead of ``g(dt)``.
    correct_bias : bool
        Subtract the estimated bias of the step from the estimates (and
        intervals); ``diagnostics.dt_bias`` holds it either way.
    delay_s : float or sequence of float
        A known pure delay (conduction, transducer) between each stimulus and
        its effect, s (0 to 1): one for all recordings or one each. Not
        estimated here (``delay="auto"`` is the frequency method's).

    Returns
    -------
    SysidResult

    Raises
    ------
    ParameterError
        mujoco.sysid missing (the message names
        ``pip install 'virtual-muscle-rig[sysid]'``), no inputs, a bad
        ``fix``, ``dt`` or ``max_iter``.
    DivergenceError
        The model gives a non-finite force at the estimate.

    Examples
    --------
    >>> from rig import Load, Muscle
    >>> from rig.identify import synthetic_recording
    >>> m = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    >>> recs = [synthetic_recording(m, ld, duration_s=1.0, seed=i) for i, ld in
    ...         enumerate((Load.from_paper_units(ke=50), Load.isometric()))]
    >>> out = identify_sysid(recs)                                  # doctest: +SKIP
    >>> round(out.to_dict()["parameters"]["ki_g_per_mm"]["value"])  # doctest: +SKIP
    500
    """
    sysid = import_sysid()
    t0 = time.perf_counter()
    inputs = list(inputs)
    if not inputs or not all(isinstance(r, InputRecording) for r in inputs):
        raise ParameterError("inputs: give at least one rig.identify.InputRecording")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ParameterError(f"max_iter = {max_iter!r} is out of range; allowed: an integer >= 1")
    fixed = check_fix(fix)
    m0 = (start if start is not None else preset("table1")).replace(**fixed)
    plans = plan_recordings(inputs, dt, max_step_s, extrapolate, delay_s=delay_s)
    fit = _fit(sysid, inputs, plans, fixed, m0, max_iter, threads, progress, delay_s)
    fine, x, stages = fit["fine"], fit["x"], fit["stages"]
    free = [n for n in NAMES if n not in fixed]
    res, J = fine.residual(x), fine.jacobian(x)
    if not (np.all(np.isfinite(res)) and np.all(np.isfinite(J))):
        raise DivergenceError(
            "sysid: the MuJoCo model gave a non-finite force at the estimate "
            f"({Muscle(**{**dict(zip(free, np.exp(x))), **fixed}).to_paper_units()} in g/mm, "
            "g*s/mm, g, 1/s) with dt = "
            f"{max(pl.dt for pl in plans):g} s; try a smaller dt or another start")
    n_lin = sum(pl.n_linear for pl in plans)
    lin = linearise(J, res, n_lin)
    # the step's bias: the Gauss-Newton shift to the model at dt/2, scaled to dt -> 0
    half = Problem(sysid, half_step(plans), fixed, threads)
    half.weights, half.signs = fine.weights, fine.signs
    shift = -lin["pinv"] @ half.residual(x)
    order = 2 if extrapolate else 1
    bias = -shift * 2 ** order / (2 ** order - 1)
    x_est = x - bias if correct_bias else x
    converged = bool(stages[-1]["converged"])
    params, msgs, ident = estimates(inputs, fixed, x_est, lin, bias, converged,
                                    stages[-1]["message"])
    if fit["ridge"]:
        msgs.append("the Jacobian at the start is rank-deficient: the fit was pinned near the "
                    "start along the directions the recordings do not see (ridge "
                    f"{fit['ridge']:g} of the Jacobian's norm)")
    if not converged:
        msgs.append("the fit did not converge: " + stages[-1]["message"])
    ok = converged and all(params[n].value is not None for n in NAMES)
    r_std = fit["residual_std"]
    diag = {
        "method": "sysid", "engine": "mujoco", "integrator": fine.integrator,
        "converged": converged, "message": stages[-1]["message"],
        "iterations": int(sum(s["iterations"] for s in stages)),
        "iterations_per_stage": [int(s["iterations"]) for s in stages],
        "evaluations": int(fit["coarse"].evaluations + fine.evaluations + half.evaluations),
        "simulated_steps": int(fit["coarse"].steps + fine.steps + half.steps),
        "wall_s": time.perf_counter() - t0,
        "dt_s": max(pl.dt for pl in plans),
        "extrapolated": bool(extrapolate), "order_in_dt": order,
        "cond_JtJ": lin["cond"], "singular_values": [float(v) for v in lin["sv"]],
        "rank": int(lin["keep"].sum()), "free": free, "fixed": sorted(fixed),
        **ident,
        "ridge": fit["ridge"], "residual_variance": lin["s2"], "dof": int(lin["dof"]),
        "dt_bias": {n: (float(np.expm1(bias[i])) if params[n].value is not None else None)
                    for i, n in enumerate(free)},
        "dt_bias_corrected": bool(correct_bias),
        "dt_bias_note": (f"relative bias of each estimate from the step: the Gauss-Newton "
                         f"shift to the model at dt/2 times {2 ** order}/{2 ** order - 1} "
                         f"(order {order} in dt); "
                         + ("subtracted from the estimates and intervals" if correct_bias
                            else "not subtracted; the intervals do not include it")),
        "uncorrected_si": {n: (float(np.exp(x[i])) if params[n].value is not None else None)
                           for i, n in enumerate(free)},
        "seed": int(seed), "start": fit["start"].to_paper_units(),
        "per_recording": [{"file": pl.rec.file, "sign": int(fine.signs[i]),
                           "dt_s": pl.dt, "steps_per_sample": pl.n_sub,
                           "block_mean": pl.block, "ringing_notch": pl.notch,
                           "delay_s": pl.delay_s,
                           "placement_error_s": pl.placement_error_s,
                           "n_linear": pl.n_linear, "residual_std_N": float(r_std[i])}
                          for i, pl in enumerate(plans)],
        "messages": msgs,
    }
    values = {n: float(np.exp(x_est[i])) for i, n in enumerate(free)}
    values.update(fixed)
    return SysidResult(ok=ok, parameters=params, muscle=Muscle(**values) if ok else None,
                       diagnostics=diag)


def _fit(sysid, inputs, plans, fixed, m0, max_iter, threads, progress, delay_s) -> dict:
    """The staged fit (module doc): start, coarse, fine, reweighted."""
    coarse = Problem(sysid, plan_recordings(inputs, None, MAX_DT_S, delay_s=delay_s), fixed,
                     threads)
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
    x0 = np.array([math.log(getattr(m0, n)) for n in NAMES if n not in fixed])
    # What the loads can see, at the start: a rank-deficient problem gets a small ridge
    # toward the start, so that the fit ends instead of drifting along its null space.
    sv0 = np.linalg.svd(scaled(coarse.jacobian(x0))[0], compute_uv=False)
    deficient = (sv0[-1] <= RANK_TOL * sv0[0]
                 or structural(m0, [r.load for r in inputs], fixed)["rank"] < x0.size)
    ridge = RIDGE if deficient else 0.0
    # 1. one step per sample (at most MAX_DT_S), plain, loose tolerance: cheap;
    # 2. the step asked for (and its extrapolation), full tolerance, each recording
    # weighted by its residual scale after 1; 3. reweighted and refitted where those
    # scales moved.
    x, st = coarse.fit(x0, x0, LOG_BOX, max_iter, tick, xtol=COARSE_XTOL, ridge=ridge)
    stages = [st]
    fine.weights = coarse.residual_std(x)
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
    return {"coarse": coarse, "fine": fine, "x": x, "stages": stages, "ridge": ridge,
            "residual_std": r_std, "start": m0}

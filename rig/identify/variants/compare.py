"""``compare_models``: the linear model against nonlinear variants on the same recordings.

The linear model is :func:`rig.identify.identify`'s own answer (its
parameters, lack-of-fit p and verdict, the adequacy rule's, kept as they
are). Each variant model fits the variant's strength together with the five
linear parameters (:mod:`.fit`) on the same recordings, the same bins and
one measured noise (:mod:`.problem`: identify's local polynomial estimate,
measured again on the residual of the best-fitting model, since around the
linear model it counts a nonlinear muscle's distortion as noise; every
model is refitted against it), **with MuJoCo in the loop**: the
rig's own model with the variant (:func:`rig.simulate`), a coarse step with a
defect correction to the recording's own step (a rig recording: its
engine's step error is the model's) or to 2e-5 s. Chosen over the
reference ODE (:mod:`rig.theory.reference`, independent but integrated
between every stimulus at rtol 1e-10) for speed: one variant fit on three
8 s recordings at 1 kHz took 20-66 s of two shared cores (100-250 model
evaluations, each a simulation of every recording; the linear fit 11-20 s;
docs/nonlinear-variants.md, "Which model?"). Where identify fitted the
delays, the refit against the measured noise fits each recording's delay
offset too (:mod:`.fit`): held, its error was in no interval.

The comparison. Each variant contains the linear model (``z = 0``; vmax or
act_max at infinity), so the likelihood ratio ``LR = X_linear - X_variant``
(the weighted squared residuals, :mod:`.fit`; the linear one from the same
simulated fit, the null of every test) is chi2(1) under the linear model for
the interior nulls (ki2 ... B3), and for fv-vmax and act-max, whose null is
on the bound, the chi-bar-squared ``1/2 chi2_0 + 1/2 chi2_1`` (Self & Liang
1987): ``p = P(chi2_1 > LR) / 2``. The tests share the family-wise level
:data:`LR_ALPHA` by Bonferroni over the K variants asked (``alpha / K``
each). AIC ``X + 2k`` and BIC ``X + k ln n`` (k fitted parameters, n real
residuals) are reported for every model.

The pick (:data:`RULE`): among the variants the adequacy rule accepts and
whose test rejects the linear model, the one of smallest BIC; if none, the
linear model when identify accepts it. A variant whose test does not reject
the linear model is, for these recordings, the linear model: where identify
refuses that, the variant is refused with it (its own lack of fit cannot
see what identify's nested tests see). If every model is refused, the model
of smallest BIC is named and ``ok`` is False (the CLI's exit 1). A refused
model is listed with its reason, never dropped.

Lever recordings (a length channel: the rig's, ``.ddf`` files, lab CSVs with a
length column) are compared the same way on identify's lever answer, each
model run on the rig's lever in the loop (:mod:`.lever`); lever recordings
beside spring or mass recordings are refused for now, with a message.
"""

from __future__ import annotations

import dataclasses
import math
import time

from scipy import stats

from rig.errors import ParameterError
from rig.identify.api import identify
from rig.identify.door import as_inputs
from rig.identify.fixed import NAMES
from rig.identify.result import PARAMETER_KEYS
from rig.model.params import Muscle
from rig.identify.variants.fit import Z95, fit_model
from rig.identify.variants.lever import LeverProblem, lever_reach
from rig.identify.variants.problem import Problem
from rig.identify.variants.result import RULE, ModelComparison, ModelRow
from rig.identify.variants.scales import reach
from rig.identify.variants.strengths import NAMES as VARIANT_NAMES
from rig.identify.variants.strengths import VARIANTS

__all__ = ["LR_ALPHA", "RULE", "VARIANT_NAMES", "compare_models", "parse_variants"]

#: Family-wise level of the likelihood-ratio tests against the linear model.
LR_ALPHA = 0.01
#: The pick, in words (the JSON's ``model_comparison.rule``).
_ALIASES = {**{k: k for k in VARIANTS}, "fv_vmax": "fv-vmax", "act_max": "act-max"}


def parse_variants(variants, option: str = "variants") -> tuple:
    """Variant names (CLI or field names; a list or one comma-separated text), checked.

    Raises
    ------
    ParameterError
        Naming ``option``, the name as typed and the allowed names.

    Examples
    --------
    >>> parse_variants("act-max, kp3")
    ('act-max', 'kp3')
    """
    items = [s.strip() for s in variants.split(",")] if isinstance(variants, str) \
        else [str(s).strip() for s in (variants or ())]
    out = []
    for s in (s for s in items if s):
        if s not in _ALIASES:
            raise ParameterError(f"{option} = {s!r} is not a variant the comparison can fit; "
                                 f"allowed: {', '.join(VARIANT_NAMES)} (comma-separated)",
                                 arguments=(option,))
        name = _ALIASES[s]
        if name in out:
            raise ParameterError(f"{option} = {s!r} is given twice", arguments=(option,))
        out.append(name)
    if not out:
        raise ParameterError(f"{option} is empty; allowed: one or more of "
                             f"{', '.join(VARIANT_NAMES)}", arguments=(option,))
    return tuple(out)


def _delay(a, method, delay) -> float:
    if delay != "auto":
        return float(delay)
    f = (a.fits or {}).get(method)
    d = getattr(getattr(f, "delay", None), "value", None)
    if d is None:
        d = (a.guess or {}).get("delay_s", 0.0)
    return float(d or 0.0)


def _estimate(value, lo, hi, conv):
    def c(v):
        return None if v is None or not math.isfinite(v) else float(conv(v))
    return {"value": c(value), "ci95": [c(lo), c(hi)]}


def _parameters(fit) -> dict:
    """A fit's parameters in the paper's units with Wald 95 % intervals (:mod:`.fit`)."""
    se = fit.se()
    out = {}
    i = 0
    for n in NAMES:
        key, _, conv = PARAMETER_KEYS[n]
        if n not in fit.free:
            out[key] = {"value": float(conv(getattr(fit.muscle, n))), "ci95": None,
                        "fixed": True}
            continue
        x, s = fit.x[i], (math.inf if se is None else se[i])
        out[key] = _estimate(math.exp(x), math.exp(x - Z95 * s), math.exp(x + Z95 * s), conv)
        i += 1
    v = fit.variant
    if v is not None:
        z, s = fit.x[-1], (math.inf if se is None else se[-1])
        zlo, zhi = max(v.z_bounds[0], z - Z95 * s), min(v.z_bounds[1], z + Z95 * s)
        val = v.value_si(z, fit.unit)
        ends = sorted([v.value_si(zlo, fit.unit), v.value_si(zhi, fit.unit)])
        unit = v.paper_unit.replace("/", "_per_").replace("^", "").replace("*", "_")
        out[f"{v.field}_{unit}"] = _estimate(val, ends[0], ends[1], v.to_paper)
        out["strength_z"] = {"value": float(z), "ci95": [float(zlo), float(zhi)]}
    return out


def _lr_p(variant, lr: float) -> float:
    if lr <= 0.0:
        return 1.0
    p = float(stats.chi2.sf(lr, 1))
    return 0.5 * p if variant.boundary else p


def compare_models(inputs, variants, *, method: str = "freq", fix: dict | None = None,
                   delay="auto", seed: int = 0, nthread: int | None = None,
                   allow_misfit: bool = False, alpha: float = LR_ALPHA) -> ModelComparison:
    """The linear model and each variant fitted to the recordings, compared (module doc).

    Parameters
    ----------
    inputs : list of InputRecording or Recording
        As :func:`rig.identify.identify`: elastic and isometric loads, or lever
        recordings (all five parameters identified; :mod:`.lever`), not both.
    variants : sequence of str, or str
        Variant names (:data:`VARIANT_NAMES`: ki2 ki3 kp2 kp3 B2 B3 fv-vmax
        act-max), or one comma-separated text as ``--variants`` takes.
    method : {"freq", "time"}
        identify's method for the linear answer (and the start of every fit).
    fix, delay, seed, nthread, allow_misfit
        As :func:`rig.identify.identify`; ``fix`` holds the linear parameters
        in every model.
    alpha : float
        Family-wise level of the likelihood-ratio tests (0 < alpha < 1).

    Returns
    -------
    ModelComparison
        ``to_dict()`` is the JSON's ``model_comparison``; ``ok`` False when
        every model is refused.

    Raises
    ------
    ParameterError
        An unknown variant, a bad alpha or method, lever and load recordings together, or
        identify's own refusals of its arguments.
    """
    names = parse_variants(variants)
    if method not in ("freq", "time"):
        raise ParameterError(f"method = {method!r} is not allowed with variants; allowed: "
                             "freq, time", arguments=("method",))
    if not (isinstance(alpha, float | int) and 0.0 < float(alpha) < 1.0):
        raise ParameterError(f"alpha = {alpha!r} is out of range; allowed: 0 < alpha < 1",
                             arguments=("alpha",))
    recs = as_inputs(inputs)
    levers = [r.file for r in recs if getattr(r, "length_m", None) is not None]
    if levers and len(levers) < len(recs):
        raise ParameterError(f"{levers[0]}: lever recordings (a length channel) beside spring "
                             "or mass recordings cannot be compared yet; allowed: lever "
                             "recordings only, or elastic and isometric recordings only",
                             arguments=("inputs",))
    t0 = time.perf_counter()
    res = identify(recs, method=method, delay=delay, fix=fix, seed=seed, nthread=nthread,
                   allow_misfit=allow_misfit)
    cost = {"identify_s": time.perf_counter() - t0}
    d = res.to_dict()
    fixed = {k: float(v) for k, v in d["diagnostics"].get("fixed_si", {}).items()}
    lof_entry = d["diagnostics"].get("lack_of_fit") or {}
    lof = lof_entry.get("p_value", lof_entry.get("p"))
    if levers:
        start, why, prob, files = _lever_problem(res)
    else:
        ans = res.methods[method]
        files = [a.rec.file for a in res.analyses]
        start, why = ans.fit_muscle, None
        if start is None:
            try:
                start = res.muscle
            except ValueError:
                start = None
    k_lin = 5 - len(fixed)
    if start is None:
        row = ModelRow("linear", d["parameters"], lof, why or res.reason or "no linear fit",
                       None, k_lin, None, None)
        rows = [row] + [ModelRow(v, {}, None, "not fitted: identify gave no linear fit of "
                                 "all five parameters to start from", None, k_lin + 1, None,
                                 None) for v in names]
        return ModelComparison(tuple(rows), "linear", "no model fitted: " + row.refused_reason,
                               False, float(alpha), res, {}, cost)
    if not levers:
        prob = Problem(res.analyses, [_delay(a, method, delay) for a in res.analyses],
                       nthread=nthread, delay_free=delay == "auto")
    n = prob.n_real
    fits, stage1 = {}, {}
    t = time.perf_counter()
    stage1["linear"] = fit_model(prob, None, start, fixed)
    lin1 = stage1["linear"].muscle
    scales = lever_reach(prob, lin1) if levers else reach(lin1, recs)
    for name in names:
        v = VARIANTS[name]
        stage1[name] = fit_model(prob, v, lin1, fixed, unit=v.unit_si(lin1, scales))
    # the noise measured again on the best model's residual (.problem), then every model
    # refitted against it from its own estimate
    best = min((k for k in stage1 if stage1[k].forces), key=lambda k: stage1[k].X,
               default="linear")
    prob.remeasure_noise(stage1[best].forces)
    cost["stage1_s"] = time.perf_counter() - t
    for name, f1 in stage1.items():
        t = time.perf_counter()
        v = f1.variant
        fits[name] = fit_model(prob, v, f1.muscle, fixed, unit=f1.unit,
                               z0=None if v is None else float(f1.x[-1]), passes=1,
                               shifts=True)
        cost[name] = {"refit_s": time.perf_counter() - t,
                      "evaluations": f1.evaluations + fits[name].evaluations}
    cost["noise_measured_on"] = best
    lin = fits["linear"]

    def ic(X, k):
        return X + 2 * k, X + k * math.log(n)

    aic, bic = ic(lin.X, lin.n_params)
    rows = [ModelRow("linear", d["parameters"], lof,
                     None if res.ok else (res.reason or "refused"),
                     -0.5 * lin.X, lin.n_params, aic, bic)]
    for name in names:
        v, f = VARIANTS[name], fits[name]
        verdict = f.verdict(files)
        lr = max(0.0, lin.X - f.X)
        aic, bic = ic(f.X, f.n_params)
        rows.append(ModelRow(name, _parameters(f), f.lack_of_fit_p,
                             verdict.reasons[0] if verdict.rejected else None,
                             -0.5 * f.X, f.n_params, aic, bic, lr, _lr_p(v, lr)))
    level = float(alpha) / len(names)
    if not res.ok:
        # a variant the data cannot tell from the linear model is that model, which
        # identify refuses (its nested tests see what a lack of fit does not)
        rows = [r if r.model == "linear" or not r.accepted or r.lr_p < level else
                dataclasses.replace(r, refused_reason=(
                    f"the model with {r.model} is not told from the linear model "
                    f"(likelihood ratio p {r.lr_p:.3g} >= {level:.3g}), which identify "
                    f"refuses: {rows[0].refused_reason}")) for r in rows]
    picked, verdict, ok = _pick(rows, level)
    cost["total_s"] = time.perf_counter() - t0
    return ModelComparison(tuple(rows), picked, verdict, ok, float(alpha), res, fits, cost)


def _lever_problem(res):
    """identify's lever answer as the comparison's start: (start, why not, problem, files)."""
    fit, datas = getattr(res, "lever_fit", None), getattr(res, "lever_data", ())
    files = [dd.name for dd in datas]
    if fit is None or not fit.success or fit.regime != "five":
        why = ("the lever recordings do not give all five parameters (regime "
               f"{getattr(fit, 'regime', None)!r}), which every model is fitted with"
               if fit is not None and fit.success else None)
        return None, why, None, files
    start = Muscle(**{k: float(fit.values[k]) for k in NAMES})
    return start, None, LeverProblem(datas, fit.delays_s), files


def _pick(rows, level: float):
    """The rule of the module doc: (picked, verdict, ok)."""
    lin, var = rows[0], rows[1:]
    better = [r for r in var if r.accepted and r.lr_p is not None and r.lr_p < level]
    if better:
        best = min(better, key=lambda r: r.bic)
        return (best.model, f"{best.model}: it describes the recordings better than the linear "
                f"model (likelihood ratio {best.lr_statistic:.4g}, p {best.lr_p:.3g} < "
                f"{level:.3g}) and fits within the noise"
                + ("" if len(better) == 1 else f"; smallest BIC of {len(better)} that do"), True)
    if lin.accepted:
        return ("linear", "linear: no variant describes the recordings better (every "
                f"likelihood-ratio p >= {level:.3g}) and identify accepts the linear model", True)
    best = min((r for r in rows if r.bic is not None), key=lambda r: r.bic, default=lin)
    return (best.model, "every model is refused by the adequacy rule (the smallest BIC is "
            f"{best.model}'s): {lin.refused_reason}", False)

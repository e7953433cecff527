"""The score test against the nonlinear variants: does the residual follow a bent element?

A weak nonlinearity of the velocity-dependent kind (a dashpot's ``v|v|``
term, the force-velocity curve far from vmax) moves the linear fit's
parameters by more than their intervals while its residual stays within
the noise: the lack of fit and the nested tests of :mod:`.nested` and
:mod:`.shared_beta` do not see it (issue 21: B2 0.0012 g s^2/mm^2 moved B by
+1.6 %, answered with exit 0). What the residual still holds is the part of
the variant's effect that no linear parameter can take, and a Lagrange-
multiplier (score) test looks for exactly that (Rao 1948; Engle 1984): at
the linear fit theta, for each variant v in :data:`SCORE_VARIANTS`,

    s_v = (F(theta, z_v = h) - F(theta, 0)) / h,

the sampled force's derivative in the variant's dimensionless strength z
(:mod:`rig.identify.variants.strengths`: ``z = 1`` is a nonlinearity the
size of its linear element over the range the linear model reaches), is
simulated by the rig's own MuJoCo model at the comparison's coarse step
(:class:`rig.identify.variants.problem.Problem`; the step's error cancels in
the difference to first order) and weighted, transformed and cleared of the
transient and drift exactly as the lack-of-fit residual ``r`` is
(:func:`rig.identify.methods.residual.projected_residual`, each recording's
part divided by ``sqrt(mu0)``, its null ratio, so each real residual has unit
variance under a right model). With ``J`` the residual's Jacobian in the
fitted parameters (log muscle parameters and each fitted delay) and
``S_perp`` the columns ``s_v`` with J's span taken out, the statistic

    LM = | U_k^T r |^2,   U_k the left singular vectors of S_perp with
                          singular values above RANK_TOL of the largest,

is chi-squared on k degrees of freedom under the linear model (k <= the
number of variants; near-collinear directions count once). Where recordings
share their noise (the joint fit's significant residual correlations c), the
statistic is ``b^T (U_k^T Sigma U_k)^-1 b``, ``b = U_k^T r``, Sigma the
residuals' correlation (``c I`` between a pair's bins), as the joint
intervals' sandwich has it. The p-value joins
the adequacy rule (:mod:`.rule`) as one test, ``variants``; each variant's
own one-degree statistic is reported beside it, and the largest names the
element in the reason.

Not tested (``p_value`` None, with why): no converged joint fit, a
simulation that fails (MuJoCo before 3.7.0 has no tendon polynomials), or no
direction left outside J's span. act-max is not among the variants: its
strength's derivative at the linear model is one-sided and felt only at the
train's highest peak (its likelihood-ratio test is in
:func:`rig.identify.variants.compare_models`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy import stats

from rig.errors import DivergenceError, ParameterError
from rig.identify.methods.residual import projected_residual
from rig.model.nonlinearity import Nonlinearity
from rig.theory.sampled import model_dft, muscle_state_space

__all__ = ["RANK_TOL", "SCORE_STEP", "SCORE_VARIANTS", "variant_score"]

#: The variants whose directions the test looks along (the element each bends: the series
#: spring's quadratic term, the parallel spring's cubic one, the dashpot's v|v| term, the
#: force-velocity curve).
SCORE_VARIANTS = ("ki2", "kp3", "B2", "fv-vmax")
#: Strength step of the derivative, dimensionless (a nonlinearity 1/1000 of its linear
#: element at the reach: in the linear regime, and far above the simulation's round-off).
SCORE_STEP = 1e-3
#: Singular values of the projected directions below this fraction of the largest are one
#: direction counted twice (near-collinear variants), not a degree of freedom.
RANK_TOL = 1e-6
#: Relative step of the finite-difference Jacobian in each log muscle parameter.
FD_REL = 1e-6
#: Step of the finite-difference Jacobian in a delay, s.
FD_DELAY_S = 1e-7

def _not_tested(why: str) -> dict:
    return {"p_value": None, "verdict": f"not tested: {why}"}


def _interleave(z: np.ndarray) -> np.ndarray:
    out = np.empty(2 * z.size)
    out[0::2], out[1::2] = z.real, z.imag
    return out


def _directions(a, muscle, delay, dF: list) -> np.ndarray:
    """The columns ``dF`` (one sampled force each) as residual directions of recording ``a``."""
    pr = a.lof_prep
    md = model_dft(muscle_state_space(muscle, a.rec.load), pr.layout, delay, pr.bins, pr.w)
    T = np.concatenate([md.transient, pr.drift], axis=1) * pr.scale[:, None]
    Ti = np.empty((2 * T.shape[0], T.shape[1]))
    Ti[0::2], Ti[1::2] = T.real, T.imag
    skip = int(a.skipped_samples)
    cols = []
    for g in dF:
        y = np.asarray(g, dtype=float)[skip:]
        cols.append(_interleave(np.fft.rfft(y - y.mean())[pr.bins] * pr.scale))
    S = np.array(cols).T
    coef, *_ = np.linalg.lstsq(Ti, S, rcond=None)      # the transient and drift out
    return S - Ti @ coef


def _jacobian(a, muscle, delay, free, delay_free: bool) -> tuple[np.ndarray, np.ndarray]:
    """Recording ``a``'s residual r and its columns in log(free) (and its delay)."""
    pr = a.lof_prep

    def res(m, d):
        return projected_residual(pr, muscle_state_space(m, a.rec.load), d)[0]

    r = res(muscle, delay)
    cols = [(res(replace(muscle, **{n: getattr(muscle, n) * (1.0 + FD_REL)}), delay) - r)
            / FD_REL for n in free]
    if delay_free:
        cols.append((res(muscle, delay + FD_DELAY_S) - r) / FD_DELAY_S)
    return r, np.array(cols).T


def _shared_pairs(joint) -> list:
    """The joint fit's significant residual correlations: (i, j, c) per pair of recordings.

    Shared noise (one noise stream under two loads) makes the residuals of
    two recordings correlated bin by bin (:func:`rig.identify.methods.joint.residual_correlation`);
    ``b = U^T r`` then has covariance ``U^T Sigma U``, not the identity.
    """
    out = []
    for pr in (getattr(joint, "correlation", None) or {}).get("pairs", []):
        if pr.get("significant"):
            i, j = pr["recordings"]
            out.append((int(i), int(j), float(pr["correlation"])))
    return out


def _covariance(V: np.ndarray, shared: list, edges) -> np.ndarray:
    """``V^T Sigma V`` for residuals of unit variance, ``c I`` between the parts of a pair.

    A pair whose parts differ in size (other bins) is bounded instead: ``|c|``
    added on the diagonal (``2 |a^T b| <= |a|**2 + |b|**2``), conservative.
    """
    C = V.T @ V
    for i, j, c in shared:
        Vi, Vj = V[edges[i]:edges[i + 1]], V[edges[j]:edges[j + 1]]
        if Vi.shape == Vj.shape:
            X = c * (Vi.T @ Vj)
            C = C + X + X.T
        else:
            C = C + abs(c) * np.diag(np.diag(V.T @ V))
    return C


def variant_score(analyses, joint, delay_free: bool, nthread: int | None = None) -> dict:
    """The score test of the module doc on identify's joint fit.

    Parameters
    ----------
    analyses : sequence of rig.identify.api.Analysis
        The recordings (each with ``lof_prep``, ``null_ratio``, ``skipped_samples``).
    joint : JointFit or None
        The joint fit (its muscle, free parameters and delays).
    delay_free : bool
        The delays were fitted (each adds a column to J).
    nthread : int, optional
        Threads of the simulations.

    Returns
    -------
    dict
        ``p_value`` (None when not tested, ``verdict`` says why), ``statistic``
        (LM), ``dof`` (k), ``F`` (LM / k), ``per_variant`` (name -> its own
        one-degree statistic and p), ``strongest`` and ``verdict``.
    """
    if joint is None or not joint.success or joint.unidentified:
        return _not_tested("no converged joint fit that determines every parameter")
    # function-level: rig.identify.variants sits on identify's answer (compare_models)
    from rig.identify.variants.problem import Problem
    from rig.identify.variants.scales import reach
    from rig.identify.variants.strengths import VARIANTS

    muscle = joint.muscle
    if any(d is None for d, _ in joint.delays):
        return _not_tested("a recording without a delay")
    delays = [float(d) for d, _ in joint.delays]
    names, trials = [], [(muscle, None)]
    try:
        scales = reach(muscle, [a.rec for a in analyses])
        for n in SCORE_VARIANTS:
            v = VARIANTS[n]
            unit = v.unit_si(muscle, scales)
            if math.isfinite(unit) and unit > 0.0:
                names.append(n)
                trials.append((muscle, Nonlinearity(**{v.field: v.value_si(SCORE_STEP, unit)})))
        if not names:
            return _not_tested("the linear model reaches no extension or speed")
        forces = Problem(analyses, delays, nthread=nthread).forces(trials)
    except (DivergenceError, ParameterError, ValueError) as e:
        return _not_tested(f"the variants' simulation failed ({e})")
    rs, Js, Ss = [], [], []
    n_delay = len(analyses) if delay_free else 0
    for i, a in enumerate(analyses):
        norm = 1.0 / math.sqrt(float(np.mean(a.null_ratio)))
        r, J = _jacobian(a, muscle, delays[i], joint.free, delay_free)
        dF = [(forces[k][i] - forces[0][i]) / SCORE_STEP for k in range(1, len(trials))]
        S = _directions(a, muscle, delays[i], dF)
        Jf = np.zeros((r.size, len(joint.free) + n_delay))
        Jf[:, :len(joint.free)] = J[:, :len(joint.free)]
        if delay_free:
            Jf[:, len(joint.free) + i] = J[:, -1]
        rs.append(r * norm)
        Js.append(Jf * norm)
        Ss.append(S * norm)
    edges = np.cumsum([0] + [r.size for r in rs])
    r, J, S = np.concatenate(rs), np.concatenate(Js), np.concatenate(Ss)
    Q, _ = np.linalg.qr(J)
    S_perp = S - Q @ (Q.T @ S)
    U, sv, _ = np.linalg.svd(S_perp, full_matrices=False)
    if not sv.size or not sv[0] > 0.0:
        return _not_tested("the variants' directions lie in the linear parameters' span")
    k = int(np.count_nonzero(sv > RANK_TOL * sv[0]))
    shared = _shared_pairs(joint)
    Uk = U[:, :k]
    b = Uk.T @ r
    lm = float(b @ np.linalg.solve(_covariance(Uk, shared, edges), b))
    per = {}
    for j, n in enumerate(names):
        s = S_perp[:, j]
        var = float(_covariance(s[:, None], shared, edges)[0, 0])
        # a direction the linear parameters take whole is no test of its own
        kept = float(np.linalg.norm(s)) > RANK_TOL * float(np.linalg.norm(S[:, j]))
        one = float((s @ r) ** 2 / var) if kept and var > 0.0 else 0.0
        per[n] = {"statistic": one, "p_value": float(stats.chi2.sf(one, 1))}
    strongest = max(per, key=lambda n: per[n]["statistic"])
    p = float(stats.chi2.sf(lm, k))
    return {"p_value": p, "statistic": lm, "dof": k, "F": lm / k, "per_variant": per,
            "strongest": strongest,
            "verdict": f"LM {lm:.4g} on {k} dof (p {p:.3g}); strongest {strongest}"}

"""Does one muscle explain every load? The joint model against free per-recording fits.

Each elastic (or isometric) recording has its own Eq. (8) fit: G0 and two
rates, free. The joint model (Eq. 7 at every load, :mod:`rig.identify.methods.joint`)
ties them together: with ki, kp, B, C and beta shared, the rates must move
with ke as Eq. (9) says (beta fixed, alpha = (kp + ki || ke-series) / B) and
G0 as Eq. (13) says. The joint model is the free model with these
constraints, so the two are nested, fitted to the same weighted residuals
(each recording's ``preps[method]``). Both fitted models are then evaluated
on the lack-of-fit test's weighting (``lof_prep``: the local polynomial
noise, floored at the fits' precision, :mod:`rig.identify.prepare`): with X_0
and X_1 the joint and free weighted residual sums there, mu_0 the noise
estimate's null mean per real residual (:func:`rig.analysis.lpm.null_noise_ratio`)
and q the difference of the fits' degrees of freedom (``3 n - (free
parameters)``, delays on both sides),

``D = (X_0 - X_1) / mu_0``, ``p = 1 - chi2_cdf(D; q)``

(the extra-sum-of-squares test of nested nonlinear least squares with the
noise measured independently of the fits; Bates & Watts, *Nonlinear
Regression Analysis*, 1988, Sec. 3.5, with a known variance). The measured
noise, not the free fits' residual, scales it so that an exact, noise-free
record (both residuals at the fits' precision, below the floor) is not
rejected, as the lack-of-fit test does not reject it. It is more general
than the shared-beta test (:mod:`.shared_beta`, which frees beta alone): a
series spring that stiffens moves the rates against Eq. (9) without moving
beta, a force-velocity law moves the faster rate and G0 together.

A nonlinear muscle breaks the constraints: its best linear approximation
differs from load to load (the operating range, the velocities, the
active state's level all change with ke), which no one set of five
parameters reproduces. A load that is wrong (a spring mislabelled) does the
same, so the reason says both.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from rig.identify.methods.residual import projected_residual
from rig.theory.sampled import muscle_state_space, second_order_state_space

__all__ = ["joint_against_free"]


def _not_tested(reason: str) -> dict:
    return {"p_value": None, "verdict": f"not tested: {reason}"}


def joint_against_free(method: str, analyses, joint) -> dict:
    """``diagnostics.adequacy``'s nested test: the joint model against free Eq. (8) fits.

    Parameters
    ----------
    method : {"freq", "time"}
        The preparations and fits compared (``a.preps[method]``, ``a.fits[method]``).
    analyses : sequence of rig.identify.api.Analysis
        The per-recording stage.
    joint : JointFit or None
        The joint fit on the same preparations.

    Returns
    -------
    dict
        ``p_value`` (None when not tested, with ``verdict`` saying why),
        ``statistic`` (D), ``dof`` (q), ``F`` (D / q, the misfit's variance
        per extra parameter against the noise), ``X_joint``, ``X_free``,
        ``null_mean`` and ``verdict``.
    """
    if len(analyses) < 2:
        return _not_tested("one recording (the test compares loads)")
    if joint is None or not joint.success or joint.unidentified:
        return _not_tested("no converged joint fit that determines every parameter")
    fits = [a.fits.get(method) for a in analyses]
    if any(f is None for f in fits):
        return _not_tested("a load with mass or damping has no free Eq. (8) fit")
    if not all(f.success for f in fits):
        return _not_tested("an Eq. (8) fit did not converge")
    X0 = X1 = 0.0
    ratio, n_bins = 0.0, 0
    for a, f, (d, _) in zip(analyses, fits, joint.delays):
        r1, _ = projected_residual(a.lof_prep, second_order_state_space(f.G0.value, f.q, f.p),
                                   f.delay.value)
        r0, _ = projected_residual(a.lof_prep, muscle_state_space(joint.muscle, a.rec.load), d)
        X0 += float(r0 @ r0)
        X1 += float(r1 @ r1)
        ratio += float(np.sum(a.null_ratio))
        n_bins += a.lof_prep.bins.size
    mu0 = ratio / max(n_bins, 1)
    q = int(joint.dof) - int(sum(f.dof for f in fits))
    if q < 1:
        return _not_tested(f"the joint model has as many parameters as the free fits (q = {q})")
    if not (np.isfinite(X0) and np.isfinite(X1)):
        return _not_tested("a residual that is not finite")
    D = max(X0 - X1, 0.0) / mu0
    p = float(stats.chi2.sf(D, q))
    return {"p_value": p, "statistic": float(D), "dof": q, "X_joint": X0, "X_free": X1,
            "null_mean": mu0, "F": float(D / q),
            "method": "extra-sum-of-squares test against the measured noise: the joint model "
                      "(five parameters shared, Eq. 7 at every load) against each "
                      "recording's free Eq. (8) fit",
            "verdict": f"D = {D:.3g} on {q} dof, p = {p:.3g}"}

"""What the sysid fit may report: covariance, rank, and the reasons for nulls (for :mod:`.fit`).

Three checks, each giving a parameter a null value with its reason:

* **Symmetry**: a single load without mass or damping (one elastic load, or
  the isometric one alone) gives Eq. (8)'s two rates and G0, symmetric in the
  rates: which one is beta is not determined (however regular the Jacobian is
  locally), unless beta, or ki, kp and B together, are held.
* **Structure** (Eq. 7): the closed-form response at the recordings' loads,
  ``G(2 pi i f)`` over 0.1 Hz to 1 kHz (:func:`rig.theory.closed_form.G`),
  differentiated in the log-parameters at the estimate. A direction with a
  singular value below :data:`RANK_TOL` of the largest (column-scaled) is one
  the loads cannot see in the paper's model; a parameter (or k, Eq. 16) with a
  component above :data:`NULL_COMPONENT_TOL` along it is not determined. This
  is asked of the paper's model and not only of the MuJoCo fit, because the
  discretised model also depends, weakly and artificially, on combinations
  Eq. (7) does not: its node masses ``(ki + kp) dt**2`` and ``(ki + ke) dt**2``
  lift one of the two null directions of a single spring to a singular value
  of ~1.5e-3 at dt = 1 ms, which is not information about the muscle.
* **Uniqueness** (one load with mass): Eq. (7) is ``ke ki C / ((s + beta)
  P(s))`` with P cubic (Eq. 4); exchanging beta with a real rate of P and
  solving P's three coefficients for ki, kp and B (closed form, see
  :func:`alternatives`) gives another muscle with the same response to
  round-off - for the stiff muscle under ke 66 g/mm, M 300 g: ki +2.5 %, kp
  +33 %, B -0.2 %, C -2.7 %, beta -22 % (beta 40 -> 31.1 1/s). Where such a
  muscle is valid (positive, and agrees with every held value), each
  parameter it changes is null: a single mass-loaded recording is locally
  regular (rank 5) but not unique.
* **Numerics** (the MuJoCo fit): the same rank test on the Jacobian of the
  fit's residual; ``cond(J^T J)`` is reported (about 1e21 for one spring,
  5e2 for two springs and the isometric load).

Intervals: Wald intervals in log space, ``exp(log v +- t se)``, from
``s2 (J^T J)^+`` on the directions the fit sees (SVD of the column-scaled
Jacobian), ``s2`` the pooled variance of the weighted residual with
``n - p - n_linear`` degrees of freedom and Student's t; k by the delta method.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from rig.theory import closed_form as cf
from rig.model.params import Muscle
from rig.identify.result import Estimate
from rig.identify.fixed import NAMES
from rig.identify.sysid.spec import muscle_from_x

__all__ = ["NULL_COMPONENT_TOL", "RANK_TOL", "alternatives", "estimates", "linearise",
           "scaled", "structural"]

#: Singular values of a column-scaled Jacobian below this fraction of the largest
#: count as zero: cond(J^T J) above 1 / RANK_TOL**2 = 1e14 is rank-deficient.
RANK_TOL = 1e-7
#: A parameter whose unit log-gradient has a larger component in the null space is not identified.
NULL_COMPONENT_TOL = 1e-3
#: Another muscle differs in a parameter (or agrees with a held one) beyond/within this.
UNIQUE_TOL = 1e-6
#: Frequencies of the structural check, Hz.
STRUCTURE_FREQS_HZ = np.logspace(-1.0, 3.0, 120)
#: Half-width of its central differences, log units (truncation ~1e-10: far below RANK_TOL).
STRUCTURE_STEP = 1e-5


def scaled(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns scaled to unit length, and the lengths."""
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0.0] = 1.0
    return J / norms, norms


def null_component(g: np.ndarray, Vnull: np.ndarray) -> float:
    """Length of the part of the unit vector along ``g`` that lies in span(Vnull)."""
    n = float(np.linalg.norm(g))
    if n == 0.0 or Vnull.shape[1] == 0:
        return 0.0
    return float(np.linalg.norm(Vnull.T @ (g / n)))


def linearise(J: np.ndarray, res: np.ndarray, n_lin: int) -> dict:
    """SVD of the fit's scaled Jacobian: rank, cond(J^T J), covariance, pseudo-inverse."""
    p = J.shape[1]
    dof = res.size - p - n_lin
    s2 = float(res @ res) / dof
    Js, norms = scaled(J)
    U, sv, Vt = np.linalg.svd(Js, full_matrices=False)
    cond = float((sv[0] / sv[-1]) ** 2) if sv[-1] > 0 else math.inf
    keep = sv > RANK_TOL * sv[0]
    Vk = Vt[keep].T
    cov = (Vk / sv[keep] ** 2) @ Vk.T * s2 / np.outer(norms, norms)
    pinv = ((Vk / sv[keep]) @ U[:, keep].T) / norms[:, None]
    return {"dof": dof, "s2": s2, "sv": sv, "cond": cond, "keep": keep,
            "null": Vt[~keep].T, "cov": cov, "pinv": pinv,
            "t": float(stats.t.ppf(0.975, dof))}


def structural(muscle: Muscle, loads, fixed: dict) -> dict:
    """Rank and null space of Eq. (7) at ``loads`` in the free log-parameters (module doc)."""
    free = [n for n in NAMES if n not in fixed]
    if not free:
        return {"rank": 0, "sv": np.zeros(0), "null": np.zeros((0, 0)), "cond": 1.0}
    x = np.array([math.log(getattr(muscle, n)) for n in free])
    s = 2j * math.pi * STRUCTURE_FREQS_HZ
    scale = [float(np.abs(np.ravel(cf.G(muscle, ld, 0.0))[0])) or 1.0 for ld in loads]

    def response(xv):
        m = muscle_from_x(xv, fixed)
        return np.concatenate([(cf.G(m, ld, s) / sc).view(np.float64)
                               for ld, sc in zip(loads, scale)])

    h = STRUCTURE_STEP
    J = np.column_stack([(response(x + h * e) - response(x - h * e)) / (2 * h)
                         for e in np.eye(len(free))])
    _, sv, Vt = np.linalg.svd(scaled(J)[0], full_matrices=False)
    keep = sv > RANK_TOL * sv[0]
    return {"rank": int(keep.sum()), "sv": sv, "null": Vt[~keep].T,
            "cond": float((sv[0] / sv[-1]) ** 2) if sv[-1] > 0 else math.inf}


def alternatives(muscle: Muscle, load) -> list:
    """Other muscles with the same Eq. (7) under ``load`` (M > 0): beta exchanged with a
    real rate of P(s) (module doc). With ``P'(s) = M B' (s^3 + a2 s^2 + a1 s + a0)`` of
    roots ``-beta`` and P's other two, Eq. (4)'s coefficients give, in turn,
    ``ki' + kp' = B' sigma`` (``sigma = a2 - D/M``), ``ki' = M a1 - D sigma - ke``,
    ``B' = ki'^2 / (sigma (ki' + ke) - M a0)``, and C' keeps G(0) (Eq. 13's form)."""
    if load.is_isometric or not load.M > 0:
        return []
    M, D, ke = load.M, load.D, load.ke
    roots = np.roots(cf.P_coefficients(muscle, load))
    p0 = muscle.kp * muscle.ki + muscle.kp * ke + muscle.ki * ke
    out = []
    for j, r in enumerate(roots):
        if abs(r.imag) > 1e-9 * abs(r) or abs(-r.real - muscle.beta) <= 1e-9 * muscle.beta:
            continue
        mon = np.real(np.poly([-muscle.beta] + [q for i, q in enumerate(roots) if i != j]))
        a2, a1, a0 = mon[1], mon[2], mon[3]
        sigma = a2 - D / M
        ki = M * a1 - D * sigma - ke
        den = sigma * (ki + ke) - M * a0
        if not (ki > 0 and den > 0):
            continue
        B = ki ** 2 / den
        kp = B * sigma - ki
        beta = -float(r.real)
        if not (kp >= 0 and beta > 0):
            continue
        p0n = kp * ki + kp * ke + ki * ke
        C = muscle.C * muscle.ki * beta * p0n / (ki * muscle.beta * p0)
        out.append(Muscle(ki=float(ki), kp=float(kp), B=float(B), C=float(C), beta=beta))
    return out


#: A log-space half-width at or beyond this (a factor e**50) is no interval at all.
UNBOUNDED_LOG = 50.0
#: Why an estimate whose interval is unbounded has no value (as the freq and time methods).
UNBOUNDED = ("not determined by these recordings: its 95 % interval is unbounded (wider than "
             "a factor e**50 either way)")


def _interval(v: float, var: float, t: float) -> tuple:
    se = math.sqrt(max(var, 0.0))
    return (v * math.exp(-t * se), v * math.exp(t * se))


def estimates(inputs, fixed: dict, x: np.ndarray, lin: dict, bias: np.ndarray,
              converged: bool, message: str) -> tuple[dict, list, dict]:
    """name -> Estimate (SI), messages, and the structural check's diagnostics."""
    free = [n for n in NAMES if n not in fixed]
    cov, tq = lin["cov"], lin["t"]
    values = {n: float(np.exp(x[i])) for i, n in enumerate(free)}
    values.update(fixed)
    muscle = Muscle(**values)
    loads = [r.load for r in inputs]
    distinct = {(ld.ke, ld.M, ld.D) for ld in loads}
    plain = len(distinct) == 1 and loads[0].M == 0.0 and loads[0].D == 0.0
    beta_ambiguous = plain and "beta" not in fixed and not {"ki", "kp", "B"} <= set(fixed)
    st = structural(muscle, loads, fixed)
    why_struct = (f"not identifiable from these loads: the Jacobian is rank-deficient "
                  f"(cond(J^T J) = {lin['cond']:.3g}); Eq. (7) at them depends on the free "
                  f"parameters through {st['rank']} combinations, not {len(free)}")
    why_num = (f"not identifiable from these recordings: the fit's Jacobian is "
               f"rank-deficient (cond(J^T J) = {lin['cond']:.3g} > {1 / RANK_TOL ** 2:.0e})")
    alts = []
    if len(distinct) == 1:
        alts = [a for a in alternatives(muscle, loads[0])
                if all(abs(getattr(a, n) / v - 1.0) <= UNIQUE_TOL for n, v in fixed.items()
                       if v != 0.0)]
    changed = {n for a in alts for n in NAMES
               if abs(getattr(a, n) / getattr(muscle, n) - 1.0) > UNIQUE_TOL}
    if any(muscle.kp > 0 and abs(cf.k_effective(a) / cf.k_effective(muscle) - 1.0) > UNIQUE_TOL
           for a in alts):
        changed.add("k")
    why_alt = None
    if alts:
        a = alts[0].to_paper_units()
        why_alt = ("not unique under one load with mass: beta exchanged with a real rate of "
                   "P(s) (Eq. 4) gives another muscle with the same response (Eq. 7): ki "
                   f"{a['ki']:.4g}, kp {a['kp']:.4g} g/mm, B {a['B']:.4g} g*s/mm, C "
                   f"{a['C']:.4g} g, beta {a['beta']:.4g} 1/s; give a recording under a "
                   "second load or fix a parameter")

    def reason(g, name=None):
        if null_component(g, st["null"]) > NULL_COMPONENT_TOL:
            return why_struct
        if why_alt is not None and name in changed:
            return why_alt
        if null_component(g, lin["null"]) > NULL_COMPONENT_TOL:
            return why_num
        if not converged:
            return "the fit did not converge: " + message
        return None

    params, msgs = {}, []
    for i, n in enumerate(free):
        why = reason(np.eye(len(free))[i], n)
        if n == "beta" and beta_ambiguous:
            params[n] = Estimate.null(
                "one load without mass or damping: Eq. (8) is symmetric in its two rates, so "
                "which one is beta is not determined; give a recording under a second load "
                "or fix beta")
        elif why is not None:
            params[n] = Estimate.null(why)
        elif not tq * math.sqrt(max(cov[i, i], 0.0)) < UNBOUNDED_LOG:
            params[n] = Estimate.null(UNBOUNDED)
        else:
            params[n] = Estimate(values[n], _interval(values[n], cov[i, i], tq))
            hw = tq * math.sqrt(max(cov[i, i], 0.0))
            if abs(bias[i]) > hw:
                msgs.append(f"{n}: the step's estimated bias ({100 * math.expm1(bias[i]):+.3g} "
                            f"%) exceeds the 95 % interval's half-width ({100 * hw:.3g} %); "
                            "check with a smaller dt")
    for n in fixed:
        params[n] = Estimate(fixed[n], None, "held fixed", fixed=True)
    # k of Eq. (16): d log k / d log ki = kp/(ki+kp), d log k / d log kp = ki/(ki+kp)
    kval = cf.k_effective(muscle)
    gk = np.array([{"ki": muscle.kp, "kp": muscle.ki}.get(n, 0.0) for n in free]) \
        / (muscle.ki + muscle.kp)
    why = None if not gk.any() else reason(gk, "k")
    if "ki" in fixed and "kp" in fixed:
        params["k"] = Estimate(kval, None, "from the fixed ki and kp (Eq. 16)")
    elif fixed.get("kp") == 0.0:
        params["k"] = Estimate(0.0, None, "kp = 0 (held): k = 0 (Eq. 16)")
    elif why is not None:
        params["k"] = Estimate.null("k (Eq. 16): " + why)
    elif not tq * math.sqrt(max(float(gk @ cov @ gk), 0.0)) < UNBOUNDED_LOG:
        params["k"] = Estimate.null("k (Eq. 16): " + UNBOUNDED)
    else:
        params["k"] = Estimate(kval, _interval(kval, float(gk @ cov @ gk), tq))
    diag = {"structural_rank": st["rank"], "structural_cond_JtJ": st["cond"],
            "structural_singular_values": [float(v) for v in st["sv"]],
            "alternatives": [a.to_paper_units() for a in alts]}
    return params, msgs, diag

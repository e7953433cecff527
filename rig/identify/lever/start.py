"""Starting values for the lever fit: linear least squares over a grid of the two rates.

With alpha = (kp + ki)/B and beta fixed, the model of rig.identify.lever.model is
linear in what is left (rig.theory.lever's impulse responses):

    F = ki x - (ki^2/B) y_alpha + G (s_beta - s_alpha)/(alpha - beta) + F0,

y_alpha the first-order-hold filter of x at rate alpha (y' = -alpha y + x),
s_r = sum_k e^(-r (t - t_k)) over the stimuli t_k <= t, and G = ki C/B
(Hu = G/((s + alpha)(s + beta))). Each grid cell is one linear solve; the best
cell gives ki = a, B = ki^2/b, kp = alpha B - ki, C = G B/ki. The grid: 16 rates
log-spaced over [0.5, 5000] 1/s, which holds every muscle of the project
(plantaris alpha 75, beta 13 1/s) with room.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

__all__ = ["GRID_PER_S", "fo_hold", "exp_train", "grid_start"]

#: The rates tried, 1/s.
GRID_PER_S = np.geomspace(0.5, 5000.0, 16)
#: Other starts kept (the best cells of other alpha), tried where the first fit is refused.
ALTERNATIVES = 3
#: The start's linear solves use every m-th sample, m chosen to keep about this many rows.
ROWS = 8000


def fo_hold(t: np.ndarray, x: np.ndarray, rate: float) -> np.ndarray:
    """y with y' = -rate y + x, y(t0) = 0, x linear between samples (uniform t), exactly."""
    h = float(t[1] - t[0]) if t.size > 1 else 1.0
    z = rate * h
    e = np.exp(-z)
    phi1 = -np.expm1(-z) / z
    phi2 = (z + np.expm1(-z)) / z**2 if z > 1e-2 else 0.5 - z / 6 + z**2 / 24 - z**3 / 120
    drive = h * phi1 * x[:-1] + h * phi2 * np.diff(x)
    y = np.zeros_like(x)
    y[1:] = scipy.signal.lfilter([1.0], [1.0, -e], drive)
    return y


def exp_train(t: np.ndarray, stimuli: np.ndarray, rate: float) -> np.ndarray:
    """s(t_j) = sum over t_k <= t_j of e^(-rate (t_j - t_k)), uniform t, stimuli anywhere."""
    h = float(t[1] - t[0])
    j = np.searchsorted(t, stimuli, side="left")       # first sample at or after each
    keep = j < t.size
    w = np.zeros_like(t)
    np.add.at(w, j[keep], np.exp(-rate * (t[j[keep]] - stimuli[keep])))
    return scipy.signal.lfilter([1.0], [1.0, -np.exp(-rate * h)], w)


def _solve(columns, f):
    A = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(A, f, rcond=None)
    r = f - A @ coef
    return coef, float(r @ r)


def grid_start(datas, regime: str) -> dict:
    """Starting values (SI) for ``regime`` ("five", "passive", "isometric") on the recordings.

    Returns the best grid cell's ``ki``, ``kp``, ``B``, ``C``, ``beta`` (those the
    regime has) or, for "isometric", ``G``, ``r1``, ``r2``; and ``offsets``, one
    F0 per recording; ``alternatives``, the same for the best cells of up to
    :data:`ALTERNATIVES` other alpha (next best first: the starts to try where
    the first lands in a local minimum). Cells whose linear solve gives a
    non-physical muscle (ki, B or kp <= 0) are skipped.
    """
    cells = []
    rates = GRID_PER_S
    pairs = ([(a, None) for a in rates] if regime == "passive" else
             [(a, b) for a in rates for b in rates if regime == "five" or b > a])
    ys = {a: [fo_hold(d.t_s, d.x_m, a) for d in datas] for a in rates} \
        if regime != "isometric" else {}
    ss = {r: [exp_train(d.t_s, d.stimulus_times_s, r) for d in datas] for r in rates} \
        if regime != "passive" else {}
    n_rec = len(datas)
    f = np.concatenate([d.force_N for d in datas])
    rows = slice(None, None, max(1, f.size // ROWS))      # the start needs no more rows
    f = f[rows]
    ones = [np.concatenate([np.full(d.n, float(i == j)) for j, d in enumerate(datas)])[rows]
            for i in range(n_rec)]
    for a, b in pairs:
        if regime != "isometric" and b is not None and abs(a - b) < 1e-9 * a:
            continue
        cols = list(ones)
        if regime != "isometric":
            cols += [np.concatenate([d.x_m for d in datas])[rows],
                     np.concatenate(ys[a])[rows]]
        if regime != "passive":
            cols.append(np.concatenate([(sb - sa) / (a - b)
                                        for sa, sb in zip(ss[a], ss[b])])[rows])
        coef, rss = _solve(cols, f)
        if regime == "isometric":
            G = coef[n_rec]
            if G <= 0:
                continue
            cand = {"G": G, "r1": a, "r2": b}
        else:
            ki, bb = coef[n_rec], -coef[n_rec + 1]
            if ki <= 0 or bb <= 0:
                continue
            B = ki**2 / bb
            kp = a * B - ki
            if kp <= 0:
                continue
            cand = {"ki": ki, "kp": kp, "B": B}
            if regime == "five":
                C = coef[n_rec + 2] * B / ki
                if C <= 0:
                    continue
                cand.update(C=C, beta=b)
        cells.append((rss, a, cand, coef[:n_rec]))
    if not cells:
        return {}
    cells.sort(key=lambda c: c[0])
    picked, seen = [], set()
    for _rss, a, cand, off in cells:                 # the best cell of each alpha
        if a not in seen:
            seen.add(a)
            picked.append({**cand, "offsets": [float(v) for v in off]})
    return {**picked[0], "alternatives": picked[1:1 + ALTERNATIVES]}


def mixed_start(datas) -> dict:
    """Starting values for lever and load recordings fitted jointly (regime "five").

    The lever recordings' own grid start (:func:`grid_start`: "five" where they
    have stimuli, else "passive"); where they have none, C and beta from the
    loads' recordings: over the grid of beta, the loads' force with C = 1
    (Eq. 7 is linear in C) fitted by one linear solve with their offsets. The
    loads' offsets: the mean of force minus model. Empty where no start is found.
    """
    from rig.identify.lever.model import predict
    from rig.model.params import Muscle
    lever = [d for d in datas if d.sampling != "load"]
    loads = [d for d in datas if d.sampling == "load"]
    stimulated = any(d.stimulus_times_s.size for d in lever)
    start = grid_start(lever, "five" if stimulated else "passive")
    if not start:
        return {}
    if not stimulated:
        best = None
        for beta in GRID_PER_S:
            m = Muscle(ki=start["ki"], kp=start["kp"], B=start["B"], C=1.0, beta=beta)
            cols = [np.concatenate([predict(m, d) for d in loads])]
            cols += [np.concatenate([np.full(d.n, float(i == j)) for j, d in enumerate(loads)])
                     for i in range(len(loads))]
            coef, rss = _solve(cols, np.concatenate([d.force_N for d in loads]))
            if coef[0] > 0 and (best is None or rss < best[0]):
                best = (rss, beta, coef[0])
        if best is None:
            return {}
        start.update(beta=best[1], C=best[2])
    m = Muscle(ki=start["ki"], kp=start["kp"], B=start["B"], C=start["C"], beta=start["beta"])
    own = iter(start["offsets"])
    offsets = [float(np.mean(d.force_N - predict(m, d))) if d.sampling == "load" else next(own)
               for d in datas]
    return {**{k: start[k] for k in ("ki", "kp", "B", "C", "beta")}, "offsets": offsets,
            "alternatives": []}

"""Starting values for the lever fit: linear least squares over a grid of the two rates.

With alpha = (kp + ki)/B and beta fixed, the model of rig.identify.lever.model is
linear in what is left (rig.theory.lever's impulse responses):

    F = ki x - (ki^2/B) y_alpha + G (s_beta - s_alpha)/(alpha - beta) + F0,

y_alpha the first-order-hold filter of x at rate alpha (y' = -alpha y + x),
s_r = sum_k e^(-r (t - t_k)) over the stimuli t_k <= t, and G = ki C/B
(Hu = G/((s + alpha)(s + beta))), the stimuli t_k shifted by the delay where
one is fitted (a grid of delays, :data:`DELAY_GRID_S`, times the rates'
grid). Each grid cell is one linear solve; the best
cell gives ki = a, B = ki^2/b, kp = alpha B - ki, C = G B/ki. The grid: 16 rates
log-spaced over [0.5, 5000] 1/s, which holds every muscle of the project
(plantaris alpha 75, beta 13 1/s) with room.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from rig.identify.methods.eq8_fit import DELAY_GRID_MAX_S

__all__ = ["DELAY_GRID_S", "GRID_PER_S", "fo_hold", "exp_train", "grid_start", "mixed_start"]

#: The rates tried, 1/s.
GRID_PER_S = np.geomspace(0.5, 5000.0, 16)
#: Other starts kept (the best cells of other alpha), tried where the first fit is refused.
ALTERNATIVES = 3
#: The start's linear solves use every m-th sample, m chosen to keep about this many rows.
ROWS = 8000
#: The delays tried where they are fitted, s: 0 to the load path's grid edge
#: (rig.identify.methods.eq8_fit.DELAY_GRID_MAX_S, 20 ms) in 1 ms (the fit refines it).
DELAY_GRID_S = np.arange(0.0, DELAY_GRID_MAX_S + 1e-12, 1e-3)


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


def _solves(fixed, f, trains, ia: int, regime: str):
    """Least squares of f on the fixed columns plus one stimulus column per cell.

    The cells of alpha = GRID_PER_S[ia]: every other rate b (b > alpha for
    "isometric") at every delay k of ``trains`` (per delay: the trains s_r
    as columns, and their Gram matrix), the column (s_b - s_a)/(a - b). Yields
    ((index of b, k), coefficients (fixed ..., stimulus), residual sum of
    squares): the fixed part by one QR, each column by its projection off it,
    from the trains' products (no column is formed).
    """
    Q, R = np.linalg.qr(fixed)
    qf = Q.T @ f
    fp = f - Q @ qf
    ff = float(fp @ fp)
    if not trains:
        yield (None, 0), np.linalg.lstsq(R, qf, rcond=None)[0], ff
        return
    a = GRID_PER_S[ia]
    ib = np.array([j for j, b in enumerate(GRID_PER_S)
                   if (b > a if regime == "isometric" else j != ia)], dtype=int)
    if not ib.size:
        return
    w = 1.0 / (a - GRID_PER_S[ib])
    for k, (S, gram) in enumerate(trains):
        qs = Q.T @ S
        ns = S.T @ fp                      # = (S off Q).T fp: fp is off Q already
        qc = (qs[:, ib] - qs[:, [ia]]) * w
        num = (ns[ib] - ns[ia]) * w
        den = ((gram[ib, ib] - 2.0 * gram[ia, ib] + gram[ia, ia]) * w**2
               - np.sum(qc * qc, axis=0))
        g = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
        rss = ff - g * num
        base = np.linalg.lstsq(R, qf[:, None] - qc * g[None, :], rcond=None)[0]
        for j, bj in enumerate(ib):
            yield (int(bj), k), np.append(base[:, j], g[j]), float(rss[j])


def _candidate(regime: str, coef, n_rec: int, a: float, b):
    """The cell's parameters (SI), or None where they are not physical (module doc)."""
    if regime == "isometric":
        G = coef[n_rec]
        return {"G": G, "r1": a, "r2": b} if G > 0 else None
    ki, bb = coef[n_rec], -coef[n_rec + 1]
    if ki <= 0 or bb <= 0:
        return None
    B = ki**2 / bb
    kp = a * B - ki
    if kp <= 0:
        return None
    cand = {"ki": ki, "kp": kp, "B": B}
    if regime == "five":
        C = coef[n_rec + 2] * B / ki
        if C <= 0:
            return None
        cand.update(C=C, beta=b)
    return cand


def _delay_grid(delays, regime: str):
    """The delays tried (one common shift of the recordings whose delay is fitted), s."""
    if regime == "passive" or all(d is not None for d in delays):
        return [0.0]
    return list(DELAY_GRID_S)


def grid_start(datas, regime: str, delays=None) -> dict:
    """Starting values (SI) for ``regime`` ("five", "passive", "isometric") on the recordings.

    ``delays``: per recording, the delay held (s) or None (fitted: the grid
    :data:`DELAY_GRID_S` is tried, one common shift of those recordings); all
    0 when not given.

    Returns the best grid cell's ``ki``, ``kp``, ``B``, ``C``, ``beta`` (those the
    regime has) or, for "isometric", ``G``, ``r1``, ``r2``; ``offsets``, one
    F0 per recording; ``delays``, one per recording (s); ``alternatives``, the
    same for the best cells of up to :data:`ALTERNATIVES` other alpha (next best
    first: the starts to try where the first lands in a local minimum). Cells
    whose linear solve gives a non-physical muscle (ki, B or kp <= 0), or for
    "isometric" a gain ki C/B <= 0, are skipped.
    """
    delays = [0.0] * len(datas) if delays is None else list(delays)
    rates = GRID_PER_S
    n_rec = len(datas)
    f = np.concatenate([d.force_N for d in datas])
    rows = slice(None, None, max(1, f.size // ROWS))      # the start needs no more rows
    f = f[rows]
    ones = [np.concatenate([np.full(d.n, float(i == j)) for j, d in enumerate(datas)])[rows]
            for i in range(n_rec)]
    if regime != "isometric":
        xs = np.concatenate([d.x_model_m for d in datas])[rows]
        ys = {a: np.concatenate([fo_hold(d.t_s, d.x_model_m, a) for d in datas])[rows]
              for a in rates}
    grid = _delay_grid(delays, regime)
    trains = []                               # per delay: the trains s_r, their Gram
    if regime != "passive":
        for shift in grid:
            dvec = [shift if d is None else d for d in delays]
            S = np.column_stack([np.concatenate([exp_train(d.t_s, d.stimulus_times_s + dv, r)
                                                 for d, dv in zip(datas, dvec)])[rows]
                                 for r in rates])
            trains.append((S, S.T @ S))
    cells = []
    for ia, a in enumerate(rates):
        fixed = np.column_stack(ones + ([xs, ys[a]] if regime != "isometric" else []))
        for (ib, k), coef, rss in _solves(fixed, f, trains, ia, regime):
            b = None if ib is None else float(rates[ib])
            dvec = [grid[k] if d is None else d for d in delays]
            cand = _candidate(regime, coef, n_rec, a, b)
            if cand is not None:
                cells.append((rss, a, cand, coef[:n_rec], dvec))
    if not cells:
        return {}
    cells.sort(key=lambda c: c[0])
    picked, seen = [], set()
    for _rss, a, cand, off, dvec in cells:           # the best cell of each alpha
        if a not in seen:
            seen.add(a)
            picked.append({**cand, "offsets": [float(v) for v in off],
                           "delays": [float(v) for v in dvec]})
    return {**picked[0], "alternatives": picked[1:1 + ALTERNATIVES]}


def mixed_start(datas, delays=None) -> dict:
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
    delays = [0.0] * len(datas) if delays is None else list(delays)
    lever_delays = [dv for d, dv in zip(datas, delays) if d.sampling != "load"]
    start = grid_start(lever, "five" if stimulated else "passive", lever_delays)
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
    own, own_d = iter(start["offsets"]), iter(start["delays"])
    offsets, dvec = [], []
    for d in datas:
        if d.sampling == "load":
            offsets.append(float(np.mean(d.force_N - predict(m, d))))
            dvec.append(0.0)
        else:
            offsets.append(next(own))
            dvec.append(next(own_d))
    return {**{k: start[k] for k in ("ki", "kp", "B", "C", "beta")}, "offsets": offsets,
            "delays": dvec, "alternatives": []}

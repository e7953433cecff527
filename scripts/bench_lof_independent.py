"""The lack-of-fit test's level on recordings identify did not generate (issue 21, section 3).

Usage::

    python scripts/bench_lof_independent.py [--seeds 24] [--before] [--out docs/data/identify_lof_independent.json]

The generator (:func:`eq8_force`) is written from the paper's closed form
alone: Eq. (8) for an elastic load, ``G(s) = K / ((s + alpha)(s + beta))``
with ``K = ki ke C / (B (ki + ke))`` and alpha of Eq. (9), whose impulse
response is ``K (exp(-alpha t) - exp(-beta t)) / (beta - alpha)``; the force
is the sum of that response over every stimulus, evaluated at each sample
time ``k / fs`` (point sampling). It shares nothing with identify's model: no
state space, no matrix exponential, no DFT identity, no rig code (rig is
imported only to build the recording and to identify it). Its own random
streams draw the train (Poisson; on the sample grid or uniform in time), the
noise (white, a fraction of the noise-free force's standard deviation) and a
train that starts 5 s before the record, so the record does not start at rest.

Each point (sample rate, length, noise, placement) identifies ``--seeds``
records (one 30 g/mm spring; muscle ki 500, kp 200 g/mm, B 9 g s/mm, C 1000 g,
beta 40 1/s) and keeps ``diagnostics.lack_of_fit`` (p-value, statistic over its
null mean). A KS test of the p-values against the uniform law says whether
the test holds its level. Placements:

* ``grid-counts``: stimuli exactly on samples, given as counts (the issue's case);
* ``exact-times``: stimuli anywhere in time, given as exact times;
* ``rounded-counts``: the same off-grid stimuli counted onto the nearest
  sample (a model error that grows with the signal: the test should reject
  it where the noise is low, which is the counted path's other side).

``--before`` adds the same grid-counts points at 1 kHz with the null mean as
it was (noise drawn from the estimate's own wiggly spectrum, plain draws, one
fixed seed): a copy of the old :func:`rig.analysis.lpm.null_noise_ratio` put
in its place for those runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: 1 g weight in N (the paper's unit of force).
G_N = 9.80665e-3
#: The muscle (paper's units) and the spring, g/mm.
MUSCLE_PAPER = {"ki": 500.0, "kp": 200.0, "B": 9.0, "C": 1000.0, "beta": 40.0}
KE_G_PER_MM = 30.0
#: Mean stimulus rate, Hz, and how long the train runs before the record, s.
RATE_HZ, PRE_S = 20.0, 5.0
#: How the stimuli sit on the samples and how identify is told (module doc).
PLACEMENTS = ("grid-counts", "exact-times", "rounded-counts")
#: Coefficient of the coloured (AR(1)) noise rows: 26 dB from DC to 250 Hz at 1 kHz.
AR_COEF = 0.95


def eq8_force(t_s: np.ndarray, taus_s: np.ndarray, *, ki, kp, B, C, beta, ke) -> np.ndarray:
    """Transducer force at times ``t_s`` for impulses at ``taus_s``, Eq. (8), SI.

    The sum over stimuli of ``K (exp(-alpha s) - exp(-beta s)) / (beta -
    alpha)`` N per impulse, ``s = t - tau >= 0`` (0 before the stimulus), with
    ``K = ki ke C / (B (ki + ke))`` (N/s per impulse; the DC gain ``K / (alpha
    beta)`` is Eq. 13's G0) and alpha from Eq. (9). Each response is summed
    until it has decayed by exp(-45).
    """
    alpha = (kp + ki * ke / (ki + ke)) / B
    K = ki * ke * C / (B * (ki + ke))
    fs = 1.0 / (t_s[1] - t_s[0])
    span = int(math.ceil(45.0 / min(alpha, beta) * fs))
    y = np.zeros(t_s.size)
    for tau in taus_s:
        k0 = max(0, int(math.floor(tau * fs)))
        k1 = min(t_s.size, k0 + span + 1)
        if k1 <= k0:
            continue
        s = np.maximum(t_s[k0:k1] - tau, 0.0)
        y[k0:k1] += K * (np.exp(-alpha * s) - np.exp(-beta * s)) / (beta - alpha)
    return y


def record(seed: int, fs: float, T: float, noise: float, placement: str,
           colour: str = "white"):
    """One recording: (force N, stimulus times s in the record, Load).

    ``colour``: ``"white"`` or ``"ar1"`` (each noise sample ``AR_COEF`` times
    the last plus a white one, scaled to the same standard deviation).
    """
    import rig
    # every point draws its own trains and noise (its rate, length, noise and placement
    # in the seed), so the points are independent samples of the p-value
    key = [2026, 21, 3, int(fs), int(T), int(round(noise * 1000)),
           PLACEMENTS.index(placement), int(colour == "ar1"), int(seed)]
    rng_train = np.random.default_rng(key)
    rng_noise = np.random.default_rng(key + [1])
    p = {k: v * G_N * (1e3 if k in ("ki", "kp", "B") else 1.0) if k != "beta" else v
         for k, v in MUSCLE_PAPER.items()}
    ke = KE_G_PER_MM * G_N * 1e3
    n = int(round(T * fs))
    if placement == "grid-counts":
        picks = rng_train.random(int(round((T + PRE_S) * fs))) < RATE_HZ / fs
        taus = np.flatnonzero(picks) / fs - PRE_S
    else:
        m = rng_train.poisson(RATE_HZ * (T + PRE_S))
        taus = np.sort(rng_train.uniform(-PRE_S, T, m))
    t = np.arange(n) / fs
    y = eq8_force(t, taus, ke=ke, **p)
    w = rng_noise.standard_normal(n)
    if colour == "ar1":
        from scipy.signal import lfilter
        w = lfilter([1.0], [1.0, -AR_COEF], w) * math.sqrt(1.0 - AR_COEF ** 2)
    y = y + noise * float(np.std(y)) * w
    inside = taus[(taus >= 0.0) & (taus < n / fs)]
    if placement == "grid-counts":       # counts per sample, as a lab CSV's stimulus column
        counts = np.bincount(np.round(inside * fs).astype(int), minlength=n)
        inside = np.repeat(np.arange(n), counts) / fs
    elif placement == "rounded-counts":
        inside = np.round(inside * fs) / fs
        inside = inside[inside < n / fs]
    return y, inside, rig.Load(ke=ke)


def _old_null(U, bins, noise_var, *, n_samples, n_draws=32, seed=0, half_width=6,
              noise_half_width=32, drift=True):
    """The null mean as it was before issue 21 section 3 (a copy, for ``--before``)."""
    from rig.analysis.lpm import local_design, moving_mean
    idx, Kmat, q = local_design(U, bins, n_samples, half_width, drift)
    Q, _ = np.linalg.qr(Kmat)
    rng = np.random.default_rng(seed)
    sd = np.sqrt(np.asarray(noise_var, dtype=float) / 2.0)
    acc = np.zeros(bins.size)
    for _ in range(int(n_draws)):
        V = sd * (rng.standard_normal(bins.size) + 1j * rng.standard_normal(bins.size))
        Vw = V[idx]
        res = Vw - np.einsum("kwp,kp->kw", Q, np.einsum("kwp,kw->kp", Q.conj(), Vw))
        nv = moving_mean(np.sum(np.abs(res) ** 2, axis=1) / q, int(noise_half_width))
        acc += np.abs(V) ** 2 / np.maximum(nv, 1e-300)
    return acc / int(n_draws)


def run_point(fs, T, noise, placement, seeds, before=False, colour="white") -> dict:
    """Identify ``seeds`` records of one point; the p-values and their KS test."""
    import rig
    from rig.identify import prepare
    from rig.io.input_recording import InputRecording
    saved = prepare.null_noise_ratio
    if before:
        prepare.null_noise_ratio = _old_null
    ps, ratios, fails = [], [], 0
    t0 = time.process_time()
    try:
        for s in range(seeds):
            y, tau, load = record(s, fs, T, noise, placement, colour)
            rec = InputRecording.from_arrays(y, fs, tau, load, name=f"s{s}")
            lof = rig.identify.identify([rec], allow_misfit=True,
                                        nthread=1).to_dict()["diagnostics"]["lack_of_fit"]
            if lof is None:
                fails += 1
                continue
            ps.append(float(lof["p_value"]))
            ratios.append(float(lof["statistic"] / lof["null_mean"]))
    finally:
        prepare.null_noise_ratio = saved
    ps_a = np.array(ps)
    return {"fs_hz": fs, "seconds": T, "noise_fraction": noise, "placement": placement,
            "noise": colour, "null": "before" if before else "after", "seeds": seeds,
            "no_statistic": fails,
            "mean_statistic_over_null": float(np.mean(ratios)),
            "mean_p": float(ps_a.mean()), "below_half": int(np.sum(ps_a < 0.5)),
            "below_0.05": int(np.sum(ps_a < 0.05)), "below_1e-3": int(np.sum(ps_a < 1e-3)),
            "min_p": float(ps_a.min()), "ks_p": float(stats.kstest(ps_a, "uniform").pvalue),
            "cpu_s": round(time.process_time() - t0, 1), "p_values": [round(p, 5) for p in ps]}


def example_coverage(n: int) -> dict:
    """How often the gallery's lab-CSV example's 95 % intervals cover, over ``n`` realisations.

    The example's design (docs/examples/plot_3_identify_lab_csv.py): its muscle, a 30 g/mm
    spring and the isometric clamp, 16 s at 1 kHz, 5 % noise, identify's own generator
    (rig.identify.synthetic_recording, seeds 2 s and 2 s + 1; s = 0 is the example's own).
    """
    import rig
    truth = rig.Muscle.from_paper_units(**MUSCLE_PAPER)
    names = ("ki", "kp", "B", "C", "beta")
    hits = {k: 0 for k in names}
    z = {k: [] for k in names}
    loads = (rig.Load.from_paper_units(ke=KE_G_PER_MM), rig.Load.isometric())
    for s in range(n):
        recs = [rig.identify.synthetic_recording(truth, ld, duration_s=16, seed=2 * s + i,
                                                 noise_fraction=0.05)
                for i, ld in enumerate(loads)]
        res = rig.identify.identify(recs, nthread=1)
        for k in names:
            est, t = res.parameters[k], getattr(truth, k)
            lo, hi = est.ci95
            hits[k] += int(lo <= t <= hi)
            z[k].append((est.value - t) / ((hi - lo) / (2 * 1.959964)))
    from rig.workflows.sweep.summary import clopper_pearson
    return {"realisations": n, "covered": hits,
            "covered_clopper_pearson": {k: [round(float(v), 4) for v in clopper_pearson(h, n)]
                                        for k, h in hits.items()},
            "standardised_error_sd": {k: round(float(np.std(v)), 3) for k, v in z.items()},
            "standardised_error_mean": {k: round(float(np.mean(v)), 3) for k, v in z.items()}}


def table(rows) -> dict:
    """The docs' table (docs/_ext/rig_docs.py renders ``columns``, ``rows``, ``caption``)."""
    out = []
    for r in rows:
        out.append([f"{r['placement']}, {r['noise']}" + (" (null before)" if r["null"] == "before"
                                                          else ""),
                    f"{r['fs_hz']:g}", f"{r['seconds']:g}", f"{r['noise_fraction']:.0%}",
                    r["seeds"], f"{r['mean_statistic_over_null']:.4f}", f"{r['mean_p']:.2f}",
                    r["below_half"], r["below_1e-3"], f"{r['ks_p']:.2g}"])
    return {"columns": ["stimuli, noise", "fs (Hz)", "record (s)", "noise", "records",
                        "mean T / null mean", "mean p", "p < 0.5", "p < 0.001", "KS p"],
            "rows": out,
            "caption": "The lack-of-fit test's p-values on records of the Eq. (8) closed form "
                       "(one 30 g/mm spring): uniform p gives mean p 0.5, half below 0.5 and "
                       "a KS p itself uniform."}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--before", action="store_true",
                    help="also the 1 kHz grid-counts points with the old null mean")
    ap.add_argument("--out", default=str(ROOT / "docs" / "data" / "identify_lof_independent.json"))
    ap.add_argument("--example-coverage", type=int, default=0, metavar="N",
                    help="only the gallery example's coverage over N realisations, added "
                         "to --out's JSON (example_coverage)")
    a = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if a.example_coverage:
        c0 = time.process_time()
        cov = example_coverage(a.example_coverage)
        cov["command"] = ("python scripts/bench_lof_independent.py --example-coverage "
                          f"{a.example_coverage}")
        cov["cpu_s"] = round(time.process_time() - c0, 1)
        path = Path(a.out)
        data = json.loads(path.read_text()) if path.exists() else {}
        data["example_coverage"] = cov
        path.write_text(json.dumps(data, indent=1) + "\n")
        print(json.dumps(cov))
        return 0
    points = [(fs, T, nz, "grid-counts", False, "white") for fs in (500.0, 1000.0, 2000.0)
              for T in (16.0, 64.0) for nz in (0.01, 0.05, 0.2)]
    points += [(1000.0, 64.0, nz, pl, False, "white") for pl in ("exact-times", "rounded-counts")
               for nz in (0.01, 0.05, 0.2)]
    points += [(1000.0, T, 0.05, "grid-counts", False, "ar1") for T in (16.0, 64.0)]
    if a.before:
        points += [(1000.0, T, nz, "grid-counts", True, "white") for T in (16.0, 64.0)
                   for nz in (0.01, 0.05, 0.2)]
        points += [(1000.0, T, 0.05, "grid-counts", True, "ar1") for T in (16.0, 64.0)]
    t0, c0 = time.time(), time.process_time()
    rows = []
    for fs, T, nz, pl, before, colour in points:
        r = run_point(fs, T, nz, pl, a.seeds, before, colour)
        rows.append(r)
        print(f"{pl:14s} {colour:5s} {r['null']:6s} {fs:6g} Hz {T:4g} s {nz:5.0%}: mean T/null "
              f"{r['mean_statistic_over_null']:.4f}, p<0.5 {r['below_half']}/{a.seeds}, "
              f"p<1e-3 {r['below_1e-3']}, KS p {r['ks_p']:.3g}", flush=True)
    pooled = [p for r in rows if r["placement"] != "rounded-counts" and r["null"] == "after"
              for p in r["p_values"]]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = ""
    out = {"source": {"command": "python scripts/bench_lof_independent.py "
                                 + " ".join(sys.argv[1:] if argv is None else argv),
                      "date": time.strftime("%Y-%m-%d"),
                      "machine": f"{platform.machine()} {platform.system()}, "
                                 f"{os.cpu_count()} cores (shared), one process",
                      "wall_s": round(time.time() - t0, 1),
                      "cpu_s": round(time.process_time() - c0, 1), "commit": commit},
           "design": {"muscle_paper_units": MUSCLE_PAPER, "ke_g_per_mm": KE_G_PER_MM,
                      "rate_hz": RATE_HZ, "pre_s": PRE_S,
                      "generator": "Eq. (8) impulse response summed over stimuli at k/fs "
                                   "(scripts/bench_lof_independent.py eq8_force)"},
           "pooled_after": {"n": len(pooled), "ks_p": float(stats.kstest(pooled, "uniform").pvalue),
                            "mean_p": float(np.mean(pooled)),
                            "below_1e-3": int(np.sum(np.array(pooled) < 1e-3))},
           "table": table(rows),
           "rows": rows}
    path = Path(a.out)
    if path.exists():                # the example's coverage is its own run (--example-coverage)
        kept = json.loads(path.read_text()).get("example_coverage")
        if kept is not None:
            out["example_coverage"] = kept
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"pooled (after, not rounded): n {len(pooled)}, KS p {out['pooled_after']['ks_p']:.3g}; "
          f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

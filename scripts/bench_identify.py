"""Monte Carlo of rig identify: bias, RMS error and 95 %-interval coverage, and speed.

Usage::

    python scripts/bench_identify.py [--trials-5 N] [--trials-other N] [--jobs J]
                                     [--out bench-results] [--quick]

Each trial simulates, with the exact fast path (rig.identify.synthetic_recording,
not MuJoCo), five springs (10, 30, 100, 300, 1000 g/mm) plus the isometric
load, 64 s each at 1 kHz, a 20/s Poisson train that starts before the record
and runs past its end, a 1.5 ms delay, a DC offset, one inverted transducer,
and white noise at 1 %, 5 % or 20 % of the standard deviation of the
noise-free force; then runs ``identify(method="both")``. For every muscle
parameter and method it reports the bias and RMS of the relative error and
the coverage of the 95 % interval, with its Clopper-Pearson 95 % interval;
the intervals are called honest where that interval contains 95 %. Also
pooled: the coverage of the per-recording rates and G0, and of the
local-polynomial gain and phase intervals per frequency bin (0.5-50 Hz).
Trials at 5 % noise are pooled over the muscles (>= 500 by default).

Writes ``OUT/identify.json`` and ``OUT/identify.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # one BLAS thread per worker
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rig import Load, Muscle
from rig.theory import closed_form as cf
from rig.model import units
from rig.identify import identify, synthetic_recording
from rig.theory.sampled import StimulusLayout, model_dft, muscle_state_space

#: Muscles beyond the presets, paper units (g/mm, g*s/mm, g, 1/s).
MUSCLES = {
    "stiff-fast": dict(ki=500, kp=200, B=9, C=1000, beta=40),
    "soft-slow": dict(ki=150, kp=40, B=3, C=200, beta=8),
    "crossing": dict(ki=300, kp=60, B=5, C=600, beta=25),      # alpha = beta near 60 g/mm
    "heavy": dict(ki=800, kp=120, B=10, C=1500, beta=15),
}
SPRINGS_G_PER_MM = (10, 30, 100, 300, 1000)
DURATION_S = 64.0
FS_HZ = 1000.0
DELAY_S = 0.0015
PARAMS = ("ki_g_per_mm", "kp_g_per_mm", "B_g_s_per_mm", "C_g", "beta_per_s", "k_g_per_mm")


def truth(m: Muscle) -> dict:
    p = m.to_paper_units()
    return {"ki_g_per_mm": p["ki"], "kp_g_per_mm": p["kp"], "B_g_s_per_mm": p["B"],
            "C_g": p["C"], "beta_per_s": p["beta"],
            "k_g_per_mm": units.stiffness_from_si(cf.k_effective(m))}


def loads():
    return [Load.from_paper_units(ke=k) for k in SPRINGS_G_PER_MM] + [Load.isometric()]


def trial(args):
    name, noise, seed = args
    m = Muscle.from_paper_units(**MUSCLES[name])
    recs = [synthetic_recording(m, ld, duration_s=DURATION_S, fs_hz=FS_HZ, seed=seed * 10 + i,
                                noise_fraction=noise, delay_s=DELAY_S, offset_N=0.01 * (i + 1),
                                sign=-1 if i == 2 else 1, name=f"{name}-{i}")
            for i, ld in enumerate(loads())]
    t0 = time.perf_counter()
    res = identify(recs, method="both", seed=seed, nthread=1)
    wall = time.perf_counter() - t0
    d = res.to_dict()
    tv = truth(m)
    out = {"muscle": name, "noise": noise, "seed": seed, "ok": res.ok, "wall_s": wall,
           "timing": res.timing_s, "methods": {}}
    for meth in ("freq", "time"):
        P = d["methods"][meth]["parameters"]
        out["methods"][meth] = {k: (P[k]["value"], P[k]["ci95"]) for k in PARAMS}
    pw = d["paper_way"]
    out["methods"]["paper_way"] = {
        "ki_g_per_mm": _pw(pw, "ki_g_per_mm"), "kp_g_per_mm": _pw(pw, "kp_g_per_mm"),
        "B_g_s_per_mm": _pw(pw, "B_g_s_per_mm"), "C_g": _pw(pw, "C_g"),
        "beta_per_s": (None, None),
        "k_g_per_mm": _pw(pw, "k_from_G0_beta_g_per_mm")}
    # per-recording rates and G0 (freq), and the spectrum's per-bin intervals
    rec_hits, rec_n = np.zeros(3), 0
    for a, r in zip(res.analyses, d["per_recording"]):
        ke = a.rec.load.ke
        al = cf.alpha(m, ke)
        t3 = (max(al, m.beta), min(al, m.beta), units.force_from_si(cf.G0(m, ke)))
        ests = r["rates_per_s"] + [r["G0_g_s_per_impulse"]]
        for j in range(3):
            ci = ests[j]["ci95"]
            rec_hits[j] += ci is not None and ci[0] <= t3[j] <= ci[1]
        rec_n += 1
    out["per_recording_hits"] = rec_hits.tolist()
    out["per_recording_n"] = rec_n
    g_hit = p_hit = nb = 0
    for a in res.analyses:
        sp = a.spectrum
        band = sp.band_mask(0.5, 50.0)
        lay = StimulusLayout(a.rec.n_samples, a.rec.interval_s, 1, np.array([0]))
        H = a.rec.interval_s * model_dft(muscle_state_space(m, a.rec.load), lay, DELAY_S,
                                         sp.bins[band]).forced * a.sign * a.sign
        g = np.abs(H)
        g_hit += int(np.sum((g >= sp.gain_ci_low[band]) & (g <= sp.gain_ci_high[band])))
        ph = np.abs(np.degrees(np.angle(sp.H[band] / H)))
        p_hit += int(np.sum(ph <= sp.phase_ci_deg[band]))
        nb += int(band.sum())
    out["bins"] = [g_hit, p_hit, nb]
    out["truth"] = tv
    return out


def _pw(pw, key):
    e = pw.get(key) if pw.get("available") else None
    if not isinstance(e, dict):
        return (None, None)
    return (e.get("value"), e.get("ci95"))


def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    lo = 0.0 if k == 0 else float(stats.beta.ppf(0.025, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(0.975, k + 1, n - k))
    return lo, hi


def summarise(rows: list[dict]) -> dict:
    out = {}
    for noise in sorted({r["noise"] for r in rows}):
        sub = [r for r in rows if r["noise"] == noise]
        blk = {"trials": len(sub), "ok": sum(r["ok"] for r in sub),
               "muscles": sorted({r["muscle"] for r in sub}), "methods": {}}
        for meth in ("freq", "time", "paper_way"):
            mb = {}
            for key in PARAMS:
                errs, hits, n_ci = [], 0, 0
                for r in sub:
                    v, ci = r["methods"][meth][key]
                    if v is None:
                        continue
                    tv = r["truth"][key]
                    errs.append(v / tv - 1.0)
                    if ci is not None:
                        n_ci += 1
                        hits += ci[0] <= tv <= ci[1]
                if not errs:
                    mb[key] = None
                    continue
                e = np.array(errs)
                cov = hits / n_ci if n_ci else None
                ci = clopper_pearson(hits, n_ci) if n_ci else None
                mb[key] = {"n": len(errs), "bias_pct": 100 * float(e.mean()),
                           "rms_pct": 100 * float(np.sqrt(np.mean(e ** 2))),
                           "coverage": cov, "coverage_ci95": ci, "n_intervals": n_ci,
                           "honest": None if ci is None else bool(ci[0] <= 0.95 <= ci[1])}
            blk["methods"][meth] = mb
        hits = np.sum([r["per_recording_hits"] for r in sub], axis=0)
        n = sum(r["per_recording_n"] for r in sub)
        blk["per_recording_coverage"] = {
            k: {"coverage": float(h / n), "coverage_ci95": clopper_pearson(int(h), n), "n": n}
            for k, h in zip(("rate_fast", "rate_slow", "G0"), hits)}
        b = np.sum([r["bins"] for r in sub], axis=0)
        blk["spectrum_bin_coverage"] = {"gain": float(b[0] / b[2]), "phase": float(b[1] / b[2]),
                                        "bins": int(b[2])}
        blk["wall_s_per_trial_both_methods"] = float(np.mean([r["wall_s"] for r in sub]))
        out[f"{noise:g}"] = blk
    return out


def speed() -> dict:
    """identify (default method) on five 64 s recordings, one process."""
    m = Muscle.from_paper_units(**MUSCLES["stiff-fast"])
    recs = [synthetic_recording(m, Load.from_paper_units(ke=k), duration_s=DURATION_S,
                                seed=900 + i, noise_fraction=0.05, delay_s=DELAY_S)
            for i, k in enumerate(SPRINGS_G_PER_MM)]
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        identify(recs)
        walls.append(time.perf_counter() - t0)
    return {"recordings": 5, "duration_s": DURATION_S, "wall_s_min": min(walls),
            "wall_s_all": walls, "cpu_count": os.cpu_count(),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def markdown(summary: dict, sp: dict) -> str:
    lines = ["# rig identify: Monte Carlo", "",
             f"Muscles: {', '.join(f'{k} {v}' for k, v in MUSCLES.items())} (paper units). "
             f"Loads: springs {SPRINGS_G_PER_MM} g/mm and isometric, {DURATION_S:g} s each at "
             f"{FS_HZ:g} Hz, 20/s Poisson train running through, delay {DELAY_S * 1e3:g} ms, "
             "DC offset, one inverted transducer. Relative errors in %; coverage of the 95 % "
             "interval with its Clopper-Pearson 95 % interval; honest = that interval "
             "contains 95 %.", ""]
    for noise, blk in summary.items():
        lines += [f"## noise {float(noise) * 100:g} % ({blk['trials']} trials, "
                  f"{blk['ok']} answered)", "",
                  "| method | parameter | bias % | RMS % | coverage | 95 % CI | honest |",
                  "|---|---|---|---|---|---|---|"]
        for meth, mb in blk["methods"].items():
            for key, e in mb.items():
                if e is None:
                    lines.append(f"| {meth} | {key} | -- | -- | -- | -- | -- |")
                    continue
                cov = "--" if e["coverage"] is None else f"{e['coverage']:.3f}"
                ci = "--" if e["coverage_ci95"] is None else \
                    f"[{e['coverage_ci95'][0]:.3f}, {e['coverage_ci95'][1]:.3f}]"
                hon = "--" if e["honest"] is None else ("yes" if e["honest"] else "no")
                lines.append(f"| {meth} | {key} | {e['bias_pct']:+.3f} | {e['rms_pct']:.3f} | "
                             f"{cov} | {ci} | {hon} |")
        pr = blk["per_recording_coverage"]
        lines += ["", "Per recording (freq): " + ", ".join(
            f"{k} {v['coverage']:.3f} [{v['coverage_ci95'][0]:.3f}, {v['coverage_ci95'][1]:.3f}]"
            for k, v in pr.items()) + f" (n = {pr['G0']['n']})."]
        sb = blk["spectrum_bin_coverage"]
        lines += [f"Spectrum intervals per bin, 0.5-50 Hz: gain {sb['gain']:.4f}, phase "
                  f"{sb['phase']:.4f} ({sb['bins']} bins; neighbouring bins are correlated).",
                  f"Wall time per trial (six recordings, both methods, one process): "
                  f"{blk['wall_s_per_trial_both_methods']:.2f} s.", ""]
    lines += ["## Speed", "",
              f"identify (default method, freq) on five {DURATION_S:g} s recordings: "
              f"{sp['wall_s_min']:.2f} s (best of 3, one process, "
              f"{sp['cpu_count']} cores on the machine).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials-5", type=int, default=128, help="trials per muscle at 5 %% noise")
    ap.add_argument("--trials-other", type=int, default=16,
                    help="trials per muscle at 1 %% and 20 %% noise")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="bench-results")
    ap.add_argument("--quick", action="store_true", help="4 and 2 trials per muscle")
    a = ap.parse_args(argv)
    if a.quick:
        a.trials_5, a.trials_other = 4, 2
    tasks = []
    for name in MUSCLES:
        for noise, n in ((0.01, a.trials_other), (0.05, a.trials_5), (0.20, a.trials_other)):
            tasks += [(name, noise, 1000 * int(noise * 100) + s) for s in range(n)]
    t0 = time.perf_counter()
    rows = []
    with Pool(a.jobs) as pool:
        for k, r in enumerate(pool.imap_unordered(trial, tasks, chunksize=1), 1):
            rows.append(r)
            if k % 10 == 0 or k == len(tasks):
                print(f"{k}/{len(tasks)} trials, {time.perf_counter() - t0:.0f} s", flush=True)
    rows.sort(key=lambda r: (r["noise"], r["muscle"], r["seed"]))
    summary = summarise(rows)
    sp = speed()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"summary": summary, "speed": sp, "muscles": MUSCLES,
           "springs_g_per_mm": SPRINGS_G_PER_MM, "duration_s": DURATION_S, "fs_hz": FS_HZ,
           "delay_s": DELAY_S, "wall_s_total": time.perf_counter() - t0,
           "trials": [{k: r[k] for k in ("muscle", "noise", "seed", "ok", "wall_s", "methods")}
                      for r in rows]}
    (out / "identify.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    md = markdown(summary, sp)
    (out / "identify.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

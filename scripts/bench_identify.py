"""Monte Carlo of rig identify: the sweep study, and the checks of issue 13.

Usage::

    python scripts/bench_identify.py [--seeds N] [--quick] [--out bench-identify]
                                     [--workers N | --scheduler tcp://HOST:8786] [--resume]
    python scripts/bench_identify.py --checks [--trials N] [--jobs 2] [--out DIR]

``--checks`` (issue 13) runs in this process's pool and writes
``DIR/identify_coverage.json`` and ``DIR/identify_lack_of_fit.json`` (each
with its command, date and machine, and a ``table`` the docs render): the
coverage of the 95 % intervals of ki, kp, B, C, beta and k on rig recordings
(the lti engine, so with the rig's discretisation error) with independent
white noise, with a baseline ramp, with coloured noise, with one noise
stream and one train for all loads, beside the exact model's recordings
(white noise) and lab CSVs at 500 Hz whose stimuli fall between samples
(exact times, and the same rounded onto samples); and how often the
lack-of-fit test rejects good data (white and coloured noise). See
:func:`checks` for the design.

Without ``--checks``: a thin wrapper over ``rig sweep studies/identify-montecarlo.toml``.

The study (four muscles that are not presets x noise 1, 5, 20 % x seeds; each
cell six 64 s rig recordings, five springs and the isometric load, then
``rig identify``, its frequency method) is ``studies/identify-montecarlo.toml``; this
script only changes its ``seeds`` (``--quick``: 1) and runs it. The bias, RMS
error and the coverage of every interval with its Clopper-Pearson interval are
in ``OUT/summary.md``; every trial is a row of ``OUT/results.parquet``. The
pool of processes this script used to run is now Dask's (``rig sweep``), so
the same study runs on a cluster with ``--scheduler``, and a run that was
stopped finishes with ``--resume``.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "identify-montecarlo.toml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None,
                    help="Monte Carlo repeats of every muscle and noise (default: the study's)")
    ap.add_argument("--quick", action="store_true", help="one seed (12 cells)")
    ap.add_argument("--out", default="bench-identify")
    ap.add_argument("--workers", default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--checks", action="store_true",
                    help="issue 13's coverage and lack-of-fit benchmark (see the module doc)")
    ap.add_argument("--trials", type=int, default=40,
                    help="--checks: trials per coverage row (default 40)")
    ap.add_argument("--jobs", type=int, default=2, help="--checks: worker processes")
    a = ap.parse_args(argv)
    if a.checks:
        sys.path.insert(0, str(ROOT))
        return checks(a.trials, a.jobs, Path(a.out), argv)
    seeds = 1 if a.quick else a.seeds
    text = STUDY.read_text()
    if seeds is not None:
        text, n = re.subn(r"(?m)^seeds = \d+$", f"seeds = {seeds}", text)
        assert n == 1, "the study has one 'seeds = N' line"
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    spec = out.parent / f".{out.name}.spec.toml"      # beside DIR: resume reads the same file
    spec.write_text(text)
    sys.path.insert(0, str(ROOT))
    from rig.cli import main as rig
    args = ["sweep", str(spec), "--out", str(out)]
    args += ["--workers", a.workers] if a.workers else []
    args += ["--scheduler", a.scheduler] if a.scheduler else []
    args += ["--resume"] if a.resume else []
    return rig(args)


# --------------------------------------------------------------------------- --checks

#: The issue's drift muscle (paper units, g/mm, g*s/mm, g, 1/s) and its loads (g/mm).
CHECK_MUSCLE = {"ki": 260.0, "kp": 60.0, "B": 3.0, "C": 450.0, "beta": 12.0}
CHECK_KES = (30.0, 150.0, math.inf)
#: Record length, s, noise (fraction of the force's standard deviation).
CHECK_SECONDS = 32.0
CHECK_NOISE = 0.05
#: AR(1) coefficient of the coloured noise at 1 kHz: its spectrum falls 22 dB from DC
#: to 100 Hz (1 - 2a cos w + a**2 at w = 2 pi 0.1).
AR_COEF = 0.95
#: Ramp of the drift rows, force standard deviations over the record (the issue's 1 sd:
#: 32 of 72 intervals covered before).
DRIFT_SD = 1.0
#: The lack-of-fit rows: single recordings this long, this many each.
LOF_SECONDS = 8.0
PARAMS = ("ki", "kp", "B", "C", "beta", "k")


def _noise(rng, n, colour):
    """Unit-variance noise: white, or AR(1) with coefficient AR_COEF."""
    w = rng.standard_normal(n)
    if colour == "white":
        return w
    import scipy.signal
    x = scipy.signal.lfilter([1.0], [1.0, -AR_COEF], w)
    return x / x.std()


def _rig_set(seed, *, colour="white", drift=0.0, shared=False):
    """Three rig recordings (lti engine) of CHECK_MUSCLE, noise added here."""
    from dataclasses import replace

    import numpy as np

    from rig import Load, Muscle
    from rig.engines import simulate
    from rig.identify import as_input
    from rig.workflows.experiments import noise_seed_sequence, response_condition
    m = Muscle.from_paper_units(**CHECK_MUSCLE)
    loads = [Load.isometric() if math.isinf(k) else Load.from_paper_units(ke=k)
             for k in CHECK_KES]
    # one train for all loads in the shared-noise row (so the regressors line up), else
    # one each; the noise seeded per load as rig response seeds it, or one stream
    conds = [response_condition(m, ld, duration_s=CHECK_SECONDS,
                                seed=seed if shared else 3 * seed + i, name=f"r{i}")
             for i, ld in enumerate(loads)]
    out = []
    for i, rec in enumerate(simulate(conds, engine="lti", nthread=1)):
        r = as_input(rec)
        ss = np.random.SeedSequence([seed, 99]) if shared else \
            noise_seed_sequence(3 * seed + i, rec.load)
        rng = np.random.default_rng(ss)
        y = r.force_N + CHECK_NOISE * np.std(r.force_N) * _noise(rng, r.n_samples, colour)
        if drift:
            y = y + drift * np.std(y) * np.arange(y.size) / (y.size - 1)
        out.append(replace(r, force_N=y))
    return m, out


def _exact_set(seed):
    from rig import Load, Muscle
    from rig.identify import synthetic_recording
    m = Muscle.from_paper_units(**CHECK_MUSCLE)
    loads = [Load.isometric() if math.isinf(k) else Load.from_paper_units(ke=k)
             for k in CHECK_KES]
    return m, [synthetic_recording(m, ld, duration_s=CHECK_SECONDS, seed=3 * seed + i,
                                   noise_fraction=CHECK_NOISE, delay_s=0.0015, offset_N=0.01,
                                   name=f"x{i}") for i, ld in enumerate(loads)]


def _offclock_set(seed, folder, exact):
    """Lab CSVs at 500 Hz from the exact model with stimuli between samples (times on a
    1/64-sample grid), read by rig.identify.load_inputs: exact times or rounded counts."""
    import numpy as np

    from rig import Load, Muscle
    from rig.identify import load_inputs
    from rig.theory.sampled import StimulusLayout, muscle_state_space, simulate
    m = Muscle.from_paper_units(**CHECK_MUSCLE)
    dt, sub, pre = 2e-3, 64, 5.0
    n, n_pre = int(CHECK_SECONDS / dt), int(pre / dt)
    rows = []
    for i, ke in enumerate(CHECK_KES):
        ld = Load.isometric() if math.isinf(ke) else Load.from_paper_units(ke=ke)
        rng = np.random.default_rng([seed, i, 500])
        t = np.cumsum(rng.exponential(1 / 20.0, int(30 * (pre + CHECK_SECONDS))))
        t = t[t < pre + CHECK_SECONDS]
        pos = np.floor(t / (dt / sub)).astype(np.int64)
        y = simulate(muscle_state_space(m, ld), StimulusLayout(n_pre + n, dt, sub, pos))[n_pre:]
        y = y + CHECK_NOISE * np.std(y) * rng.standard_normal(n)
        inside = pos[pos >= n_pre * sub] - n_pre * sub
        times = inside * (dt / sub)
        lines = ["time_s,force_N," + ("stimulus_time_s" if exact else "stimulus")]
        if exact:
            cells = [f"{v:.9f}" for v in times] + [""] * max(0, n - times.size)
        else:
            counts = np.bincount(np.round(times / dt).astype(int), minlength=n)[:n]
            cells = [str(c) for c in counts]
        lines += [f"{k * dt:.6f},{y[k]:.12g},{cells[k]}" for k in range(n)]
        name = folder / f"s{seed}_{'exact' if exact else 'round'}_{i}.csv"
        name.write_text("\n".join(lines) + "\n")
        rows.append(f'[[recording]]\nfile = "{name.name}"\nke = "{"inf" if math.isinf(ke) else ke}"\n')
    manifest = folder / f"s{seed}_{'exact' if exact else 'round'}.toml"
    manifest.write_text("\n".join(rows))
    return m, load_inputs([manifest])


def _scores(res, muscle, method):
    """Per parameter: covered (bool) and the standardised error (log scale), or None."""
    from rig.theory import closed_form as cf
    truth = {**muscle.to_si(), "k": cf.k_effective(muscle)}
    out = {}
    for n in PARAMS:
        e = res.methods[method].parameters[n]
        if e.value is None or e.ci95 is None:
            out[n] = None
            continue
        lo, hi = e.ci95
        se = (math.log(hi) - math.log(lo)) / (2 * 1.96)
        out[n] = (lo <= truth[n] <= hi, (math.log(e.value) - math.log(truth[n])) / se)
    return out


def _rejections(res, method):
    """(tests, rejections) of the lack-of-fit test in one result (each recording and joint)."""
    from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA
    d = res.methods[method].diagnostics
    ps = [r["lack_of_fit"]["p_value"] for r in d["per_recording"] if r.get("lack_of_fit")]
    if d.get("joint") and d.get("lack_of_fit"):
        ps.append(d["lack_of_fit"]["p_value"])
    return len(ps), sum(p < LACK_OF_FIT_ALPHA for p in ps)


def _trial(job):
    """One trial of one row: (row, seed, scores per method, lof tests, rejections, ok)."""
    import tempfile
    from pathlib import Path as P

    from rig.identify import identify
    row, seed = job
    methods = ("freq", "time") if row == "drift" else ("freq",)
    if row in ("offclock-exact", "offclock-round"):
        with tempfile.TemporaryDirectory() as d:
            m, recs = _offclock_set(seed, P(d), row == "offclock-exact")
    elif row == "exact":
        m, recs = _exact_set(seed)
    elif row.startswith("lof-"):
        from rig import Load, Muscle
        from rig.identify import synthetic_recording
        from dataclasses import replace
        import numpy as np
        m = Muscle.from_paper_units(**CHECK_MUSCLE)
        r = synthetic_recording(m, Load.from_paper_units(ke=CHECK_KES[seed % 2]),
                                duration_s=LOF_SECONDS, seed=10_000 + seed)
        rng = np.random.default_rng([seed, 7])
        colour = row.split("-")[1]
        y = r.force_N + CHECK_NOISE * np.std(r.force_N) * _noise(rng, r.n_samples, colour)
        recs = [replace(r, force_N=y)]
    else:
        m, recs = _rig_set(seed, colour="coloured" if row == "coloured" else "white",
                           drift=DRIFT_SD if row == "drift" else 0.0, shared=row == "shared")
    res = identify(recs, method="both" if len(methods) == 2 else "freq", nthread=1)
    tests, rej = _rejections(res, "freq")
    scores = {} if row.startswith("lof-") else {me: _scores(res, m, me) for me in methods}
    return row, seed, scores, tests, rej, bool(res.ok)


ROWS = [("exact", "exact model, white noise (lab-like: delay, offset, train runs on)"),
        ("rig", "rig recordings, independent white noise"),
        ("drift", f"rig, baseline ramp of {DRIFT_SD:g} sd"),
        ("coloured", f"rig, coloured noise (AR(1), a = {AR_COEF:g})"),
        ("shared", "rig, one train and one noise stream for all loads"),
        ("offclock-exact", "lab CSV at 500 Hz, stimuli between samples, exact times"),
        ("offclock-round", "the same, stimuli rounded onto samples")]


def _binomial_range(n, p=0.95):
    """The central 95 % of Binomial(n, p), as "lo-hi"."""
    from scipy import stats
    return f"{int(stats.binom.ppf(0.025, n, p))}-{int(stats.binom.ppf(0.975, n, p))}"


def _clopper_pearson(k, n):
    from scipy import stats
    lo = stats.beta.ppf(0.025, k, n - k + 1) if k > 0 else 0.0
    hi = stats.beta.ppf(0.975, k + 1, n - k) if k < n else 1.0
    return lo, hi


def checks(trials: int, jobs: int, out: Path, argv) -> int:
    """Issue 13's benchmark (module doc): coverage rows and the lack-of-fit rejections.

    Each coverage row is ``trials`` trials of three 32 s recordings at 5 % noise of the
    issue's drift muscle (ki 260, kp 60 g/mm, B 3 g*s/mm, C 450 g, beta 12 1/s) under ke
    30, 150 g/mm and the clamp; the drift row runs both methods. A trial without an
    answer counts in "no answer" and not in coverage. The lack-of-fit rows are
    ``5 * trials`` single 8 s recordings of the exact model (ke 30 or 150 g/mm) with white
    or coloured noise; every good-data trial of the coverage rows adds its tests (each
    recording's Eq. 8 fit and the joint model).
    """
    import datetime
    import json
    import os
    import platform
    import subprocess
    import time
    from concurrent.futures import ProcessPoolExecutor

    import numpy as np
    t0 = time.perf_counter()
    jobs_list = [(row, s) for row, _ in ROWS for s in range(trials)]
    jobs_list += [(f"lof-{c}", s) for c in ("white", "coloured") for s in range(5 * trials)]
    results = []
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        for i, r in enumerate(ex.map(_trial, jobs_list, chunksize=2)):
            results.append(r)
            if (i + 1) % 25 == 0:
                print(f"{i + 1}/{len(jobs_list)} trials, {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    rows, detail = [], {}
    for key, label in ROWS:
        mine = [r for r in results if r[0] == key]
        for method in (("freq", "time") if key == "drift" else ("freq",)):
            cells, spread = [], {}
            answered = [r for r in mine if r[2][method]["ki"] is not None]
            for n in PARAMS:
                got = [r[2][method][n] for r in answered if r[2][method][n] is not None]
                k = sum(c for c, _ in got)
                lo, hi = _clopper_pearson(k, len(got)) if got else (None, None)
                cells.append(f"{k}/{len(got)}" if got else "–")
                spread[n] = {"covered": k, "n": len(got), "cp95": [lo, hi],
                             "z_sd": float(np.std([z for _, z in got])) if got else None,
                             "z_mean": float(np.mean([z for _, z in got])) if got else None}
            name = label + (f" ({method})" if key == "drift" else "")
            rows.append([name, len(mine)] + cells + [f"{len(mine) - len(answered)}"])
            detail[f"{key}-{method}"] = spread
    good = [r for r in results if r[0] in ("exact", "rig", "drift", "coloured", "shared",
                                           "offclock-exact")
            or r[0].startswith("lof-")]
    lof_rows = []
    for key, label in (("lof-white", f"one {LOF_SECONDS:g} s recording, white noise"),
                       ("lof-coloured", f"one {LOF_SECONDS:g} s recording, coloured noise"),
                       ("coverage", "the good-data trials above (each recording and the joint "
                                    "model)")):
        sel = [r for r in good if (r[0] == key if key.startswith("lof") else
                                   not r[0].startswith("lof"))]
        n, k = sum(r[3] for r in sel), sum(r[4] for r in sel)
        lo, hi = _clopper_pearson(k, n)
        lof_rows.append([label, len(sel), n, k, f"{100 * k / max(n, 1):.2g} %",
                         f"{100 * lo:.2g}-{100 * hi:.2g} %"])
    total_n = sum(r[3] for r in good)
    total_k = sum(r[4] for r in good)
    lo, hi = _clopper_pearson(total_k, total_n)
    lof_rows.append(["all", len(good), total_n, total_k, f"{100 * total_k / total_n:.2g} %",
                     f"{100 * lo:.2g}-{100 * hi:.2g} %"])
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = None
    source = {"command": "python scripts/bench_identify.py " + " ".join(argv or sys.argv[1:]),
              "date": datetime.date.today().isoformat(),
              "machine": f"{platform.machine()} {platform.system()}, {os.cpu_count()} cores "
                         f"(shared with other work), {jobs} worker processes; wall {wall:.0f} s",
              "commit": commit}
    design = {"muscle_paper_units": CHECK_MUSCLE, "ke_g_per_mm": [None if math.isinf(k) else k
                                                                  for k in CHECK_KES],
              "seconds": CHECK_SECONDS, "noise_fraction": CHECK_NOISE, "ar_coef": AR_COEF,
              "drift_sd": DRIFT_SD, "lof_seconds": LOF_SECONDS, "trials": trials}
    out.mkdir(parents=True, exist_ok=True)
    cov = {"source": source, "design": design, "detail": detail, "table": {
        "columns": ["recordings", "trials", "ki", "kp", "B", "C", "β", "k", "no answer"],
        "rows": rows,
        "caption": "Trials whose 95 % interval holds the truth, of those with an answer "
                   f"({trials} trials a row; three {CHECK_SECONDS:g} s recordings at "
                   f"{100 * CHECK_NOISE:g} % noise, ki 260, kp 60 g/mm, B 3 g·s/mm, C 450 g, "
                   "β 12 s⁻¹ under ke 30, 150 g/mm and the clamp). Intervals that cover 95 % "
                   f"hold in {_binomial_range(trials)} of {trials} trials (the central 95 % "
                   "of the binomial)."}}
    frr = {"source": source, "design": design, "table": {
        "columns": ["good data", "trials", "tests", "rejected at p < 0.001", "rate",
                    "Clopper-Pearson 95 %"],
        "rows": lof_rows,
        "caption": "The lack-of-fit test on data the model fits: every rejection is a false "
                   "one (target: at most 0.5 %)."}}
    (out / "identify_coverage.json").write_text(json.dumps(cov, indent=1) + "\n")
    (out / "identify_lack_of_fit.json").write_text(json.dumps(frr, indent=1) + "\n")
    for r in rows:
        print(" | ".join(str(c) for c in r))
    for r in lof_rows:
        print(" | ".join(str(c) for c in r))
    print(f"wrote {out / 'identify_coverage.json'} and {out / 'identify_lack_of_fit.json'} "
          f"({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

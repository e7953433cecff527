"""Sphinx extension of the rig's docs: measured tables, API drift, plain-text bars.

1. The measured tables, rendered from ``docs/data/*.json``. A page writes (MyST)::

    ```{rig-table} engines
    ```

and gets the table built from ``docs/data/engines.json`` (by a renderer below
that knows the benchmark's keys, or, for a file with a ``table`` key of
``columns`` and ``rows``, as it stands), followed by a line
naming the file, the command that produced it, the date, the commit and the
machine (every data file carries a ``source`` block with those keys). The
JSON files keep the keys of the benchmark or command that writes them
(``scripts/bench_*.py``, ``rig verify --json``, ``scripts/engine-matrix.sh``),
so refreshing a table is: rerun the command, copy its JSON here, add the
``source`` block. CI never reruns a benchmark; it only renders these files.

2. A check that ``docs/api.md`` lists every name of ``rig.__all__`` (and
   nothing else), so the reference cannot drift from the public API without
   failing the ``-W`` build.

3. autosummary's one-line summaries stop at the first ". "; "Fig. 1" and
   "Eq. (7)" are the paper's abbreviations, not sentence ends.

4. ``{rig-layers}``: the package's layers and modules, each with the first
   line of its docstring (read with ``ast``, nothing imported), so the module
   map in the API reference follows the tree.

5. Docstrings write absolute values and norms as plain text (``|x|``,
   ``|Im p|``), which reStructuredText would read as substitutions; outside
   literals, roles and doctest lines such bars are escaped before numpydoc
   and autodoc see them, so the docstrings stay readable in ``help()``.

6. With ``nitpicky`` (docs/conf.py) every Python reference must resolve. The
   reference documents the public API only, so a docstring's ``:func:`` to an
   internal function that exists (``rig.analysis.fitting.fit_second_order``)
   has no page to link: it renders as code. One whose target exists nowhere
   (a module since removed, a misspelt name) still fails the build.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent
DATA = DOCS / "data"
SOURCE_KEYS = ("command", "date", "machine")

logger = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- formatting

def _minus(s: str) -> str:
    return s.replace("-", "−") if s.startswith("-") else s


_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def g(x, sig: int = 3) -> str:
    """A number to ``sig`` significant digits (no trailing zeros; 2e-05 as 2·10⁻⁵)."""
    s = f"{x:.{sig}g}"
    if 0 < abs(x) < 1e-3 and "e" not in s:      # 0.0005 -> 5e-04 -> 5·10⁻⁴
        s = f"{x:.{sig - 1}e}"
    if "e" in s:
        m, e = s.split("e")
        m = m.rstrip("0").rstrip(".") if "." in m else m
        p = "10" + str(int(e)).translate(_SUP)
        s = p if m == "1" else f"{m}·{p}"
    return _minus(s)


def fixed(x, nd: int) -> str:
    return _minus(f"{x:.{nd}f}")


def signed(x, nd: int) -> str:
    return _minus(f"{x:+.{nd}f}")


def sci(x, nd: int = 1) -> str:
    return f"{x:.{nd}e}"


def pct(x, nd: int = 3) -> str:
    """A fraction as a percent with ``nd`` decimals."""
    return f"{fixed(100 * x, nd)} %"


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    esc = [[c.replace("|", "\\|") for c in r] for r in rows]
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
            *("| " + " | ".join(r) + " |" for r in esc)]


# ----------------------------------------------------------------------------- renderers

def render_verify(d: dict) -> list[str]:
    rows = [[c.get("load", c["name"]), pct(c["max_rel_error_twitch"]),
             pct(c["max_gain_rel_error"]), f"{fixed(c['max_phase_error_deg'], 3)}°"]
            for c in d["cases"]]
    t, s = d["tolerances"], d.get("settings", {})
    n_f = " to ".join(str(n) for n in sorted({c["n_frequencies_compared"] for c in d["cases"]}))
    lo, hi = t["band_hz"]
    lines = table(["case", "twitch error (% of peak)", "gain error", "phase error"], rows)
    lines += ["", f"Settings: dt = {g(s['dt_s'])} s, {g(s['duration_s'])} s Poisson train at "
                  f"{g(s['rate_hz'])}/s. Tolerances: twitch ≤ "
                  f"{g(100 * t['twitch_rel_error'])} % of peak; gain ≤ "
                  f"{g(100 * t['gain_rel_error'])} % and phase ≤ {g(t['phase_error_deg'])}° "
                  f"from {g(lo)} to {g(hi)} Hz wherever coherence > {g(t['min_coherence'])} "
                  f"({n_f} frequencies per case). "
                  f"Verdict: {'passed' if d['passed'] else 'FAILED'}."]
    lever = d.get("lever_cases") or []
    if lever:
        lines += ["", *table(["lever case (length imposed)", "program", "force error (% of peak)",
                              "tracking error (m)"],
                             [[c["name"], c["program"], pct(c["max_rel_error_force"]),
                               sci(c["max_tracking_error_m"])] for c in lever]),
                  "", "The lever's force against rig.theory.lever's closed form (Eq. 1 with x "
                      "given, Hx and Hu); tolerance "
                      f"{g(100 * t.get('lever_force_rel_error', float('nan')))} % of peak."]
    return lines


def render_engines(d: dict) -> list[str]:
    works = list(dict.fromkeys(r["work"] for r in d["rows"]))

    def cell(r):
        if r is None:
            return "–"
        x = r["speed_vs_mujoco_1thread"]
        ratio = "" if r["engine"] == "mujoco" and r["threads"] == 1 else f" ({g(x)}×)"
        return f"{g(r['wall_s'])} s{ratio}"

    rows = []
    for w in works:
        rs = [r for r in d["rows"] if r["work"] == w]
        pick = {(r["engine"], r["threads"]): r for r in rs}
        n, sec = rs[0]["conditions"], rs[0]["seconds_per_condition"]
        label = f"one {g(sec)} s train" if "train" in w else f"{n} × {g(sec)} s"
        diffs = [f"{e} {sci(pick[(e, th)]['worst_rel_diff_g'], 0)}"
                 for e, th in (("lti", 1), ("mjx", None))
                 if pick.get((e, th), {}).get("worst_rel_diff_g") is not None]
        rows.append([label, cell(pick.get(("mujoco", 1))), cell(pick.get(("mujoco", 2))),
                     cell(pick.get(("lti", 1))), cell(pick.get(("mjx", None))),
                     ", ".join(diffs)])
    s, goal = d["settings"], d["goal_lti_over_mujoco_train"]
    lines = table(["work", "mujoco 1 thread", "mujoco 2 threads", "lti",
                   "mjx (after compiling)", "worst difference / peak"], rows)
    lines += ["", f"Poisson trains at {g(s['rate_hz'])}/s, dt {g(s['dt_s'])} s, block means "
                  f"of {s['average_steps']} steps; × is against MuJoCo's C rollout on 1 thread "
                  f"in the same run. Goal lti ≥ {g(goal['goal'])}× on one train: "
                  f"{g(goal['measured'])}× ({'met' if goal['met'] else 'NOT met'})."]
    most = max((r for r in d["rows"] if r["engine"] == "mjx"), key=lambda r: r["conditions"],
               default=None)
    c2 = next((r for r in d["rows"] if most and r["work"] == most["work"]
               and r["engine"] == "mujoco" and r["threads"] == 2), None)
    if most and c2:
        lines[-1] += (f" mjx on {most['conditions']} conditions: {g(most['speed_vs_mujoco_1thread'])}× "
                      f"the 1-thread rollout, {g(c2['wall_s'] / most['wall_s'])}× the 2-thread "
                      f"one ({g(most['wall_s'])} s against {g(c2['wall_s'])} s).")
    return lines


def render_commands(d: dict) -> list[str]:
    r = d["reproduce"]
    ok = {True: "all checks passed", False: "FAILED"}
    lo, hi = r["auto_dt_range_s"]
    q = d["regress_quick"]
    rows = [[f"`rig reproduce` ({r['protocol']} protocol), fixed dt {g(r['fixed_dt_s'])} s",
             f"{g(r['fixed_wall_s'])} s", ok[r["fixed_all_passed"]]],
            [f"`rig reproduce --dt auto` (steps {g(lo)} to {g(hi)} s per condition, within "
             f"{r['auto_max_error']})", f"{g(r['auto_wall_s'])} s ({g(r['speedup'])}× faster)",
             ok[r["auto_all_passed"]]],
            ["`rig regress --quick`", f"{g(q['wall_s'])} s",
             "passed" if q["exit"] == 0 else "FAILED"]]
    if "regress_full" in d:
        f = d["regress_full"]
        rows.append([f"`rig regress` (full matrix, {f['cells']} cells)", f"{g(f['wall_s'])} s",
                     "passed" if f["exit"] == 0 else "FAILED"])
    return table(["command", "wall time", "result"], rows)


def render_sim(d: dict) -> list[str]:
    def k(x):  # steps/s in thousands
        return f"{g(x / 1e3)} k"

    def vs(threads):
        return (f"{fixed(d[f'driver_over_raw_{threads}thread'], 2)}× "
                f"({k(d[f'driver_{threads}thread_steps_per_s'])} vs "
                f"{k(d[f'raw_rollout_{threads}thread_steps_per_s'])} steps/s")

    rows = [["rig driver vs one raw `mujoco.rollout` call, same models and controls, 1 thread",
             vs(1) + ")"],
            ["same, 2 threads", vs(2) + "; raw rollout gained "
             f"{fixed(d['raw_2thread_over_1thread'], 2)}× from its second thread in this run)"],
            ["driver (1 thread) vs a plain Python `mj_step` loop",
             f"{g(d['driver_1thread_over_python_loop'])}× "
             f"({k(d['python_loop_steps_per_s'])} steps/s for the loop)"],
            ["`rig verify` at its defaults (" + (
                f"{d['verify_simulations']} simulations, {g(d['verify_steps'] / 1e6)} M steps, "
                if "verify_steps" in d else f"{d['verify_cases']} cases, ")
             + "analysis included)", f"{g(d['verify_wall_s'])} s"]]
    lines = table(["measure (same run)", "result"], rows)
    lines += ["", f"{d['conditions']} conditions of {g(d['simulated_s_per_condition'])} s."]
    return lines


def render_render(d: dict) -> list[str]:
    w, h = d["size_px"]
    rows = [[f"one {w}×{h} frame (scene, trace, text; {d['backend']})",
             f"{g(d['ms_per_frame'])} ms"],
            [f"a {g(d['twitch_duration_s'])} s twitch at ×{d['slowmo']} slow motion, "
             f"{d['fps']} fps ({d['frames']} frames), one process", f"{g(d['wall_s_serial'])} s"],
            ["the same in 2 processes", f"{g(d['parallel_speedup'])}× the speed of one process"]]
    ab = d.get("split_ab")
    if ab:
        lo, hi = ab["round_to_round_spread_s"]
        rows.append([f"the `rig/render/` package vs the old single module, interleaved A/B in "
                     f"one process, {ab['frames']} frames (CPU time)",
                     f"{g(ab['old_module_cpu_s'])} s vs {g(ab['package_cpu_s'])} s "
                     f"({g(ab['ratio'], 4)}×, inside the round-to-round spread "
                     f"{g(lo)}–{g(hi)} s)"])
    return table(["measure", "result"], rows)


def render_regress(d: dict) -> list[str]:
    base = json.loads((ROOT / d["baseline"]).read_text())
    integs = list(dict.fromkeys(c["integrator"] for c in base["cells"]))
    run = [c for c in base["cells"] if not c["skipped"]]
    skipped = [c for c in base["cells"] if c["skipped"]]

    def group(case):
        return "plantaris" if case.startswith("plantaris") else case

    groups = list(dict.fromkeys(group(o["case"]) for o in base["orders"]))
    rows = []
    for i in integs:
        worst = max(c["max_rel_error_discrete"] for c in run if c["integrator"] == i)
        cols = [i, sci(worst)]
        for gr in groups:
            v = [o["observed_order"] for o in base["orders"] if o["integrator"] == i
                 and group(o["case"]) == gr and o["observed_order"] is not None]
            lo, hi = min(v), max(v)
            same = len(v) == 1 or round(lo, 3) == round(hi, 3)
            cols.append(fixed(lo, 3) if same else f"{fixed(lo, 3)}–{fixed(hi, 3)}")
        rows.append(cols)
    head = ["integrator", "worst engine vs map", *(f"observed order: {gr}" for gr in groups)]
    lines = table(head, rows)
    verdict = "all passed" if base["passed"] else "SOME FAILED"
    lines += ["", f"MuJoCo {base['mujoco_version']}, engine {base['engine']}: {len(run)} cells "
                  f"ran, {len(skipped)} skipped, {verdict} (`{d['baseline']}`)."]
    return lines


def render_engine_matrix(d: dict) -> list[str]:
    integs = list(dict.fromkeys(r["integrator"] for r in d["rows"]))
    rows = []
    for v in d["versions"]:
        rs = {r["integrator"]: r for r in d["rows"] if r["mujoco_version"] == v}
        same = all(rs[i]["bit_identical_to_newest"] for i in integs if i in rs)
        diff = max((rs[i]["max_rel_diff_vs_newest"] or 0.0) for i in integs if i in rs)
        worst = [sci(rs[i]["worst_error"]) if rs.get(i, {}).get("worst_error") is not None
                 else "n/a" for i in integs]
        rows.append([v, *worst, "bit-identical" if same else sci(diff)])
    cells = ", ".join(str(c) for c in sorted({r["cells"] for r in d["rows"]}))
    failed = sum(r["failed_cells"] for r in d["rows"])
    lines = table(["MuJoCo", *integs, f"force traces vs {d['newest']}"], rows)
    lines += ["", f"Figure: {d['figure']}, over the quick matrix ({cells} cells per integrator, "
                  f"{failed} failed). Traces: transducer force of {len(d['twitches'])} twitches "
                  f"({', '.join(d['twitches'])}; {g(d['twitch_s'])} s each) for every "
                  "integrator."]
    return lines


IDENT_PARAMS = (("ki_g_per_mm", "ki"), ("kp_g_per_mm", "kp"), ("B_g_s_per_mm", "B"),
                ("C_g", "C"), ("beta_per_s", "β"), ("k_g_per_mm", "k"))


def render_identify(d: dict) -> list[str]:
    blk = d["summary"]["0.05"]
    m = blk["methods"]

    def br(e):
        return f"{signed(e['bias_pct'], 3)} / {fixed(e['rms_pct'], 3)}"

    def cov(e):
        lo, hi = e["coverage_ci95"]
        return f"{fixed(e['coverage'], 3)} [{fixed(lo, 3)}, {fixed(hi, 3)}]"

    rows = []
    for key, name in IDENT_PARAMS:
        pw = m["paper_way"].get(key)
        rows.append([name, br(m["freq"][key]), cov(m["freq"][key]), br(m["time"][key]),
                     cov(m["time"][key]), "–" if pw is None else _minus(f"{pw['bias_pct']:+g}")])
    lines = table(["parameter", "freq bias / RMS %", "freq coverage", "time bias / RMS %",
                   "time coverage", "paper's way bias %"], rows)
    lines += ["", f"{blk['trials']} trials at 5 % noise; coverage of the 95 % interval with its "
                  "Clopper–Pearson 95 % interval."]
    return lines


def render_reproduce(d: dict) -> list[str]:
    fb, f3 = d["fig2_eq9_fit_b"], d["fig3"]
    f4, f5, p = d["fig4_gain_peaks_hz"], d["fig5_periods_ms"], d["partridge"]
    names = (("B_g_s_per_mm", "B"), ("kp_g_per_mm", "kp"), ("ki_g_per_mm", "ki"))
    fit = ", ".join(f"{n} {g(fb[k]['value'], 4)} ({signed(100 * fb[k]['rel_error'], 2)} %)"
                    for k, n in names)
    peaks = " and ".join(f"{g(h, 4)} Hz ({m} g)" for m, h in zip(f4["M_g"], f4["peak_hz"]))
    ms = [g(x, 5) for x in f5["period_ms"]]
    periods = ", ".join(ms[:-1]) + f" and {ms[-1]}"
    k_err = signed(100 * f3["k_rel_error_vs_eq16"], 2)
    band = f"{g(p['band_hz'][0])}–{g(p['band_hz'][1])} Hz"
    rows = [["α of the sweep vs Eq. (9)",
             f"all within {pct(d['fig2_alpha_sweep']['within_rel_of_eq9'])}"],
            ["Eq. (9) fit (b)", fit],
            ["Fig. 3", f"k {g(f3['k_g_per_mm'], 4)} g/mm ({k_err} % vs Eq. 16), "
                       f"C {g(f3['C_g'], 5)} g"],
            ["Fig. 4 peaks", f"{peaks}, within {g(100 * f4['within_rel_of_closed_form'])} % "
                             "of the closed form"],
            ["Fig. 5 periods", f"{periods} ms ({', '.join(map(str, f5['M_g']))} g), within "
                               f"{g(100 * f5['within_rel_of_poles'])} % of 2π/\\|Im p\\|"],
            ["Partridge", f"movement ratio {g(p['movement_ratio'], 5)}; slopes "
                          f"{g(p['slope_G'], 4)} (G) and {g(p['slope_F'], 4)} (F) over {band}, "
                          "the band chosen from the recordings"]]
    t = d["truth_paper_units"]
    lines = table(["result", "measured"], rows)
    lines += ["", f"Plantaris truth: ki {g(t['ki_g_per_mm'])}, kp {g(t['kp_g_per_mm'])} g/mm, "
                  f"B {g(t['B_g_s_per_mm'])} g·s/mm, C {g(t['C_g'])} g."]
    return lines


def render_bench_sweep(d: dict) -> list[str]:
    """scripts/bench_sweep.py: each way of running the 64 cells, then the checks."""
    ways = (("plain_one_process", "one plain process"),
            ("plain_two_processes", "two plain processes, half the cells each"),
            ("sweep_one_worker", "`rig sweep --workers 1`"),
            ("sweep_two_workers", "`rig sweep --workers 2`"),
            ("sweep_cluster", "`dask scheduler` + 2 `dask worker`"),
            ("sweep_two_workers_again", "`rig sweep --workers 2`, again after it"))
    busy = d["busy_fraction"]
    rows = [[name, f"{fixed(d[k]['work_s'], 1)} s", f"{fixed(d[k]['cell_s_mean'], 2)} s",
             fixed(busy[k], 3)] for k, name in ways if k in d]
    lines = table([f"run ({d['cells']} cells, `--duration {d['duration']}`)", "work time",
                   "mean cell", "busy fraction"], rows)
    ck = d["checks"]

    def ok(key):
        return "met" if ck.get(key) else "**not met**"
    lines += ["", f"Speed-up of 2 workers over 1: {fixed(d['speedup_sweep'], 2)}, against "
                  f"{fixed(d['speedup_plain'], 2)} for two plain processes (ratio "
                  f"{fixed(d['speedup_ratio'], 2)}; target ≥ 0.9: {ok('speedup_ratio_ge_0.9')}); "
                  + (f"as rates, 2 workers do {fixed(d['throughput_2_workers_over_2_plain'], 2)} "
                     "of what two plain processes do. "
                     if "throughput_2_workers_over_2_plain" in d else "") +
                  f"Overhead per cell {fixed(1000 * d['overhead_per_cell_s'], 1)} ms, "
                  f"{pct(d['overhead_fraction_of_cell'], 2)} of a cell (target under 5 %: "
                  f"{ok('overhead_lt_5pct')}). Cluster rate / local rate "
                  f"{fixed(d['rate_cluster_over_local'], 3)} (target within 10 %: "
                  f"{ok('cluster_rate_within_10pct')}). Tables identical: "
                  f"{ok('tables_identical')} (1 and 2 workers, plain processes), "
                  f"{ok('cluster_table_identical')} (cluster). Largest process "
                  f"{fixed(d['max_rss_of_any_process_mb'], 0)} MB."]
    return lines


def _clopper(ci) -> str:
    lo, hi = ci
    return f"{fixed(100 * lo, 1)}–{fixed(100 * hi, 1)} %"


def render_bench_meter(d: dict) -> list[str]:
    """scripts/bench_meter.py: the BLA rule's power per variant, false alarms, shared β."""
    fa, pw, sb = d["false_alarm"], d["power"], d["shared_beta"]
    factors = ["× 1/30", "× 1/10", "× 1/3", "× 1 (moderate)"]
    rows = []
    for name, v in pw["variants"].items():
        rs = v["rows"]
        unit = rs[0]["strength_unit"]
        rows.append([f"`{name}` ({unit})", *(f"{g(r['strength'])}: {r['detected']}/{r['trials']} "
                                             f"({g(r['distortion_rel_median'], 2)})" for r in rs)])
    s, ps = fa["settings"], pw["settings"]
    lines = table(["variant", *factors[:len(rows[0]) - 1]], rows)
    lines += ["", f"Power: {ps['engine']}, dt {g(ps['dt_s'])} s, T {g(ps['T_s'])} s, "
                  f"P {ps['P']}, M {ps['M']}, {g(100 * ps['noise'])} % noise, "
                  f"{len(ps['design_seeds'])} design × {len(ps['noise_seeds'])} noise seeds per "
                  "strength; each cell is strength: detected/trials (median noise-free "
                  "distortion std over the BLA gain, 0.5–50 Hz).",
              "", f"False alarms ({s['engine']}, {s['load']}, dt {g(s['dt_s'])} s, T "
                  f"{g(s['T_s'])} s, P {s['P']}, M {s['M']} at {g(s['rate_hz'])}/s, "
                  f"{g(100 * s['noise'])} % noise): detected in {fa['detected']} of {fa['n']} "
                  f"seeds = {fixed(100 * fa['false_alarm_rate'], 1)} % (95 % Clopper–Pearson "
                  f"{_clopper(fa['false_alarm_ci95'])}); p ≤ 0.05 in "
                  f"{fixed(100 * fa['per_band_rate_p_le_0.05'], 2)} % of the "
                  f"{fa['bands_tested']} bands per run; band p-values against uniform: "
                  f"KS p = {fixed(fa['ks_uniform_p_value_of_band_p'], 2)}.",
              "", f"One β for all loads ({', '.join(sb['settings']['loads'])}, "
                  f"{g(100 * sb['settings']['noise'])} % noise, {sb['n']} seeds): KS distance "
                  f"{fixed(sb['ks_statistic'], 3)} from uniform (p = {fixed(sb['ks_p_value'], 2)}), "
                  f"rejected at 5 % in {sb['rejected_at_0.05']} of {sb['n']}; with β "
                  f"{g(100 * (sb['settings']['beta_step_isometric'] - 1))} % higher under the "
                  f"isometric load rejected in {sb['power_beta_step']['rejected']} of "
                  f"{sb['power_beta_step']['n']}."]
    return lines


def render_bench_variants(d: dict) -> list[str]:
    """scripts/bench_variants.py: each variant's step against the linear one, CPU time."""
    res = {k: v for k, v in d["results"].items() if k != "linear"}

    def groups():
        smooth = [k for k in res if k in ("ki2", "ki3", "kp2", "kp3", "B2", "B3")]
        if smooth:
            yield ", ".join(smooth), smooth
        for k in res:
            if k not in smooth:
                yield k.replace("_", "-"), [k]
    def span(v):
        return fixed(v[0], 3) if len(v) == 1 else f"{fixed(min(v), 3)}–{fixed(max(v), 3)}"

    rows = []
    for label, ks in groups():
        r = [res[k]["ratio_to_linear"] for k in ks]
        w = [res[k]["wall_ratio_to_linear"] for k in ks]
        bounds = sorted({res[k]["bound"] for k in ks})
        ok = all(res[k]["within_bound"] for k in ks)
        rows.append([label, span(r), span(w), " / ".join(g(b) for b in bounds),
                     "yes" if ok else "**no**"])
    c = d["condition"]
    lines = table(["variant", "ratio to the linear step (CPU)", "wall-time ratio", "bound",
                   "within"], rows)
    lines += ["", f"{c['muscle']}, ke {g(c['ke_g_per_mm'])} g/mm, M {g(c['M_g'])} g, "
                  f"{c['train']}, dt {g(c['dt_s'])} s, {c['threads']} thread, fastest of "
                  f"{c['repeats']} repeats; the linear step "
                  f"{fixed(d['results']['linear']['ns_per_step'], 0)} ns."]
    return lines


def render_friction_creep(d: dict) -> list[str]:
    """``nonlinearity.friction_creep`` of ``rig twitch --friction``, one run per load mass."""
    rows = [[f"{r['load_mass_g']:g} g", g(r["stick_viscosity_N_s_per_m"], 2),
             g(r["creep_mm_per_s_per_g"], 2), g(r["measured_creep_mm_per_s_per_g"], 2)]
            for r in d["runs"]]
    return table(["load mass", "c (N·s/m)", "creep, mm/s per g (predicted)",
                  "creep, mm/s per g (measured by the probe)"], rows)


def render_generic(d: dict) -> list[str]:
    """A file with ``"table": {"columns": [...], "rows": [[...], ...], "caption": "..."}``.

    For a new table that needs no arithmetic: numbers are printed to 4
    significant digits, ``null`` as a dash, strings as they are (Markdown).
    """
    t = d["table"]

    def cell(v):
        if v is None:
            return "–"
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return str(v)
        return g(v, 4)

    lines = table([str(c) for c in t["columns"]], [[cell(v) for v in r] for r in t["rows"]])
    if t.get("caption"):
        lines += ["", t["caption"]]
    return lines


RENDERERS: dict[str, Callable[[dict], list[str]]] = {
    "verify": render_verify,
    "engines": render_engines,
    "commands": render_commands,
    "sim": render_sim,
    "render": render_render,
    "regress": render_regress,
    "engine-matrix": render_engine_matrix,
    "identify": render_identify,
    "reproduce": render_reproduce,
    "bench_sweep": render_bench_sweep,
    "bench_meter": render_bench_meter,
    "bench_variants": render_bench_variants,
    "friction_creep": render_friction_creep,
}


def source_line(name: str, src: dict) -> str:
    bits = [f"Source: `docs/data/{name}.json`, from `{src['command']}`",
            f"run {src['date']}" + (f" (commit {src['commit']})" if src.get("commit") else ""),
            f"on {src['machine']}"]
    line = ", ".join(bits) + "."
    for key in ("transcribed", "note"):
        if src.get(key):
            line += " " + src[key]
    return line


class RigTable(SphinxDirective):
    """``{rig-table} NAME``: the table of ``docs/data/NAME.json`` and its source."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        name = self.arguments[0]
        path = DATA / f"{name}.json"
        if not path.is_file():
            raise self.error(f"rig-table: {path.relative_to(ROOT)} is missing")
        self.env.note_dependency(str(path))
        doc = json.loads(path.read_text())
        render = RENDERERS.get(name, render_generic if "table" in doc else None)
        if render is None:
            raise self.error(f"rig-table: no renderer for {name!r} (known: "
                             f"{', '.join(RENDERERS)}) and no 'table' key in its JSON")
        # a "source" block, or the same keys at the top level of the file
        src = doc.get("source") or {k: doc[k] for k in (*SOURCE_KEYS, "commit", "note")
                                     if isinstance(doc.get(k), str)}
        missing = [k for k in SOURCE_KEYS if not src.get(k)]
        if missing:
            raise self.error(f"rig-table: {path.relative_to(ROOT)} has no source "
                             f"{', '.join(missing)}: say which command, when and on what machine")
        if name == "regress":
            self.env.note_dependency(str(ROOT / doc["baseline"]))
        try:
            lines = render(doc)
        except (KeyError, TypeError, ValueError) as exc:
            raise self.error(f"rig-table: {path.relative_to(ROOT)} lacks or mangles a key the "
                             f"table needs: {type(exc).__name__}: {exc}") from None
        lines += ["", "```{admonition} Where these numbers come from", ":class: note", "",
                  source_line(name, src), "```"]
        container = nodes.container(classes=["rig-table"])
        self.state.nested_parse(StringList(lines, source=str(path)), self.content_offset,
                                container)
        return [container]


# ----------------------------------------------------------------------------- API drift

API_LINE = re.compile(r"^\s+~?(rig(?:\.[A-Za-z_][A-Za-z0-9_]*)+)\s*$", re.M)


def check_api_listing(app, env) -> None:
    """Warn when docs/api.md and ``rig.__all__`` disagree (a -W build then fails).

    A name of ``rig.__all__`` that is a module may be listed under its real
    module path (``rig.closed_form`` as ``rig.theory.closed_form``).
    """
    import inspect

    import rig
    listed = set(API_LINE.findall((DOCS / "api.md").read_text()))
    public = set(getattr(rig, "__all__", ()))
    covered = set()
    for n in sorted(public):
        obj = getattr(rig, n, None)
        full = {f"rig.{n}"} | ({obj.__name__} if inspect.ismodule(obj) else set())
        if full & listed:
            covered |= full & listed
        else:
            logger.warning(f"docs/api.md does not list rig.{n}, which rig.__all__ exports: "
                           "add it to one of the autosummary blocks", location="api")
    for n in sorted(listed - covered):
        logger.warning(f"docs/api.md lists {n}, which rig.__all__ does not export",
                       location="api")


# ----------------------------------------------------------------------------- references

def _exists(dotted: str) -> bool:
    """Whether ``a.b.c`` names a module, or an attribute or dataclass field below one."""
    import dataclasses
    import importlib
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            if hasattr(obj, name):
                obj = getattr(obj, name)
            elif (dataclasses.is_dataclass(obj)
                  and name in {f.name for f in dataclasses.fields(obj)}):
                return name == parts[-1]
            else:
                return False
        return True
    return False


def undocumented_target(app, env, node, contnode):
    """A ``py`` reference to an existing rig object without a page: render it as code.

    Candidates are the target itself, then relative to the docstring's class and
    module and each package above it, as Python's own name lookup would find it.
    Returning ``None`` leaves the reference missing, which ``nitpicky`` turns
    into a warning (an error under ``-W``).
    """
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    module = node.get("py:module") or ""
    cls = node.get("py:class") or ""
    scopes = [f"{module}.{cls}"] if module and cls else []
    # autosummary documents rig.frequency_response under module "rig"; the docstring's
    # own module (rig.analysis.api) is in its source, "...: docstring of a.b.c"
    where = re.search(r"docstring of ([\w.]+)", node.source or contnode.source or "")
    for dotted in (module, where.group(1) if where else ""):
        parts = dotted.split(".") if dotted else []
        scopes += [".".join(parts[:k]) for k in range(len(parts), 0, -1)]
    candidates = [target, *(f"{s}.{target}" for s in scopes), f"rig.{target}"]
    if any(c.split(".")[0] == "rig" and _exists(c) for c in candidates):
        return contnode
    return None


# ----------------------------------------------------------------------------- module map

#: The layers, lowest first: imports only go down (tests/test_architecture.py).
LAYERS = ("errors", "version", "model", "analysis", "theory", "io", "engines", "identify",
          "workflows", "output", "cli")


def _first_line(path: Path) -> str:
    import ast
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    line = doc.strip().splitlines()[0] if doc.strip() else ""
    # RST roles read as Markdown code: :class:`~a.b.C` -> `C`, ``x`` -> `x`
    line = re.sub(r":[a-z:]+:`~?([^`]+)`", lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`"
                  if m.group(0).count("~") else f"`{m.group(1)}`", line)
    return line.replace("``", "`")


class RigLayers(SphinxDirective):
    """``{rig-layers}``: a table layer | module | first docstring line."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        pkg = ROOT / "rig"
        rows = []
        for layer in LAYERS:
            f = pkg / f"{layer}.py"
            if f.is_file():
                rows.append([f"`rig.{layer}`", "", _first_line(f)])
                continue
            d = pkg / layer
            if not (d / "__init__.py").is_file():
                continue
            rows.append([f"`rig.{layer}`", "", _first_line(d / "__init__.py")])
            for m in sorted(d.iterdir()):
                if m.name.startswith("_") or m.name == "__pycache__":
                    continue
                if m.suffix == ".py":
                    rows.append(["", f"`{m.stem}`", _first_line(m)])
                elif (m / "__init__.py").is_file():
                    rows.append(["", f"`{m.name}/`", _first_line(m / "__init__.py")])
            self.env.note_dependency(str(d / "__init__.py"))
        lines = table(["layer", "module", "what it does (its docstring's first line)"], rows)
        container = nodes.container(classes=["rig-layers"])
        self.state.nested_parse(StringList(lines), self.content_offset, container)
        return [container]


# ----------------------------------------------------------------------------- |x| in docstrings

_LITERAL = re.compile(r"(``.*?``|:[a-z:]+:`[^`]*`|`[^`]*`_?)")
_BAR = re.compile(r"(?<!\\)\|")


def escape_bars(app, what, name, obj, options, lines: list[str]) -> None:
    """Escape ``|`` outside literals and roles, except on doctest lines."""
    for k, line in enumerate(lines):
        stripped = line.lstrip()
        if "|" not in line or stripped.startswith((">>>", "...")):
            continue
        parts = _LITERAL.split(line)
        lines[k] = "".join(p if i % 2 else _BAR.sub(r"\\|", p) for i, p in enumerate(parts))


def setup(app):
    import sphinx.ext.autosummary as autosummary
    autosummary.WELL_KNOWN_ABBREVIATIONS = (*autosummary.WELL_KNOWN_ABBREVIATIONS,
                                            "Fig.", "Figs.", "Eq.", "Eqs.")
    app.add_directive("rig-table", RigTable)
    app.add_directive("rig-layers", RigLayers)
    app.connect("env-check-consistency", check_api_listing)
    app.connect("missing-reference", undocumented_target)
    # before numpydoc's own handler (priority 500), so its sections see escaped text
    app.connect("autodoc-process-docstring", escape_bars, priority=400)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

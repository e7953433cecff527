"""Several work-loop trials of a session: workloopR's ``time_correct``, and the CSV tables.

``time_correct`` (workloopR, ``R/analysis_functions.R``): the trials in file
time (mtime) order; the first and the last are assumed to be the same
protocol, so their difference is the preparation's decline, taken as linear in
time and removed from every trial::

    corrected_i = mean_i - (mean_last - mean_first) / (mtime_last - mtime_first)
                           * (mtime_i - mtime_first)

for the mean work (J) and the mean net power (W). ``time_correction_rate``
is the power's slope, W/s. Trials with one mtime (a copied folder) have no
time to correct over: None, with the reason.
"""

from __future__ import annotations

import csv
import io

import numpy as np

__all__ = ["time_correct", "csv_text", "cycles_table", "timing_table", "time_correct_table"]


def time_correct(rows: list[dict]) -> dict:
    """workloopR's time correction of ``rows`` ({file, mtime, mean_work_J, mean_net_power_W}).

    Returns
    -------
    dict
        ``rows`` (mtime order, each with ``time_corrected_work_J`` and
        ``time_corrected_net_power_W``), ``work_difference_J``,
        ``power_difference_W``, ``time_difference_s``,
        ``time_correction_rate_W_per_s``; or ``{"rows": None, "reason": ...}``.
    """
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["mtime"], i))
    r = [rows[i] for i in order]
    dt = r[-1]["mtime"] - r[0]["mtime"]
    if len(r) < 2 or not dt > 0:
        return {"rows": None, "reason": "the first and last trials have the same file time "
                                        "(mtime): no time to correct over"}
    dw = r[-1]["mean_work_J"] - r[0]["mean_work_J"]
    dp = r[-1]["mean_net_power_W"] - r[0]["mean_net_power_W"]
    out = []
    for row in r:
        s = row["mtime"] - r[0]["mtime"]
        out.append({"file": row["file"], "mtime": row["mtime"],
                    "mean_work_J": row["mean_work_J"], "mean_net_power_W": row["mean_net_power_W"],
                    "time_corrected_work_J": row["mean_work_J"] - dw / dt * s,
                    "time_corrected_net_power_W": row["mean_net_power_W"] - dp / dt * s})
    return {"rows": out, "work_difference_J": dw, "power_difference_W": dp,
            "time_difference_s": dt, "time_correction_rate_W_per_s": dp / dt}


def csv_text(header: list[str], rows: list[list]) -> str:
    """A CSV table (floats with 17 significant digits, None as an empty cell)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if v is None else f"{v:.17g}" if isinstance(v, (float, np.floating))
                    else v for v in row])
    return buf.getvalue()


def cycles_table(trials: list[dict]) -> str:
    """One row per cycle per work-loop trial (``trials``: the trials' ``to_dict()``)."""
    keys = ["cycle", "start_s", "end_s", "work_J", "net_power_W", "net_power_workloopR_W"]
    rows = [[t["file"], t["mtime"], *(c[k] for k in keys)]
            for t in trials if t["type"] == "workloop" for c in t["cycles"]]
    return csv_text(["file", "mtime", *keys], rows)


def timing_table(trials: list[dict]) -> str:
    """One row per twitch or tetanus trial: the timing table, in s and mN."""
    iso = [t for t in trials if t["type"] != "workloop"]
    if not iso:
        return csv_text(["file"], [])
    cols = []
    for t in iso:
        tm = t["isometric_timing"]
        for side in ("rising", "relaxing"):
            for p in tm[side]:
                for q in ("time", "force"):
                    name = f"{q}_{side}_{p['percent']:g}_{'s' if q == 'time' else 'mN'}"
                    if name not in cols:
                        cols.append(name)
    rows = []
    for t in iso:
        tm = t["isometric_timing"]
        cells = {f"{q}_{side}_{p['percent']:g}_{'s' if q == 'time' else 'mN'}":
                 p["time_s" if q == "time" else "force_mN"]
                 for side in ("rising", "relaxing") for p in tm[side] for q in ("time", "force")}
        rows.append([t["file"], t["type"], tm["time_stim_s"], tm["force_stim_mN"],
                     tm["time_peak_s"], tm["force_peak_mN"], *(cells.get(c) for c in cols)])
    return csv_text(["file", "type", "time_stim_s", "force_stim_mN", "time_peak_s",
                     "force_peak_mN", *cols], rows)


def time_correct_table(tc: dict) -> str:
    """The time correction's rows as CSV."""
    keys = ["file", "mtime", "mean_work_J", "mean_net_power_W", "time_corrected_work_J",
            "time_corrected_net_power_W"]
    return csv_text(keys, [[r[k] for k in keys] for r in (tc.get("rows") or [])])

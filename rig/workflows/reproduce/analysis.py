"""All analyses of a reproduction, Table 1 side by side, and the accuracy checks.

:func:`analyse` turns the recordings of a protocol into one JSON-ready
results dict: every estimate comes from the simulated recordings (fits of the
estimated frequency responses, features of the simulated twitches); the
truth (the muscle simulated, key ``truth``) and the closed form
(:mod:`rig.theory.closed_form`) are only put beside it, with the paper's own numbers
where it prints them.

Units: the results are in the paper's units (g weight, g/mm, g*s/mm, grams
of mass, 1/s, Hz, ms) with the unit in every key, plus SI for Table 1; the
``truth`` also carries the paper's bare names ``ki``, ``kp``, ``B``, ``C``,
``beta``.
"""

from __future__ import annotations

from dataclasses import asdict

from rig.model import units
from rig.workflows.experiments import BAND_HZ
from rig.model.builder import DEFAULT_DT
from rig.model.params import Muscle
from rig.workflows.reproduce.common import rel as _rel
from rig.workflows.reproduce.common import truth as _truth
from rig.workflows.reproduce.fig23 import analyse_fig2, analyse_fig3
from rig.workflows.reproduce.fig45 import analyse_fig4, analyse_fig5
from rig.workflows.reproduce.partridge import analyse_partridge
from rig.workflows.reproduce.protocol import Protocol


def _table1(truth: dict, fig2: dict, ex: dict, fig3: dict) -> list:
    rows = []
    spec = (("ki", "g/mm", "ki_g_per_mm", units.stiffness_to_si, "N/m"),
            ("kp", "g/mm", "kp_g_per_mm", units.stiffness_to_si, "N/m"),
            ("B", "g*s/mm", "B_g_s_per_mm", units.viscosity_to_si, "N*s/m"),
            ("C", "g", "C_g", units.force_to_si, "N"),
            ("k from alpha (Eq. 16)", "g/mm", "k_g_per_mm", units.stiffness_to_si, "N/m"),
            ("k from G0*beta (Eq. 15)", "g/mm", None, units.stiffness_to_si, "N/m"))
    paper_fig = {"ki": 220.0, "kp": 90.0, "B": 4.1, "C": 300.0, "k from alpha (Eq. 16)": 63.0,
                 "k from G0*beta (Eq. 15)": 66.0}
    paper_t1 = {"ki": 380.0, "kp": 103.0, "B": 6.4, "C": 999.0, "k from alpha (Eq. 16)": 79.0,
                "k from G0*beta (Eq. 15)": 47.0}
    for name, unit, key, to_si, si_unit in spec:
        if name == "C":
            a, b, t = fig3["C_paper_way_g"], fig3["C_g"], truth["C_g"]
        elif key is None:
            a = b = fig3["k_g_per_mm"]
            t = truth["k_g_per_mm"]
        else:
            a, b, t = fig2[key], ex[key], truth[key]
        rows.append({"quantity": name, "unit": unit, "si_unit": si_unit,
                     "paper_fig2_3": paper_fig[name], "paper_table1": paper_t1[name],
                     "truth": t, "rig_paper_way": a, "rig_exact": b,
                     "truth_si": to_si(t), "rig_paper_way_si": to_si(a),
                     "rig_exact_si": to_si(b),
                     "rig_paper_way_rel_error": _rel(a, t), "rig_exact_rel_error": _rel(b, t)})
    return rows


#: Accuracy targets of the default protocol (name -> tolerance, as a fraction
#: or, for slopes, absolute).
TARGETS = {"alpha": 0.03, "B_kp_ki_exact": 0.03, "k_fig3": 0.05, "C": 0.05, "peaks": 0.03,
           "periods": 0.03, "partridge_ratio": 0.02, "slopes": 0.2}


def checks(res: dict) -> dict:
    """Each accuracy target with its value, tolerance and pass/fail."""
    ex = res["fig2_exact"]
    out = {}

    def add(name, value, tol):
        out[name] = {"value": value, "tolerance": tol,
                     "passed": bool(value is not None and abs(value) <= tol)}
    add("alpha_max_rel_error", res["fig2"]["max_abs_alpha_rel_error"], TARGETS["alpha"])
    for q in ("B", "kp", "ki"):
        add(f"{q}_exact_rel_error", ex[f"{q}_rel_error"], TARGETS["B_kp_ki_exact"])
    add("k_fig3_rel_error", res["fig3"]["k_rel_error"], TARGETS["k_fig3"])
    add("C_rel_error", res["fig3"]["C_rel_error"], TARGETS["C"])
    for k, v in res["fig4"]["peak_rel_error"].items():
        if res["fig4"]["peak_closed_form_hz"][k] is None:
            out[f"peak_{k}g"] = {"value": None, "tolerance": None,
                                 "passed": res["fig4"]["peak_hz"][k] is None}
        else:
            add(f"peak_{k}g_rel_error", v, TARGETS["peaks"])
    for k, v in res["fig5"]["period_rel_error"].items():
        if res["fig5"]["period_closed_form_ms"][k] is not None:
            add(f"period_{k}g_rel_error", v, TARGETS["periods"])
    p = res["partridge"]
    add("partridge_ratio_minus_1", p["low_freq_amplitude_ratio"] - 1.0, TARGETS["partridge_ratio"])
    add("slope_G_plus_4", p["slope_G"] + 4.0, TARGETS["slopes"])
    add("slope_F_plus_2", p["slope_F"] + 2.0, TARGETS["slopes"])
    out["partridge_F_grows_with_mass"] = {"value": p["low_freq_F_grows_with_mass"],
                                          "tolerance": None,
                                          "passed": p["low_freq_F_grows_with_mass"]}
    return out


def analyse(muscle: Muscle, protocol: Protocol, sweep, fig4, partridge_recs, twitches, *,
            seed: int = 0, dt: float = DEFAULT_DT, integrator: str = "implicitfast",
            engine: str = "mujoco", estimate=None) -> dict:
    """All analyses; returns the results dict (see the module docstring).

    ``estimate``: the estimator of Partridge's signals (default the full record;
    see :func:`rig.workflows.reproduce.partridge.analyse_partridge`).
    """
    truth = _truth(muscle)
    fig2, fig2_exact, rates = analyse_fig2(muscle, protocol, sweep)
    fig3 = analyse_fig3(muscle, sweep, rates, fig2_exact, fig2)
    res = {
        "protocol": {**asdict(protocol), "seed": seed, "dt_s": dt, "integrator": integrator,
                     "engine": engine,
                     "train_tail_s": sweep[0].recording.time_s[-1]
                     - protocol.duration_s + sweep[0].recording.sample_interval_s,
                     "alpha_fit_band_hz": list(BAND_HZ)},
        "truth": truth,
        "fig2": fig2, "fig2_exact": fig2_exact, "fig3": fig3,
        "table1": _table1(truth, fig2, fig2_exact, fig3),
        "fig4": analyse_fig4(muscle, fig4),
        "fig5": analyse_fig5(twitches),
        "partridge": analyse_partridge(muscle, protocol, partridge_recs, estimate=estimate),
    }
    res["checks"] = checks(res)
    res["all_passed"] = all(c["passed"] for c in res["checks"].values())
    return res

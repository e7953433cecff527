"""report.md's sentence on the paper's way is the run's own numbers, not a fixed verdict.

Two small lab-like runs of the same muscle (four loads: three weak springs
and the clamp) at 5 % noise: 8 s, and 2 s. The sentence's
percentages and its inside/outside lists are checked against the numbers in
the result's dictionary (the paper's way and the joint fit, with its 95 %
interval), computed here from those numbers. The two runs take about 2 s
together (the fast tier keeps tests under a second): slow tier.
"""

from __future__ import annotations

import re

import pytest

import rig
from rig.identify import synthetic_recording
from rig.output.identify_report import paper_way_against_joint, render_markdown

pytestmark = pytest.mark.slow

_KEYS = {"ki": "ki_g_per_mm", "kp": "kp_g_per_mm", "B": "B_g_s_per_mm", "C": "C_g",
         "k": "k_g_per_mm"}


def _run(duration_s: float, noise_fraction: float) -> dict:
    truth = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    loads = [rig.Load.from_paper_units(ke=ke) for ke in (10, 30, 60)] + [rig.Load.isometric()]
    recs = [synthetic_recording(truth, ld, duration_s=duration_s, seed=i,
                                noise_fraction=noise_fraction) for i, ld in enumerate(loads)]
    return rig.identify(recs).to_dict()


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:
    return {"long": _run(8.0, 0.05), "short": _run(2.0, 0.05)}


def _parsed(sentence: str) -> tuple[dict[str, float], list[str], list[str]]:
    diffs = {m[1]: float(m[2]) for m in re.finditer(r"\b(ki|kp|B|C|k) ([+-][0-9.e+-]+) %",
                                                    sentence)}
    out = re.search(r"outside the joint fit's 95 % interval: ([^;]*);", sentence)[1]
    ins = re.search(r"inside it: ([^.;]*)\.$", sentence)[1]
    return diffs, [s for s in out.split(", ") if s != "none"], \
        [s for s in ins.split(", ") if s != "none"]


@pytest.mark.parametrize("name", ["long", "short"])
def test_sentence_states_the_run_s_differences_and_intervals(runs, name):
    d = runs[name]
    sentence = paper_way_against_joint(d)
    diffs, outside, inside = _parsed(sentence)
    joint = d["methods"]["freq"]["parameters"]      # the default method's answer
    assert set(diffs) == set(_KEYS)
    for short, key in _KEYS.items():
        p, j = d["paper_way"][key]["value"], joint[key]["value"]
        # printed to 3 significant figures: within half a unit of the third
        assert diffs[short] == pytest.approx(100 * (p - j) / j, rel=5e-3)
        lo, hi = joint[key]["ci95"]
        assert (short in inside) == (lo <= p <= hi)
        assert (short in outside) == (not lo <= p <= hi)
    assert sentence in render_markdown(d, [])
    assert "biased" not in render_markdown(d, [])


def test_sentence_follows_the_run(runs):
    # the long run's line lies above the joint fit on B, the short run's below:
    # a fixed verdict would say the same of both
    b = {n: _parsed(paper_way_against_joint(d))[0]["B"] for n, d in runs.items()}
    assert b["long"] > 0 > b["short"]


def test_with_both_methods_the_sentence_measures_freq_s_answer():
    truth = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    loads = [rig.Load.from_paper_units(ke=ke) for ke in (10, 30, 60)] + [rig.Load.isometric()]
    recs = [synthetic_recording(truth, ld, duration_s=2.0, seed=i, noise_fraction=0.05)
            for i, ld in enumerate(loads)]
    d = rig.identify(recs, method="both").to_dict()
    sentence = paper_way_against_joint(d)
    assert "(`freq`)" in sentence
    p, j = d["paper_way"]["B_g_s_per_mm"]["value"], d["methods"]["freq"]["parameters"][
        "B_g_s_per_mm"]["value"]
    # printed to 3 significant figures: within half a unit of the third
    assert _parsed(sentence)[0]["B"] == pytest.approx(100 * (p - j) / j, rel=5e-3)


def test_no_sentence_without_the_paper_s_way(runs):
    d = dict(runs["long"], paper_way={"available": False, "reason": "two loads"})
    assert paper_way_against_joint(d) is None
    assert "paper's way against" not in render_markdown(d, [])

"""The score test along the variants (rig.identify.adequacy.score; issue 21, section 1).

Golden facts, none from identify's own output: recordings made by MuJoCo with one
variant switched on (its own tendon polynomial, its force-velocity gain) are outside
the linear model by construction; the issue's weakest points (B2 0.0012 g s^2/mm^2,
which moved B by +1.6 % and was answered with exit 0; fv-vmax 7000 mm/s, +2.5 %) must be
refused, the reason naming the element. Linear recordings pass every test in the rest of
the suite with this test in the rule; its level is measured in docs/data/adequacy_linear.json.
"""

import math

import numpy as np
import pytest
from scipy import stats

import rig
from rig.identify import identify, synthetic_recording
from rig.identify.adequacy.score import SCORE_VARIANTS
from rig.model.nonlinearity import Nonlinearity

PLANTARIS = rig.preset("plantaris")
LOADS = (10.0, 100.0, math.inf)


def recordings(nl, seed, seconds=8.0):
    return [rig.response(PLANTARIS, rig.Load.from_paper_units(ke=ke), duration_s=seconds,
                         seed=seed + i, noise_fraction=0.01, nonlinearity=nl,
                         rate_hz=20).recording for i, ke in enumerate(LOADS)]


def score_row(res):
    return next(t for t in res.primary.diagnostics["adequacy"]["tests"]
                if t["name"] == "variants")


@pytest.mark.slow
@pytest.mark.parametrize("variant,value,element", [("B2", 0.0012, "B2"),
                                                   ("fv_vmax", 7000.0, "fv-vmax")])
def test_the_issues_weakest_velocity_variants_are_refused(variant, value, element):
    res = identify(recordings(Nonlinearity.from_paper_units(**{variant: value}), 30),
                   nthread=1)
    sc = res.primary.diagnostics["variant_score"]
    assert not res.ok and score_row(res)["rejected"], sc
    reasons = res.primary.diagnostics["adequacy"]["reasons"]
    assert sc["strongest"] == element and any("strongest: " + element in r for r in reasons)
    # the one-degree statistics agree: the generating element's is the largest
    assert max(sc["per_variant"], key=lambda n: sc["per_variant"][n]["statistic"]) == element
    # --allow-misfit answers, widened by the score's sqrt(LM / k), and says so
    allowed = identify(recordings(Nonlinearity.from_paper_units(**{variant: value}), 30),
                       nthread=1, allow_misfit=True)
    assert allowed.ok
    assert allowed.primary.diagnostics["misfit_interval_factor"] == pytest.approx(
        math.sqrt(sc["F"]), rel=1e-6)


@pytest.mark.slow
def test_on_a_linear_muscle_the_statistic_is_chi_squared():
    # an independent generator (the closed form, point samples: rig.identify.synthetic) on
    # a muscle beyond plantaris; 12 seeds: their p-values uniform (KS) and the statistic's
    # mean within 4 of its standard errors of k (chi2_k has mean k, variance 2k)
    m = rig.Muscle.from_paper_units(ki=300, kp=60, B=5, C=600, beta=25)
    lm, ps, ks = [], [], []
    for seed in range(12):
        recs = [synthetic_recording(m, rig.Load.from_paper_units(ke=ke), duration_s=8.0,
                                    seed=100 * seed + i, noise_fraction=0.02, name=f"r{i}")
                for i, ke in enumerate((20.0, 150.0, math.inf))]
        sc = identify(recs, nthread=1).primary.diagnostics["variant_score"]
        lm.append(sc["statistic"])
        ps.append(sc["p_value"])
        ks.append(sc["dof"])
    k = ks[0]
    assert set(ks) == {k} and 1 <= k <= len(SCORE_VARIANTS)
    assert abs(np.mean(lm) - k) < 4 * math.sqrt(2 * k / len(lm)), lm
    # KS at 1e-3: a fixed seed set fails by chance with that probability
    assert stats.kstest(ps, "uniform").pvalue > 1e-3, ps

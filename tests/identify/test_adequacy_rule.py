"""The adequacy rule (issue 21, section 1): a muscle that is not the linear model is refused.

Golden facts, none from identify's own output: a recording set made by two different
linear muscles, a spring labelled with the wrong stiffness, a nonlinear variant (MuJoCo's
own elements), a force channel with every other sample zeroed, are each outside the model
by construction; linear muscles inside the model, beyond plantaris, must pass (the rule's
family-wise level is 1e-3, so a fixed seed fails by chance with probability below 1e-3).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from rig import Load, Muscle, preset
from rig.engines import simulate
from rig.identify import identify, synthetic_recording
from rig.identify.adequacy.rule import FAMILY_ALPHA, adequacy
from rig.identify.api import as_input
from rig.model.nonlinearity import Nonlinearity
from rig.workflows.experiments import add_noise
from rig.workflows.trains import response_condition

PLANTARIS = preset("plantaris")
OTHER = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
SLOW = Muscle.from_paper_units(ki=150, kp=20, B=6, C=250, beta=8)
LOADS = (Load.from_paper_units(ke=20), Load.from_paper_units(ke=150), Load.isometric())


def synth(muscle, load, seed, noise=0.02, seconds=16.0, name=None):
    return synthetic_recording(muscle, load, duration_s=seconds, seed=seed,
                               noise_fraction=noise, name=name or f"r{seed}")


def verdicts(res) -> dict:
    return {t["name"].split(":")[0]: t for t in res.primary.diagnostics["adequacy"]["tests"]}


def test_bonferroni_share_of_the_level():
    v = adequacy([("a", 0.5, "x"), ("b", None, "y"), ("c", 2.0e-4, "z")])
    # two tests performed: each at half the family-wise level; 2e-4 < 5e-4 rejects
    assert v.tests[0]["level"] == FAMILY_ALPHA / 2 and v.tests[1]["level"] is None
    assert v.rejected and v.reasons == ("z",)
    assert adequacy([], hard=["clipped"]).rejected


@pytest.mark.slow
@pytest.mark.parametrize("muscle", [OTHER, SLOW], ids=["ki500-beta40", "slow-beta8"])
def test_linear_muscles_beyond_plantaris_are_not_refused(muscle):
    recs = [synth(muscle, ld, seed=10 + i) for i, ld in enumerate(LOADS)]
    res = identify(recs, nthread=1)
    d = res.primary.diagnostics["adequacy"]
    assert res.ok and not d["rejected"], d
    # every test was performed (three Eq. 8 fits, the joint, nested, shared-beta and
    # variants' score tests)
    assert sum(t["p_value"] is not None for t in d["tests"]) == 7


@pytest.mark.slow
def test_two_muscles_are_refused_with_the_reason():
    """ke 20 from plantaris (beta 13), the others from a muscle with beta 40: no one linear
    muscle made them; each recording alone fits Eq. (8) exactly."""
    recs = [synth(PLANTARIS, LOADS[0], seed=1), synth(OTHER, LOADS[1], seed=2),
            synth(OTHER, LOADS[2], seed=3)]
    res = identify(recs, nthread=1)
    assert not res.ok and res.parameters["ki"].value is None
    t = verdicts(res)
    assert t["joint_vs_free"]["rejected"] and t["shared_beta"]["rejected"]
    assert not t["eq8"]["rejected"]                    # the first eq8 row: a good Eq. 8 fit
    msgs = res.diagnostics["messages"]
    assert any(m.startswith("no answer: ") and "not linear, or a load is wrong" in m
               for m in msgs)


@pytest.mark.slow
def test_a_mislabelled_spring_is_refused():
    """The 150 g/mm spring declared as 100 g/mm: the rates at that load do not move as
    Eq. (9) says they must for 100."""
    recs = [synth(OTHER, ld, seed=20 + i) for i, ld in enumerate(LOADS)]
    recs[1] = replace(recs[1], load=Load.from_paper_units(ke=100))
    res = identify(recs, nthread=1)
    assert not res.ok and verdicts(res)["joint_vs_free"]["rejected"]


@pytest.mark.slow
def test_allow_misfit_answers_widened_and_says_so():
    recs = [synth(PLANTARIS, LOADS[0], seed=1), synth(OTHER, LOADS[1], seed=2),
            synth(OTHER, LOADS[2], seed=3)]
    plain = identify(recs, nthread=1)
    allowed = identify(recs, nthread=1, allow_misfit=True)
    diag = allowed.primary.diagnostics
    assert allowed.ok and diag["misfit_rejected"]
    assert any(m.startswith("misfit allowed") for m in allowed.diagnostics["messages"])
    # the widening: the residual's scale where the joint lack of fit rejects, else the
    # largest sqrt(D / q) of the nested tests that reject
    t = verdicts(allowed)
    if t["lack_of_fit"]["rejected"]:
        lof = diag["lack_of_fit"]
        want = math.sqrt(lof["statistic"] / lof["null_mean"])
    else:
        want = math.sqrt(max(diag[n]["F"] for n in ("joint_vs_free", "shared_beta")
                             if t[n]["rejected"]))
    assert diag["misfit_interval_factor"] == pytest.approx(want, rel=1e-12)
    assert not plain.ok


def _variant(nl, seconds=16.0, noise=0.02):
    recs = []
    for i, ld in enumerate(LOADS):
        cond = response_condition(PLANTARIS, ld, duration_s=seconds, seed=30 + i,
                                  name=f"ke{i}", nonlinearity=nl)
        rec = simulate([cond], engine="mujoco")[0]
        recs.append(as_input(add_noise(rec, noise, 30 + i)))
    return recs


@pytest.mark.slow
@pytest.mark.parametrize("nl", [Nonlinearity.from_paper_units(kp3=0.56),
                                Nonlinearity.from_paper_units(fv_vmax=100.0)],
                         ids=["kp3-0.56", "fv-vmax-100"])
def test_a_nonlinear_muscle_is_refused(nl):
    """The issue's cases: each passed the lack-of-fit test with intervals that miss; the
    nested tests see that the loads' rates do not move as one linear muscle's."""
    res = identify(_variant(nl), nthread=1)
    assert not res.ok
    assert any("not linear" in r for r in res.primary.diagnostics["adequacy"]["reasons"])


@pytest.mark.slow
def test_an_interleaved_channel_is_refused():
    """The audit's case: every other force sample zeroed gave G0 at half its value with a
    confident interval (the damage sits at 500 Hz, outside the fitted band)."""
    recs = [synth(OTHER, ld, seed=40 + i, noise=0.01) for i, ld in enumerate(LOADS[:2])]
    g = recs[0].g_N.copy()
    g[1::2] = 0.0
    bad = replace(recs[0], g_N=g)
    res = identify([bad, recs[1]], nthread=1)
    assert not res.ok
    assert any("mirror of the response" in m for m in res.diagnostics["messages"])
    assert identify(recs, nthread=1).ok              # the same pair undamaged answers


def test_mirror_check_passes_point_sampled_and_block_mean_forces():
    """A noise-free point-sampled record (its response reaches the Nyquist frequency) and a
    rig recording (block means) are not mirrors."""
    from rig.identify.adequacy.damage import mirrored
    assert mirrored(synth(OTHER, LOADS[0], seed=1, noise=0.0, seconds=8.0).g_N) is None
    cond = response_condition(OTHER, LOADS[1], duration_s=4.0, seed=2)
    assert mirrored(simulate([cond], engine="lti")[0].g_N) is None


@pytest.mark.parametrize("phi", [0.9, -0.5])
def test_mirror_check_passes_coloured_noise(phi):
    """AR(1) noise (red, phi 0.9; mildly blue, phi -0.5: 4 times the white level at the
    Nyquist frequency) at 20 % of the force is noise, not a mirror. (Strongly blue noise,
    phi -0.9, is refused: 44 times its mid-band power there; a known limit, docs.)"""
    from scipy.signal import lfilter

    from rig.identify.adequacy.damage import mirrored
    rec = synth(OTHER, LOADS[0], seed=3, noise=0.0, seconds=16.0)
    rng = np.random.default_rng(5)
    e = lfilter([1.0], [1.0, -phi], rng.standard_normal(rec.g_N.size))
    g = rec.g_N + 0.2 * np.std(rec.g_N) * e / np.std(e)
    assert mirrored(g) is None

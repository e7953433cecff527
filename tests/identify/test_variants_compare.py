"""rig.identify.variants: the pieces of the model comparison (fast), golden values by hand."""

import math

import pytest
from scipy import stats

from rig.errors import ParameterError
from rig.identify.variants import VARIANT_NAMES, parse_variants
from rig.identify.variants.compare import _lr_p, _pick
from rig.identify.variants.result import ModelRow
from rig.identify.variants.scales import peak_active_state
from rig.identify.variants.strengths import VARIANTS, Scales
from rig.model.params import Muscle


def test_parse_variants_takes_cli_and_field_names_in_order():
    assert parse_variants("act-max, kp3,fv_vmax") == ("act-max", "kp3", "fv-vmax")
    assert parse_variants(["B2"]) == ("B2",)


@pytest.mark.parametrize("text, says", [("kp3,foo", "'foo'"), ("kp3,kp3", "twice"),
                                        ("", "empty"), ("friction", "'friction'")])
def test_parse_variants_refuses_naming_the_option_and_the_allowed(text, says):
    with pytest.raises(ParameterError) as e:
        parse_variants(text, option="--variants")
    msg = str(e.value)
    assert "--variants" in msg and says in msg
    if "twice" not in says:
        assert all(n in msg for n in VARIANT_NAMES)


def test_peak_active_state_by_hand():
    # stimuli at 0, 0.1, 0.1 s with beta 10/s: a = exp(-1) + 2 just after 0.1 s
    assert peak_active_state([0.0, 0.1, 0.1], 10.0) == pytest.approx(2 + math.exp(-1.0),
                                                                     rel=1e-12)  # round-off
    assert peak_active_state([0.0, 5.0], 10.0) == pytest.approx(1.0 + math.exp(-50.0),
                                                                rel=1e-12)       # round-off


def test_strengths_map_z_to_the_fields():
    m = Muscle(ki=5000.0, kp=2000.0, B=90.0, C=10.0, beta=40.0)
    sc = Scales(x1=1e-3, x2=2e-3, v1=0.05, a=4.0)
    kp3 = VARIANTS["kp3"]
    u = kp3.unit_si(m, sc)
    assert u == pytest.approx(2000.0 / 1e-6, rel=1e-12)            # kp / X1^2, round-off
    assert kp3.value_si(0.5, u) == pytest.approx(1e9, rel=1e-12)    # round-off
    fv = VARIANTS["fv-vmax"]
    assert fv.value_si(0.0, 0.05) == math.inf and fv.value_si(0.5, 0.05) == pytest.approx(0.1)
    am = VARIANTS["act-max"]
    assert am.value_si(0.0, 4.0) == 4.0 and am.value_si(0.25, 4.0) == 3.0
    assert am.boundary and fv.boundary and not kp3.boundary


def test_likelihood_ratio_p_interior_and_on_the_bound():
    lr = float(stats.chi2.isf(0.1, 1))                     # 2.7055...: p 0.1 for chi2_1
    assert _lr_p(VARIANTS["kp3"], lr) == pytest.approx(0.1, rel=1e-9)       # round-off
    # chi-bar-squared 1/2 chi2_0 + 1/2 chi2_1: half of it
    assert _lr_p(VARIANTS["act-max"], lr) == pytest.approx(0.05, rel=1e-9)  # round-off
    assert _lr_p(VARIANTS["fv-vmax"], 0.0) == 1.0


def _row(model, refused=None, lr_p=None, bic=0.0):
    return ModelRow(model, {}, 0.5, refused, -bic / 2, 5, bic, bic,
                    None if lr_p is None else 30.0, lr_p)


def test_pick_rule():
    lin = _row("linear", bic=100.0)
    # a variant that rejects the linear model and is accepted: the smallest BIC of those
    p, _, ok = _pick([lin, _row("kp3", lr_p=1e-6, bic=80.0), _row("B2", lr_p=1e-7, bic=90.0)],
                     0.005)
    assert (p, ok) == ("kp3", True)
    # a refused variant is never picked however good its BIC
    p, _, ok = _pick([lin, _row("kp3", "does not fit", 1e-9, 10.0)], 0.005)
    assert (p, ok) == ("linear", True)
    # no test rejects: linear
    assert _pick([lin, _row("kp3", lr_p=0.2, bic=99.0)], 0.005)[0] == "linear"
    # identify refuses linear, the variant rejects it and fits: the variant
    p, _, ok = _pick([_row("linear", "one beta", bic=100.0), _row("kp3", lr_p=1e-4, bic=9.0)],
                     0.005)
    assert (p, ok) == ("kp3", True)
    # every model refused: not ok, and the verdict says so
    p, v, ok = _pick([_row("linear", "one beta", bic=100.0),
                      _row("kp3", "does not fit", 1e-9, 90.0)], 0.005)
    assert (p, ok) == ("kp3", False) and "every model is refused" in v


def test_the_json_has_no_wall_times_same_inputs_same_json():
    from rig.identify.variants import ModelComparison
    c = ModelComparison((_row("linear", bic=1.0),), "linear", "linear: ...", True, 0.01,
                        identify=None, cost={"identify_s": 0.3, "linear": {
                            "wall_s": 1.5, "refit_s": 0.2, "evaluations": 40},
                            "noise_measured_on": "linear", "total_s": 2.0})
    d = c.to_dict()
    assert d["evaluations"] == {"linear": 40} and d["noise_measured_on"] == "linear"
    assert "_s'" not in repr(d) and "wall" not in repr(d)


def test_the_document_is_identifys_json_with_the_comparison():
    # what `rig identify --variants --json` prints, from Python: identify's own JSON with
    # model_comparison added (the CLI and the report write this one dict)
    from rig.identify.variants import ModelComparison

    class Answer:
        def to_dict(self):
            return {"ok": True, "parameters": {}, "diagnostics": {}}

    c = ModelComparison(models=(), picked="linear", verdict="linear: no variant", ok=True,
                        alpha=0.05, identify=Answer())
    d = c.document()
    assert d == {**Answer().to_dict(), "model_comparison": c.to_dict()}


def test_a_linear_trial_is_mujocos_run_to_round_off():
    """Problem runs a linear trial on the lti map: MuJoCo's own run of it, to round-off."""
    import numpy as np

    import rig
    from rig.identify.api import as_input
    from rig.identify.prepare import analyse
    from rig.identify.variants import problem as pb
    muscle = Muscle.from_paper_units(ki=300, kp=80, B=4, C=600, beta=25)
    recs = [rig.response(muscle, rig.Load.from_paper_units(ke=ke), duration_s=0.5, seed=9 + i,
                         noise_fraction=0.02, engine="lti").recording for i, ke in enumerate((30.0, math.inf))]
    analyses = [analyse(i, as_input(r), ("freq",), "auto", 500.0, 0) for i, r in enumerate(recs)]
    trials = [(muscle.replace(kp=1.1 * muscle.kp), None)]
    for fine in (False, True):
        lti = pb.Problem(analyses, [0.0, 0.0], nthread=1).forces(trials, fine=fine)
        ran = pb.Problem(analyses, [0.0, 0.0], nthread=1)
        ran._simulate = lambda conds, nls: pb.simulate_mujoco(conds, nthread=1)
        mj = ran.forces(trials, fine=fine)
        for a, b in zip(lti, mj):
            for ga, gb in zip(a, b):
                # the same update (rig.engines.lti is its exact map): round-off of the force
                np.testing.assert_allclose(ga, gb, rtol=0, atol=1e-12 * np.abs(gb).max())


def test_a_delay_offset_as_a_phase_is_the_simulation_with_the_stimuli_moved():
    """Problem.residual's shifts (the fitted delay offsets) against a Problem whose stimuli
    are moved by the same delay and simulated: 40 us, two steps of the fine model."""
    import numpy as np

    import rig
    from rig.identify.api import as_input
    from rig.identify.prepare import analyse
    from rig.identify.variants import problem as pb
    muscle = Muscle.from_paper_units(ki=300, kp=80, B=4, C=600, beta=25)
    recs = [rig.response(muscle, rig.Load.from_paper_units(ke=ke), duration_s=2.0, seed=9 + i,
                         noise_fraction=0.02, engine="lti").recording
            for i, ke in enumerate((30.0, math.inf))]
    analyses = [analyse(i, as_input(r), ("freq",), "auto", 500.0, 0) for i, r in enumerate(recs)]
    trial = (muscle, None)
    sh = 4e-5
    phased = pb.Problem(analyses, [0.0, 0.0], nthread=1, delay_free=True)
    moved = pb.Problem(analyses, [sh, sh], nthread=1)
    r = []
    for prob, shifts in ((phased, [sh, sh]), (moved, None)):
        prob.set_defect(*trial)
        g = prob.forces([trial], fine=False)[0]
        r.append(prob.residual(g, shifts=shifts) / math.sqrt(prob.parts[0].mu0))
    assert phased.n_shifts == 2 and moved.n_shifts == 0
    # the residual moves by many noise units with the delay ...
    still = pb.Problem(analyses, [0.0, 0.0], nthread=1)
    still.set_defect(*trial)
    r0 = still.residual(still.forces([trial])[0]) / math.sqrt(still.parts[0].mu0)
    assert np.linalg.norm(r[1] - r0) > 3.0
    # ... and the phase follows the simulation to within 15 % of that move: measured 9.6 %
    # here, where the band runs to the 1 kHz samples' Nyquist and each stimulus's onset is a
    # kink the samples do not resolve (0.7 % on the docs' act-max cell, band to 150 Hz)
    assert np.linalg.norm(r[0] - r[1]) < 0.15 * np.linalg.norm(r[1] - r0)

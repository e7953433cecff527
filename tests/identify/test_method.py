"""rig.identify.answer: one method's answer from the per-recording analyses.

The answer is a function of its inputs: computing it twice from the same
analyses gives the same dictionary, and the analyses (frozen) are left as they
were (the mass load's reweighted preparation is a new object, not written back).
"""

import json

import pytest

from rig import Load, Muscle
from rig.identify import identify, synthetic_recording
from rig.identify.answer import method_result, verdict
from rig.identify.joint_answer import joint_answer

M = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
TABLE1 = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)


@pytest.mark.slow
def test_method_result_leaves_its_inputs_alone():
    recs = [synthetic_recording(TABLE1, ld, duration_s=16, seed=30 + i, noise_fraction=0.01)
            for i, ld in enumerate([Load.from_paper_units(ke=66, M=300), Load.isometric()])]
    res = identify(recs)
    assert res.ok
    before = [(a.preps["freq"], a.preps["freq"].scale.copy()) for a in res.analyses]
    again = method_result("freq", list(res.analyses), {}, True, 0)
    for a, (pr, scale) in zip(res.analyses, before):
        assert a.preps["freq"] is pr
        assert (a.preps["freq"].scale == scale).all()
    # identify adds step_error after the method's answer (rig.identify.stepped): not
    # method_result's
    d = res.methods["freq"].to_dict()
    assert d["diagnostics"].pop("step_error")["corrected"] is False
    assert json.dumps(again.to_dict()) == json.dumps(d)


def test_one_load_has_no_joint_fit_and_says_why():
    rec = synthetic_recording(M, Load.from_paper_units(ke=30), duration_s=8, seed=3,
                              noise_fraction=0.05)
    res = identify([rec])
    ans = joint_answer("freq", list(res.analyses), {}, True)
    assert ans.joint is None and "one load" in ans.reason
    # no joint fit is not a failure: the rates and G0 are still an answer
    ok, params = verdict("freq", list(res.analyses), ans, {}, [])
    assert ok and params == {}

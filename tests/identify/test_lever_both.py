"""``method="both"`` on lever recordings: the frequency method beside the time method's answer.

Golden values: the parameters that made the data (tests/identify/lever_data.py, the
closed form with x imposed plus white noise, stimuli and delay as drawn).
"""

import pytest

import rig
from rig.cli import main

from lever_data import lever_input

PLANTARIS = rig.preset("plantaris")


@pytest.mark.slow
def test_both_keeps_the_time_answer_and_checks_it_with_the_frequency_method():
    rec = lever_input(PLANTARIS, duration_s=8.0, rate_hz=10.0, delay_s=3e-3, noise=0.02,
                      seed=4)
    res = rig.identify([rec], method="both")
    assert res.ok and set(res.methods) == {"time", "freq"}
    assert res.primary is res.methods["time"]          # the answer is the time method's
    for n in ("ki", "kp", "B", "C", "beta"):
        assert res.parameters[n].value == res.methods["time"].parameters[n].value
        lo, hi = res.methods["freq"].parameters[n].ci95
        # an honest 95 % interval of the freq method holds the truth at this seed (its
        # coverage: docs/data/lever_freq_coverage.json)
        assert lo <= getattr(PLANTARIS, n) <= hi, n
    check = res.to_dict()["diagnostics"]["lever_freq"]
    assert check["ok"] and set(check["time_value_in_freq_interval"]) >= {"ki", "beta"}
    only_time = rig.identify([rec], method="time")
    assert set(only_time.methods) == {"time"}
    assert only_time.parameters["ki"].value == res.parameters["ki"].value


def test_the_text_counts_a_lever_results_recordings(tmp_path, capsys):
    from rig.io.ddf import write_ddf
    import numpy as np
    from lever_data import lever_arrays
    t, x, f, stim = lever_arrays(PLANTARIS, duration_s=1.0, rate_hz=0.0, noise=0.02)
    path = write_ddf(tmp_path / "passive.ddf", sample_frequency_hz=2000.0, length_m=x + 1e-3,
                     force_N=f, stimulus=np.zeros(t.size, int))
    main(["identify", str(path), "--quiet", "--out", str(tmp_path / "out")])
    assert "(lever-time, 1 recording(s))" in capsys.readouterr().out
    # the report draws the model over the recording (the result's own plot)
    assert (tmp_path / "out" / "recording_0.png").stat().st_size > 0
    assert "recording_0.png" in (tmp_path / "out" / "report.md").read_text()

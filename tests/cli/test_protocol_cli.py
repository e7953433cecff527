"""``rig protocol NAME``: each protocol from the command line is the library's call (issue 22).

The command parses its options (mm, Hz, s, %, comma lists) into
``rig.protocols.<NAME>``'s keyword arguments and prints the result's
``to_dict()``: here the library is called with the same program written by
hand in SI (0.5 mm = 5e-4 m, ...), so a wrong unit in the command shows as a
different number. Refusals are exit 2 with the flag as typed; ``--json`` is
one line; ``--out`` writes protocol.json, protocol.png and the recording.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import rig
from rig.cli import main
from rig.io.jsonable import jsonable
from rig.io.recording import Recording
from rig.model.nonlinearity import Nonlinearity
from rig.protocols import force_frequency, tetanus, workloop
from conftest import refused

PLANTARIS = rig.preset("plantaris")
#: A short work loop: 2 cycles of a 0.5 mm sine at 28 Hz, 3 pulses at 300 Hz from 10 %.
WORKLOOP = ("protocol", "workloop", "--cycle-frequency", "28", "--amplitude", "0.5",
            "--cycles", "2", "--phase", "10%", "--stim-rate", "300", "--pulses", "3")
WORKLOOP_SI = dict(cycle_frequency_hz=28.0, amplitude_m=5e-4, cycles=2, phase_pct=10.0,
                   stim_rate_hz=300.0, pulses=3)
#: A short tetanus: the lab's 275 Hz for 0.081 s (22 pulses), 0.1 s of tail.
TETANUS = ("protocol", "tetanus", "--rate", "275", "--train-duration", "0.081",
           "--tail", "0.1", "--rising", "20%,80%", "--relaxing", "80%,50%")
#: A short force-frequency curve: two rates, 0.05 s trains, 0.05 s tails.
FORCE_FREQUENCY = ("protocol", "force-frequency", "--rates", "40Hz,100",
                   "--train-duration", "0.05", "--tail", "0.05")


def cli_json(capsys, *argv) -> dict:
    assert main([*argv, "--json", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and out.endswith("\n")        # one JSON line
    return json.loads(out)


def as_json(d: dict) -> dict:
    """As the command writes it: JSON has no infinity (null, rig.io.jsonable)."""
    return json.loads(json.dumps(jsonable(d), allow_nan=False))


def library_part(cli: dict, library: dict) -> None:
    """The command's document holds the library's to_dict() key for key, value for value."""
    for key, value in as_json(library).items():
        assert cli[key] == value, key


def test_workloop_json_is_the_library_call(capsys):
    d = cli_json(capsys, *WORKLOOP)
    library_part(d, workloop(PLANTARIS, **WORKLOOP_SI).to_dict())
    assert d["format_version"] == 1 and d["protocol"] == "workloop"
    assert [sorted(c) for c in d["cycles"]] == [sorted(["cycle", "start_s", "end_s", "work_J",
                                                        "net_power_W"])] * 2
    assert [c["cycle"] for c in d["cycles"]] == [1, 2]
    assert sorted(d["reference"]["cycles"][0]) == ["cycle", "work_J"]
    assert d["amplitude_mm"] == 0.5 and d["pulses"] == 3
    assert d["muscle_si"] == PLANTARIS.to_si()


def test_workloop_units_with_suffixes_are_the_same_program(capsys):
    bare = cli_json(capsys, *WORKLOOP)
    si = ("protocol", "workloop", "--cycle-frequency", "28Hz", "--amplitude", "5e-4m",
          "--cycles", "2", "--stim-offset", f"{0.1 / 28!r}s", "--stim-rate", "300/s",
          "--pulses", "3")
    suffixed = cli_json(capsys, *si)
    # the offset 0.1/28 s is the phase 10 % of a 28 Hz cycle, up to its rounding in s
    assert suffixed["stim_offsets_s"] == pytest.approx(bare["stim_offsets_s"], rel=1e-12)
    assert [c["work_J"] for c in suffixed["cycles"]] == [c["work_J"] for c in bare["cycles"]]


def test_passive_workloop_has_no_train(capsys):
    d = cli_json(capsys, "protocol", "workloop", "--cycle-frequency", "50", "--amplitude", "0.2",
                 "--cycles", "1")
    library_part(d, workloop(PLANTARIS, cycle_frequency_hz=50.0, amplitude_m=2e-4,
                             cycles=1).to_dict())
    assert d["pulses"] == 0 and d["stim_rate_hz"] is None


def test_tetanus_json_is_the_library_call(capsys):
    d = cli_json(capsys, *TETANUS)
    lib = tetanus(PLANTARIS, rate_hz=275.0, train_duration_s=0.081, tail_s=0.1,
                  rising=(20.0, 80.0), relaxing=(80.0, 50.0))
    library_part(d, lib.to_dict())
    assert d["pulses"] == 22                           # the lab's rule: floor(275 * 0.081)
    tm = d["isometric_timing"]
    assert sorted(tm) == sorted(["time_stim_s", "force_stim_mN", "time_peak_s",
                                 "force_peak_mN", "rising", "relaxing"])
    assert [p["percent"] for p in tm["rising"]] == [20.0, 80.0]
    assert [p["percent"] for p in tm["relaxing"]] == [80.0, 50.0]
    assert sorted(tm["rising"][0]) == ["force_mN", "percent", "time_s"]


def test_force_frequency_json_is_the_library_call(capsys):
    d = cli_json(capsys, *FORCE_FREQUENCY)
    lib = force_frequency(PLANTARIS, rates_hz=[40.0, 100.0], train_duration_s=0.05, tail_s=0.05)
    library_part(d, lib.to_dict())
    assert [sorted(r) for r in d["rows"]] == [["peak_force_mN", "plateau_force_mN",
                                               "rate_hz"]] * 2
    assert [r["rate_hz"] for r in d["rows"]] == [40.0, 100.0]
    # two rates cannot hold a 4-parameter sigmoid: none, and the reason
    assert d["sigmoid"] is None and "at least 5" in d["sigmoid_reason"]


def test_variants_reach_the_library(capsys):
    d = cli_json(capsys, "protocol", "workloop", "--cycle-frequency", "50", "--amplitude",
                 "0.2", "--cycles", "1", "--kp3", "100")
    nl = Nonlinearity.parse({"kp3": "100"})
    library_part(d, workloop(PLANTARIS, cycle_frequency_hz=50.0, amplitude_m=2e-4, cycles=1,
                             nonlinearity=nl).to_dict())
    assert d["nonlinearity"]["active"] == ["kp3"] and d["reference"] is None


def test_text_line_names_the_result(capsys):
    assert main([*WORKLOOP, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("workloop, 28 Hz, amplitude 0.5 mm, 2 cycles") and "closed form" in out


@pytest.mark.parametrize("argv, start, words", [
    (("workloop", "--amplitude", "30"), "--amplitude = '30'", ("20 mm",)),
    (("workloop", "--amplitude", "1kg"), "--amplitude = '1kg'", ("mm",)),
    (("workloop", "--phase", "120%", "--stim-rate", "300", "--pulses", "3"), "--phase = 120 %",
     ("< 100 %",)),
    (("workloop", "--phase", "10", "--stim-rate", "300", "--pulses", "3"), "--phase = '10'",
     ("percent sign",)),
    (("workloop", "--cycle-frequency", "10", "--stim-offset", "0.2", "--stim-rate", "300",
      "--pulses", "3"), "--stim-offset = 0.2 s", ("beyond the cycle", "0.1 s")),
    (("workloop", "--phase", "10%", "--stim-rate", "60000", "--pulses", "2"),
     "--stim-rate = 60000 Hz", ("50000 Hz",)),
    (("workloop", "--phase", "10%", "--pulses", "3"), "--pulses = 3", ("--stim-rate",)),
    (("workloop", "--phase", "90%", "--stim-rate", "100", "--pulses", "3"), "--phase = 90 %",
     ("beyond", "--pulses", "--stim-rate")),
    (("workloop", "--cycles", "0"), "--cycles = '0'", (">= 1",)),
    (("workloop", "--friction", "1"), "--friction", ("lever",)),
    (("tetanus", "--rate", "0"), "--rate = '0'", ("> 0 Hz",)),
    (("tetanus", "--rate", "100000"), "--rate = 100000 Hz", ("50000 Hz",)),
    (("tetanus", "--rising", "90%,10%"), "--rising = [90.0, 10.0] %", ("increasing",)),
    (("tetanus", "--rate", "3", "--train-duration", "0.1"), "--rate = 3 Hz",
     ("--train-duration", "0 pulses")),
    (("force-frequency", "--rates", "50,20"), "--rates = [50.0, 20.0] Hz", ("increasing",)),
    (("force-frequency", "--rates", ""), "--rates = ''", ("empty",)),
    (("force-frequency", "--rates", "10,,20"), "--rates = '10,,20'", ("empty",)),
    (("force-frequency", "--rates", "10,20", "--train-duration", "0.1"), "--rates = 10 Hz",
     ("--train-duration", ">= 20 Hz")),
    (("isovelocity", "--velocities", "10,-10"), "--velocities = '10,-10'", ("increasing",)),
    (("isovelocity", "--velocities", "-30000,0"), "--velocities = '-30000'", ("20 mm",)),
    (("isotonic", "--forces", "500,600"), "--forces = '500'", ("needs a unit",)),
    (("isotonic", "--forces", "50%,20mN"), "--forces = '50%,20mN'", ("mixes",)),
    (("isotonic", "--forces", "120%"), "--forces = '120%'", ("100%",)),
    (("isotonic", "--forces", "1000N"), "--forces = '1000N'", ("--release-time", "mN")),
    (("impedance", "--rms", "10"), "--rms = '10'", ("lever's range", "4.71405 mm")),
    (("impedance", "--band", "100,1"), "--band = '100,1'", ("increasing",)),
    (("impedance", "--duration", "2.5"), "--duration = 2.5 s", ("--period",)),
    (("impedance", "--active"), "--active", ("--rate",)),
])
def test_bad_input_is_refused_with_the_flag_as_typed(capsys, tmp_path, argv, start, words):
    out = tmp_path / "out"
    line = refused(capsys, "protocol", *argv, "--out", str(out))
    assert line.startswith(f"rig protocol {argv[0]}: error: {start}"), line
    assert all(w in line for w in words), line
    assert not out.exists()                     # refused before any output


@pytest.mark.parametrize("argv", [("workloop", "--rates", "10"),
                                  ("tetanus", "--cycles", "2"),
                                  ("workloop", "--engine", "lti")])
def test_another_protocols_option_is_refused(capsys, argv):
    line = refused(capsys, "protocol", *argv)
    assert "unrecognized arguments" in line and argv[1] in line


def test_isovelocity_json_is_the_library_call(capsys):
    from rig.protocols import isovelocity          # issue 22 part 2 (another module)
    d = cli_json(capsys, "protocol", "isovelocity", "--velocities", "-10,10mm/s", "--rate",
                 "200", "--train-duration", "0.1")
    lib = isovelocity(PLANTARIS, velocities_m_per_s=[-0.01, 0.01], rate_hz=200.0,
                      train_duration_s=0.1)
    library_part(d, lib.to_dict())
    assert [sorted(r) for r in d["rows"]] == [["force_mN", "velocity_mm_per_s"]] * 2
    assert [r["velocity_mm_per_s"] for r in d["rows"]] == [-10.0, 10.0]


@pytest.mark.parametrize("forces, key, values", [
    ("30%,60%", "fractions", [0.3, 0.6]),
    ("3000mN,6N", "forces_N", [3.0, 6.0]),
])
def test_isotonic_json_is_the_library_call(capsys, forces, key, values):
    from rig.protocols import isotonic
    d = cli_json(capsys, "protocol", "isotonic", "--forces", forces, "--rate", "200",
                 "--train-duration", "0.1", "--release-time", "0.08")
    lib = isotonic(PLANTARIS, **{key: values}, rate_hz=200.0, train_duration_s=0.1,
                   release_time_s=0.08)
    library_part(d, lib.to_dict())
    assert [sorted(r) for r in d["rows"]] == [["force_mN", "velocity_mm_per_s"]] * 2


def test_impedance_json_is_the_library_call(capsys):
    from rig.protocols import impedance
    d = cli_json(capsys, "protocol", "impedance", "--rms", "0.05", "--band", "2,50",
                 "--duration", "0.4", "--period", "0.2", "--rate", "20", "--seed", "3")
    lib = impedance(PLANTARIS, rms_m=5e-5, band_hz=(2.0, 50.0), duration_s=0.4, period_s=0.2,
                    rate_hz=20.0, seed=3)
    library_part(d, lib.to_dict())
    assert {"frequency_hz", "gain_mN_per_mm", "phase_deg", "coherence"} <= set(d["rows"][0])
    assert d["seed"] == 3 and d["stimulus"] == "poisson"


@pytest.mark.parametrize("name", ["workloop", "tetanus", "force-frequency", "isovelocity",
                                  "isotonic", "impedance"])
def test_every_help_page_renders(capsys, name):
    # argparse formats help strings with %: a stray percent sign (a default 20%) breaks it
    with pytest.raises(SystemExit) as exc:
        main(["protocol", name, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: rig protocol {name}") and "--out" in text


def test_a_protocol_the_library_lacks_is_refused(capsys, monkeypatch):
    import rig.protocols
    monkeypatch.delattr(rig.protocols, "impedance")
    line = refused(capsys, "protocol", "impedance")
    assert "rig protocol impedance is not yet built" in line and "workloop" in line


@pytest.mark.slow
def test_workloop_writes_its_files_and_recording(capsys, tmp_path):
    out = tmp_path / "wl"
    d = cli_json(capsys, *WORKLOOP, "--out", str(out))
    names = ["protocol.json", "protocol.png", "protocol.npz"]
    assert d["files"] == [str(out / n) for n in names]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    doc = json.loads((out / "protocol.json").read_text())
    assert doc["cycles"] == d["cycles"] and doc["provenance"]["argv"][:3] == \
        ["rig", "protocol", "workloop"]
    lib = workloop(PLANTARIS, **WORKLOOP_SI)
    rec = Recording.load(out / "protocol.npz")
    assert np.array_equal(rec.x_m, lib.x_m) and np.array_equal(rec.g_N, lib.force_N)
    assert rec.meta["lever"]["program"]["amplitude_m"] == 5e-4
    assert (out / "protocol.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_isometric_protocols_write_their_recordings_as_csv(capsys, tmp_path):
    out = tmp_path / "ff"
    d = cli_json(capsys, *FORCE_FREQUENCY, "--out", str(out), "--format", "csv")
    assert d["files"][2:] == [str(out / "protocol-40Hz.csv"), str(out / "protocol-100Hz.csv")]
    rec = Recording.load(out / "protocol-100Hz.csv")
    assert rec.meta["program"] == {"protocol": "force-frequency", "rate_hz": 100.0,
                                   "train_duration_s": 0.05, "pulses": 5, "mode": "isometric"}
    assert int(rec.stimulus_counts.sum()) == 5
    out2 = tmp_path / "tet"
    d = cli_json(capsys, *TETANUS, "--out", str(out2))
    rec = Recording.load(out2 / "protocol.npz")
    lib = tetanus(PLANTARIS, rate_hz=275.0, train_duration_s=0.081, tail_s=0.1)
    # NPZ holds the float64 samples themselves
    assert np.array_equal(rec.g_N, lib.force_N) and rec.meta["program"]["pulses"] == 22


@pytest.mark.slow
def test_tetanus_figure_with_a_set_point_not_reached(capsys, tmp_path):
    # 30 % of the peak is not reached within a 0.05 s tail: the table says null, the figure
    # leaves the point out (it was a TypeError in the figure)
    assert main(["protocol", "tetanus", "--rate", "275", "--train-duration", "0.081",
                 "--tail", "0.05", "--relaxing", "80%,30%", "--out", str(tmp_path / "t"),
                 "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    relax = d["isometric_timing"]["relaxing"]
    assert [r["percent"] for r in relax] == [80, 30] and relax[1]["time_s"] is None
    assert (tmp_path / "t" / "protocol.png").stat().st_size > 0


@pytest.mark.slow
def test_lever_protocols_write_their_runs_as_recordings(capsys, tmp_path):
    from rig.protocols import impedance, isotonic, isovelocity
    out = tmp_path / "iv"
    d = cli_json(capsys, "protocol", "isovelocity", "--velocities", "-10,10", "--rate", "200",
                 "--train-duration", "0.1", "--out", str(out), "--format", "csv")
    assert d["files"][2:] == [str(out / "protocol-ramp1.csv"), str(out / "protocol-ramp2.csv")]
    lib = isovelocity(PLANTARIS, velocities_m_per_s=[-0.01, 0.01], rate_hz=200.0,
                      train_duration_s=0.1)
    rec = Recording.load(out / "protocol-ramp1.csv")
    assert rec.meta["lever"]["program"]["velocity_m_per_s"] == -0.01
    # CSV writes each float with repr: the samples come back exactly
    assert np.array_equal(rec.x_m, lib.runs[0].x_m) and np.array_equal(rec.g_N,
                                                                       lib.runs[0].force_N)
    out = tmp_path / "it"
    cli_json(capsys, "protocol", "isotonic", "--forces", "30%,60%", "--rate", "200",
             "--train-duration", "0.1", "--release-time", "0.08", "--out", str(out))
    lib = isotonic(PLANTARIS, fractions=[0.3, 0.6], rate_hz=200.0, train_duration_s=0.1,
                   release_time_s=0.08)
    rec = Recording.load(out / "protocol-clamp2.npz")
    assert np.array_equal(rec.x_m, lib.runs[1].x_m) and rec.meta["lever"]["release_step"] == 4000
    # 200 Hz from t = 0 in a record of 4350 steps (0.087 s): pulses at k/200 < 0.087, k = 0..17,
    # the one on the release step (0.08 s, step 4000) included
    assert int(rec.stimulus_counts.sum()) == 18 and rec.stimulus_counts[4000] == 1
    out = tmp_path / "im"
    cli_json(capsys, "protocol", "impedance", "--rms", "0.05", "--band", "2,50", "--duration",
             "0.4", "--period", "0.2", "--out", str(out))
    lib = impedance(PLANTARIS, rms_m=5e-5, band_hz=(2.0, 50.0), duration_s=0.4, period_s=0.2)
    rec = Recording.load(out / "protocol.npz")
    assert np.array_equal(rec.x_m, lib.run.x_m) and rec.meta["lever"]["program"]["rms_mm"] == 0.05


def test_out_of_memory_advice_names_the_protocols_options(monkeypatch, capsys):
    import rig.cli.protocol as protocol_cli

    def no_memory(**kwargs):
        raise MemoryError()

    monkeypatch.setattr(protocol_cli, "library_function", lambda name: no_memory)
    assert main([*WORKLOOP, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "out of memory" in err and "--dt" in err and "--duration" not in err


def test_divergence_is_exit_3_and_leaves_nothing(monkeypatch, capsys, tmp_path):
    import rig.cli.protocol as protocol_cli
    from rig.errors import DivergenceError

    def diverges(**kwargs):
        raise DivergenceError("the lever's run diverged at step 7")

    monkeypatch.setattr(protocol_cli, "library_function", lambda name: diverges)
    out = tmp_path / "out"
    assert main([*WORKLOOP, "--out", str(out), "--quiet"]) == 3
    assert "engine instability" in capsys.readouterr().err
    assert not out.exists()                     # all or nothing: the folder it made is gone

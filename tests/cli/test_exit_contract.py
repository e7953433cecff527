"""Exit codes and refusals found by the reviews of issue 13 (section 6, outside identify).

Each case failed before: a failed reproduction check exited 0; a structurally wrong,
empty, future or other-engine regress baseline was accepted or found only after the
run; ``--noise 0`` was accepted while ``0.0%`` was refused; noise was shared between
loads; out-of-memory advice named options the command does not take.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rig.cli import main
from rig.model.params import Load, preset
from rig.workflows.experiments import add_noise, noise_seed_sequence

BASELINE = "tests/baselines/regress-mujoco-4.0.1.json"


@pytest.mark.slow
def test_reproduce_exits_1_when_a_check_fails(tmp_path, monkeypatch, capsys):
    from rig.workflows.reproduce import analysis

    real = analysis.checks

    def one_failed(res):
        out = real(res)
        first = next(iter(out))
        out[first] = {**out[first], "passed": False}
        return out

    monkeypatch.setattr(analysis, "checks", one_failed)
    rc = main(["reproduce", "--quick", "--engine", "lti", "--out", str(tmp_path / "r"),
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "check failed" in err
    res = json.loads((tmp_path / "r" / "results.json").read_text())
    assert res["all_passed"] is False          # the outputs say so too


@pytest.mark.parametrize("content, words", [
    ("[]", "not a baseline"),
    ('{"cells": []}', "no cells"),
    ('{"format_version": 99, "cells": [{}]}', "format_version = 99"),
    ('{"cells": [{"case": 1}]}', "cells[0].case"),
    ('{"cells": [{"case": "a"}]}', "has no 'integrator'"),
])
def test_regress_refuses_a_bad_baseline_before_the_run(tmp_path, monkeypatch, capsys,
                                                       content, words):
    import rig.workflows.regress as wr

    def never(**kw):
        raise AssertionError("the run started before the baseline was checked")

    monkeypatch.setattr(wr, "run_regress", never)
    f = tmp_path / "b.json"
    f.write_text(content)
    assert main(["regress", "--quick", "--baseline", str(f), "--quiet"]) == 2
    assert words in capsys.readouterr().err


def test_regress_refuses_a_baseline_of_another_engine(monkeypatch, capsys):
    import rig.workflows.regress as wr
    monkeypatch.setattr(wr, "run_regress", lambda **kw: (_ for _ in ()).throw(AssertionError))
    assert main(["regress", "--quick", "--engine", "lti", "--baseline", BASELINE,
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "engine 'mujoco'" in err and "'lti'" in err


def test_the_committed_baseline_is_a_valid_baseline():
    from rig.output.regress_report import load_baseline
    d = load_baseline(BASELINE, engine="mujoco")
    assert len(d["cells"]) > 100


@pytest.mark.parametrize("value, rc", [("0", 2), ("0%", 0), ("0.0%", 0), ("0e0%", 0),
                                       ("5", 2), ("-1%", 2), ("101%", 2), ("5%", 0)])
def test_noise_follows_one_percent_rule(value, rc, capsys):
    args = ["response", "--duration", "4", "--dt", "1e-4", "--max-error", "100%", "--engine",
            "lti", "--noise", value, "--json", "--quiet"]
    assert main(args) == rc, capsys.readouterr().err
    if rc == 2:
        err = capsys.readouterr().err
        assert "--noise" in err and repr(value) in err and "allowed" in err


def _noise(load: Load, seed: int, muscle=None, noise_seed=None) -> np.ndarray:
    """The noise add_noise puts on a (zero-free) synthetic recording, divided by its sd."""
    from rig.io.recording import Recording
    n = 4000
    t = np.arange(n) * 1e-3
    g = np.sin(2 * np.pi * 3 * t)
    rec = Recording(time_s=t, g_N=g, f_N=g, x_m=np.zeros(n), x1_m=np.zeros(n),
                    active_N=np.zeros(n), stimulus_counts=np.zeros(n, dtype=np.int64),
                    stimulus_times_s=np.array([t[-1]]), muscle=muscle or preset("plantaris"),
                    load=load, meta={"average_steps": 1, "dt_s": 1e-3})
    noisy = add_noise(rec, 0.05, seed, noise_seed=noise_seed)
    return (noisy.g_N - g) / noisy.meta["noise_sd_N"]


def test_noise_is_independent_across_loads_and_common_across_muscles():
    ke20, iso = Load.from_paper_units(ke=20), Load.isometric()
    a, b = _noise(ke20, 7), _noise(iso, 7)
    # 4000 independent N(0,1) pairs: |r| < 4.5/sqrt(4000) = 0.071 at 4.5 sigma
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.071
    # the same seed and load under another muscle: the same stream (common random numbers)
    other = preset("plantaris").replace(ki=500 * 9.80665, beta=20.0)   # 500 g/mm in N/m
    assert np.array_equal(_noise(ke20, 7), _noise(ke20, 7, muscle=other))
    # --noise-seed: one stream whatever the load, and recorded
    assert np.array_equal(_noise(ke20, 7, noise_seed=3), _noise(iso, 99, noise_seed=3))
    assert noise_seed_sequence(7, ke20).entropy != noise_seed_sequence(8, ke20).entropy


@pytest.mark.slow
def test_cli_noise_streams_of_two_loads_are_uncorrelated(tmp_path):
    """The reviewers' case: rig response --ke 20 / --ke inf with one --seed."""
    from rig.io.recording import Recording
    recs = {}
    for ke in ("20", "inf"):
        for noise in ("0%", "5%"):
            out = tmp_path / f"{ke}-{noise[0]}"
            assert main(["response", "--ke", ke, "--seed", "7", "--noise", noise, "--duration",
                         "8", "--dt", "1e-4", "--max-error", "100%", "--engine", "lti",
                         "--out", str(out), "--quiet"]) == 0
            recs[ke, noise] = Recording.load(out / "response.npz")
    n20 = recs["20", "5%"].g_N - recs["20", "0%"].g_N
    niso = recs["inf", "5%"].g_N - recs["inf", "0%"].g_N
    r = np.corrcoef(n20, niso)[0, 1]
    # was 1.000000; ~10^4 samples: |r| < 0.05 is > 5 sigma from shared noise's 1
    assert abs(r) < 0.05


@pytest.mark.parametrize("argv, bad", [(["identify", "x.npz"], "--duration"),
                                       (["regress", "--quick"], "--duration"),
                                       (["twitch"], "--f-max")])
def test_out_of_memory_advice_names_only_the_commands_options(monkeypatch, capsys, argv, bad):
    rc = _main_with_memory_error(argv, monkeypatch)
    err = capsys.readouterr().err
    assert rc == 2
    assert "out of memory" in err and bad not in err


def _main_with_memory_error(argv, monkeypatch):
    import rig.cli.app as app
    real = app.build_parser

    def parser_raising():
        p = real()
        for action in p._subparsers._group_actions:
            for sp in action.choices.values():
                sp.set_defaults(func=lambda args: (_ for _ in ()).throw(MemoryError()))
        return p

    monkeypatch.setattr(app, "build_parser", parser_raising)
    return app.main(argv)


def test_reproduce_auto_dt_tail_failure_does_not_advise_tail(tmp_path, capsys):
    rc = main(["reproduce", "--quick", "--dt", "auto", "--max-error", "100%", "--out",
               str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "--tail" not in err and "--dt" in err and "--max-error" in err

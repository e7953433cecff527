"""``rig identify``'s exits for what issue 13 found: no answer (exit 1, one line) where the
model does not fit or the input leads nowhere, never a traceback or a confident exit 0.

The rig recordings are ``rig response``'s (the lti engine: the exact map of MuJoCo's
update, so the rig's own discretisation error is in them) with 5 % noise, plantaris
under ke 20 g/mm and the isometric clamp, seeds 1 and 2, as in the issue.
"""

import errno
import json
from dataclasses import replace

import numpy as np
import pytest

from rig import Load, preset
from rig.cli import main
from rig.identify import synthetic_recording

from conftest import write_lab_csv

PLANTARIS = preset("plantaris")


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("pair")
    for name, ke, seed in (("ke20", "20", "1"), ("iso", "inf", "2")):
        assert main(["response", "--ke", ke, "--duration", "16", "--noise", "5%", "--seed", seed,
                     "--engine", "lti", "--out", str(d / name), "--quiet"]) == 0
    return [str(d / "ke20" / "response.npz"), str(d / "iso" / "response.npz")]


def _lines(err: str) -> list[str]:
    """stderr's lines less the readers' warnings (the lab CSVs here count their stimuli on
    a 1 kHz clock, which rig.io.labcsv warns about)."""
    return [ln for ln in err.strip().splitlines()
            if not (ln.startswith("warning: ") and "counted on samples" in ln)]


def one_line_exit(capsys, argv, code):
    """Run ``rig identify argv``: the exit code, and stderr is one line (returned)."""
    assert main(["identify", *argv, "--quiet"]) == code
    cap = capsys.readouterr()
    err = _lines(cap.err)
    assert len(err) == 1, err
    return err[0], cap.out


def lab_manifest(tmp_path, recs_loads):
    rows = []
    for i, (rec, ke) in enumerate(recs_loads):
        write_lab_csv(tmp_path / f"r{i}.csv", rec, t0_s=0.0, comment=None, fmt="%.12g")
        rows.append(f'[[recording]]\nfile = "r{i}.csv"\nke = "{ke}"\n')
    (tmp_path / "m.toml").write_text("\n".join(rows))
    return str(tmp_path / "m.toml")


@pytest.mark.slow
def test_good_recordings_answer_and_fit(pair, capsys):
    assert main(["identify", *pair, "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)["diagnostics"]
    assert d["lack_of_fit"]["p_value"] > 1e-3
    # rig recordings: the one message says the engine's step error was corrected
    assert all(m.startswith("the rig's step error") for m in d["messages"]), d["messages"]


@pytest.mark.slow
@pytest.mark.parametrize("fix", ["C=200"])     # beta=20 too: tests/identify/test_identify_checks.py
def test_a_wrongly_held_parameter_is_exit_1(pair, capsys, fix):
    """Before: ki 466-470 [+-1.5 %] (truth 220) with --fix C=200, messages empty, exit 0."""
    err, out = one_line_exit(capsys, [*pair, "--fix", fix, "--json"], 1)
    name = fix.split("=")[0]
    # the adequacy rule's first reason names the held value among the causes
    assert f"a held value ({name}) is" in err or "a held parameter" in err, err
    d = json.loads(out)
    assert d["diagnostics"]["lack_of_fit"]["p_value"] < 1e-3
    assert d["parameters"]["ki_g_per_mm"]["value"] is None
    # --allow-misfit: the fit, its intervals widened, and the message saying so
    assert main(["identify", *pair, "--fix", fix, "--allow-misfit", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert any("misfit allowed" in m for m in d["diagnostics"]["messages"])
    assert d["methods"]["freq"]["diagnostics"]["misfit_interval_factor"] > 2.0


@pytest.mark.slow
def test_a_clipped_transducer_is_exit_1(tmp_path, capsys):
    recs = [synthetic_recording(PLANTARIS, ld, duration_s=16, seed=i, noise_fraction=0.05)
            for i, ld in enumerate([Load.from_paper_units(ke=20), Load.isometric()])]
    clipped = recs[0].force_N.copy()
    np.minimum(clipped, 0.5 * clipped.max(), out=clipped)
    manifest = lab_manifest(tmp_path, [(replace(recs[0], force_N=clipped), "20"),
                                       (recs[1], "inf")])
    err, _ = one_line_exit(capsys, [manifest], 1)
    assert "clipped" in err


def test_a_noise_free_rig_response_is_exit_1(tmp_path, capsys):
    """The issue's rig response --ke 20 --duration 4 --dt 2.5e-4 --max-error 2%: rates 31.2
    and 8.61 1/s (truth 26.4, 13.05) with tight intervals and exit 0 before."""
    assert main(["response", "--ke", "20", "--duration", "4", "--dt", "2.5e-4",
                 "--max-error", "2%", "--out", str(tmp_path / "rx"), "--quiet"]) == 0
    capsys.readouterr()
    err, _ = one_line_exit(capsys, [str(tmp_path / "rx" / "response.npz")], 1)
    # one load: no joint fit for the stepped model; the reason says what the misfit is
    assert "no measurement noise: the residual is the engine's step error at dt 0.00025 s" in err


@pytest.mark.slow
@pytest.mark.parametrize("delay", ["999ms", "0.9999", "500ms", "700ms"])
def test_an_absurd_held_delay_is_exit_1(pair, capsys, delay):
    """Before: OverflowError (999ms, 0.9999) or exit 2 after the work (500ms)."""
    err, _ = one_line_exit(capsys, [*pair, "--delay", delay], 1)
    assert "could not give an answer" in err


def test_pure_noise_with_delay_0_is_exit_1(tmp_path, capsys):
    rng = np.random.default_rng(0)
    recs = [synthetic_recording(PLANTARIS, ld, duration_s=16, seed=i)
            for i, ld in enumerate([Load.from_paper_units(ke=20), Load.isometric()])]
    noise = [(replace(r, force_N=rng.standard_normal(r.n_samples)), ke)
             for r, ke in zip(recs, ("20", "inf"))]
    err, _ = one_line_exit(capsys, [lab_manifest(tmp_path, noise), "--delay", "0"], 1)
    assert "could not give an answer" in err


@pytest.mark.parametrize("method", ["freq", "sysid"])
def test_all_five_fixed_is_exit_2(tmp_path, capsys, method):
    rec = synthetic_recording(PLANTARIS, Load.isometric(), duration_s=4, seed=1,
                              noise_fraction=0.05)
    write_lab_csv(tmp_path / "iso.csv", rec, t0_s=0.0, comment=None, fmt="%.12g")
    fixes = [a for n, v in (("ki", 220), ("kp", 90), ("B", 4.1), ("C", 300), ("beta", 13.05))
             for a in ("--fix", f"{n}={v}")]
    err, _ = one_line_exit(capsys, [str(tmp_path / "iso.csv"), "--ke", "inf", *fixes,
                                    "--method", method, "--delay", "0"], 2)
    assert "all five" in err


@pytest.mark.slow
def test_sysid_on_one_load_says_no_answer(tmp_path, capsys):
    """Before: the summary said "answer" (the freq stage's verdict) and the exit was 1."""
    pytest.importorskip("mujoco.sysid")
    rec = synthetic_recording(PLANTARIS, Load.from_paper_units(ke=20), duration_s=2.0, seed=3,
                              noise_fraction=0.01)
    write_lab_csv(tmp_path / "one.csv", rec, t0_s=0.0, comment=None, fmt="%.12g")
    assert main(["identify", str(tmp_path / "one.csv"), "--ke", "20", "--method", "sysid",
                 "--delay", "0", "--quiet"]) == 1
    cap = capsys.readouterr()
    assert "NO ANSWER" in cap.out.splitlines()[0]
    assert len(_lines(cap.err)) == 1


@pytest.mark.slow
def test_a_full_disk_while_writing_figures_is_exit_1_and_writes_nothing(pair, tmp_path,
                                                                         capsys, monkeypatch):
    from matplotlib.figure import Figure

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", full)
    out = tmp_path / "id"
    err, _ = one_line_exit(capsys, [*pair, "--out", str(out)], 1)
    assert "No space left on device" in err
    assert not out.exists() or not any(out.iterdir())       # nothing half-written


def test_the_summary_prints_an_unbounded_interval():
    """JSON has no infinity: an unbounded end is null, and the text says inf (before:
    a TypeError formatting None)."""
    from rig.cli.identify import _summary
    e = {"value": 12.0, "ci95": [0.0, None]}
    d = {"method": "freq", "diagnostics": {"ok": True},
         "parameters": {k: e for k in ("ki_g_per_mm", "kp_g_per_mm", "B_g_s_per_mm", "C_g",
                                       "beta_per_s", "k_g_per_mm")},
         "per_recording": [{"file": "a", "rates_per_s": [e, e], "G0_g_s_per_impulse": e,
                            "sign": 1}]}
    assert "12 [0, inf]" in _summary(d, [])

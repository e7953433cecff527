"""The commands are the library: ``rig twitch/response --json`` is ``rig.twitch/response(...).to_dict()``.

Each command parses its options into the library function's keyword
arguments (``library_kwargs``), calls it once and prints; so the JSON a
command prints is the result's ``to_dict()`` plus ``format_version`` (and
``files`` with ``--out``), key for key and value for value, and the noise of
``--noise`` is the noise ``Recording.with_noise`` adds.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import rig
from rig.cli import main
from rig.cli.app import build_parser
from rig.cli import response as response_cli
from rig.cli import twitch as twitch_cli


def cli_json(capsys, *argv) -> dict:
    assert main([*argv, "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


def library_of(module, *argv) -> dict:
    kw = module.library_kwargs(build_parser().parse_args([*argv, "--quiet"]))
    kw.pop("progress")
    return kw


def same(a: dict, b: dict) -> None:
    """Equal key for key, in order; JSON turns tuples into lists and inf into null."""
    assert list(a) == list(b)
    assert json.loads(json.dumps(a, default=str)) == json.loads(json.dumps(b, default=str))


@pytest.mark.parametrize("argv", [
    ("twitch", "--ke", "66", "--M", "300", "--duration", "0.3"),
    ("twitch", "--ke", "20", "--duration", "0.2", "--dt", "auto", "--engine", "lti"),
    ("twitch", "--ke", "66", "--M", "300", "--duration", "0.2", "--kp3", "100"),
])
def test_twitch_json_is_the_results_dict(capsys, argv):
    from rig.cli.output import jsonable
    d = cli_json(capsys, *argv, "--every", "3")
    assert d.pop("format_version") == 1 and "files" not in d
    # the command line it ran is the one thing the command adds to the provenance
    assert d["provenance"].pop("argv") == ["rig", *argv, "--every", "3", "--json", "--quiet"]
    res = rig.twitch(**library_of(twitch_cli, *argv))
    same(d, jsonable(res.to_dict(every=3)))


@pytest.mark.parametrize("argv", [
    ("response", "--ke", "66", "--duration", "4", "--engine", "lti", "--noise", "2%"),
    ("response", "--ke", "66", "--duration", "2", "--engine", "lti", "--periods", "2",
     "--realisations", "2", "--dt", "auto"),
])
def test_response_json_is_the_results_dict(capsys, argv):
    from rig.cli.output import jsonable
    d = cli_json(capsys, *argv)
    assert d.pop("format_version") == 1
    assert d["provenance"].pop("argv")[1:] == [*argv, "--json", "--quiet"]
    res = rig.response(**library_of(response_cli, *argv))
    same(d, jsonable(res.to_dict()))


def test_library_kwargs_name_the_functions_arguments():
    import inspect
    for module, func, argv in ((twitch_cli, rig.twitch, ("twitch",)),
                               (response_cli, rig.response, ("response",))):
        kw = module.library_kwargs(build_parser().parse_args([*argv, "--quiet"]))
        assert set(kw) <= set(inspect.signature(func).parameters)


def test_noise_of_the_command_is_with_noise(capsys, tmp_path):
    argv = ("response", "--ke", "20", "--duration", "4", "--seed", "5", "--engine", "lti")
    assert main([*argv, "--noise", "5%", "--out", str(tmp_path / "n"), "--quiet"]) == 0
    noisy = rig.Recording.load(tmp_path / "n" / "response.npz")
    # the same condition, simulated from Python without noise
    from rig.workflows.prepared import prepare_response
    clean = rig.simulate(prepare_response(**library_of(response_cli, *argv)).condition,
                         engine="lti")
    assert clean.meta["seed"] == 5
    mine = clean.with_noise(0.05)                   # the train's seed and the load: --noise 5%
    np.testing.assert_array_equal(mine.g_N, noisy.g_N)
    assert mine.meta["noise_sd_N"] == noisy.meta["noise_sd_N"]
    assert not np.array_equal(mine.g_N, clean.g_N)
    seeded = clean.with_noise(0.05, noise_seed=9)   # --noise-seed 9: whatever the load
    assert main([*argv, "--noise", "5%", "--noise-seed", "9", "--out", str(tmp_path / "s"),
                 "--quiet"]) == 0
    np.testing.assert_array_equal(seeded.g_N,
                                  rig.Recording.load(tmp_path / "s" / "response.npz").g_N)

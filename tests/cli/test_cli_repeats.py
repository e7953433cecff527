"""An option that takes a value, given twice, is refused (argparse alone keeps the last).

Issue 21, section 4: ``rig twitch --C 200 --C 300`` ran C = 300 without a word.
Options that are meant to repeat (``rig identify --fix``, its INPUT files) and
flags (``--json --json``, which lose nothing) keep working.
"""

from __future__ import annotations

import pytest

from rig.cli.app import EXIT_BAD_INPUT, build_parser, main
from rig.errors import ParameterError


def test_a_repeated_option_is_refused_with_both_values(capsys):
    assert main(["twitch", "--C", "200", "--C", "300"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    # one line, as every option refused by the parser, prefixed by the command typed
    assert err == ["rig twitch: error: --C given twice (200, 300); give it once"]


def test_the_equals_form_counts_as_a_second_time():
    with pytest.raises(ParameterError, match=r"--duration given twice \(1, 2\)"):
        build_parser().parse_args(["response", "--duration=1", "--duration", "2"])


@pytest.mark.parametrize("argv", [
    ["response", "--ke", "20", "--ke", "20"],
    ["identify", "a.npz", "--method", "time", "--method", "freq"],
    ["sweep", "s.toml", "--workers", "2", "--workers", "4"],
    ["render", "--fps", "30", "--fps", "60"],
])
def test_every_command_refuses_a_repeat(argv):
    with pytest.raises(ParameterError, match=f"{argv[-2]} given twice"):
        build_parser().parse_args(argv)


def test_options_meant_to_repeat_still_repeat():
    args = build_parser().parse_args(["identify", "a.npz", "b.npz", "--fix", "beta=13",
                                      "--fix", "kp=90", "--json", "--json"])
    assert args.inputs == ["a.npz", "b.npz"]
    assert args.fix == ["beta=13", "kp=90"]
    assert args.json is True


def test_one_parser_parses_many_command_lines():
    # the sweep parses every cell's words with one cached parser
    p = build_parser()
    assert p.parse_args(["twitch", "--C", "200"]).C == "200"
    assert p.parse_args(["twitch", "--C", "300"]).C == "300"

"""``rig protocol``'s refusals speak the units typed: mm, mm/s and mN, not the library's SI.

The library checks lengths in m, velocities in m/s and forces in N; the command
takes them in mm, mm/s and with their unit. Each protocol's bad length (or
velocity, or force) is refused (exit 2, one line, nothing written) with the
flag's value as typed and every other length, velocity and force in mm, mm/s,
mN. The limits are worked out here from the lever's geometry (its 20 mm range,
docs/lever.md; 3 sqrt(2) rms within it for the multisine) and, for the clamp,
the isometric force at the release from the closed form (Hu's impulse
responses, rig.theory.lever.force_impulses).
"""

from __future__ import annotations

import math
import re

import pytest

import rig
from rig.cli import main
from rig.cli.messages import in_lab_units, translate
from rig.engines.lever_fv import tetanus_times
from rig.theory.lever import force_impulses

#: An SI length, velocity or force left in a message: "0.02 m", "3 m/s", "15 N".
SI_LEFT = re.compile(r"\d (?:m(?![\w/])|m/s|N(?![\w/*]))")
#: kp3 < 0: the parallel spring loses its sign from |x1| = sqrt(kp/|kp3|), 0.134 mm on
#: plantaris (g/mm^3), inside what the programs below reach.
SIGN_LOSS = ("--kp3", "-5000")


def refused(capsys, tmp_path, *argv) -> str:
    out = tmp_path / "out"
    assert main(["protocol", *argv, "--out", str(out), "--quiet"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1, lines
    assert not out.exists()                              # refused before any output
    assert not SI_LEFT.search(lines[0]), lines[0]
    return lines[0]


@pytest.mark.parametrize("argv, start, words", [
    (("workloop", "--amplitude", "30"), "--amplitude = '30'", ("<= 20 mm",)),
    (("workloop", "--amplitude", "5", *SIGN_LOSS), "--amplitude = '5': --kp3", ("mm",)),
    (("isovelocity", "--velocities", "-30000,0"), "--velocities = '-30000' over the ramp",
     ("allowed: |x| <= 20 mm",)),
    (("isovelocity", "--velocities", "-30m/s,0"), "--velocities = '-30m/s' over the ramp",
     ("allowed: |x| <= 20 mm",)),
    (("isovelocity", "--velocities", "10,-10"), "--velocities = '10,-10'", ("increasing",)),
    (("isovelocity", "--velocities", "-50,0", *SIGN_LOSS), "--velocities = '-50': --kp3",
     ("mm",)),
    (("impedance", "--rms", "10"), "--rms = '10' is out of range",
     (f"<= {20 / (3 * math.sqrt(2)):g} mm",)),
    (("impedance", "--rms", "0.01m"), "--rms = '0.01m' is out of range",
     (f"<= {20 / (3 * math.sqrt(2)):g} mm",)),
    (("impedance", "--rms", "0.5", *SIGN_LOSS), "--rms = '0.5': --kp3", ("mm",)),
    (("isotonic", "--forces", "20mN,10mN"), "--forces = '20mN,10mN'", ("increasing",)),
    (("isotonic", "--forces", "50%,20%"), "--forces = '50%,20%'", ("increasing",)),
])
def test_bad_lengths_are_refused_in_the_units_typed(capsys, tmp_path, argv, start, words):
    line = refused(capsys, tmp_path, *argv)
    assert line.startswith(f"rig protocol {argv[0]}: error: {start}"), line
    assert all(w in line for w in words), line


@pytest.mark.parametrize("typed", ["1000N", "1e6mN"])
def test_a_clamp_above_the_isometric_force_is_refused_in_mN(capsys, tmp_path, typed):
    F0 = float(force_impulses(rig.preset("plantaris"), tetanus_times(100.0, 0.3), [0.25])[0])
    line = refused(capsys, tmp_path, "isotonic", "--forces", typed)
    assert line.startswith(f"rig protocol isotonic: error: --forces = '{typed}' is out of "
                           "range"), line
    # the library prints F0 to 6 digits in N; the command the same number in mN
    assert f"<= {1e3 * float(f'{F0:.6g}'):g} mN, the isometric force at --release-time" in line


def test_messages_without_a_lab_flag_keep_their_units():
    msg = "ke = 5 N/m is out of range; x = 0.02 m; allowed: ke > 0 N/m"
    assert translate(msg, ("ke",), flags={"ke": "--ke"}) == \
        "--ke = 5 N/m is out of range; x = 0.02 m; allowed: --ke > 0 N/m"


def test_in_lab_units_converts_what_the_flag_did_not_type():
    got = in_lab_units("--velocities = 0.5 m/s reaches |x| = 0.025 m; a force 0.0015 N, "
                       "B = 2 N*s/m, kp = 3 N/m", {"--velocities": "0.5m/s,0"})
    assert got == ("--velocities = '0.5m/s' reaches |x| = 25 mm; a force 1.5 mN, "
                   "B = 2 N*s/m, kp = 3 N/m")

"""Library messages name Python arguments; the command line shows its own flags."""

from __future__ import annotations

import argparse
import pickle

import pytest

from rig.cli.messages import option_strings, translate
from rig.errors import ParameterError

FLAGS = {"dt": "--dt", "max_error": "--max-error", "engine": "--engine", "tail": "--tail",
         "threads": "--threads", "C": "--C", "seed": "--seed"}


@pytest.mark.parametrize("message, arguments, expected", [
    ("dt = 3e-07 s with C = 300 g", ("dt", "C"), "--dt = 3e-07 s with --C = 300 g"),
    ('allowed: dt="auto"', ("dt",), "allowed: --dt auto"),
    ('engine="lti" with nthread=0', (), "--engine lti with --threads = '2'"),
    # a name found as name= only is not rewritten where it is an ordinary word
    ('the lti engine: engine="mujoco"', (), "the lti engine: --engine mujoco"),
    ("tail_s = 1 s is too short; allowed: tail_s >= 3 s", ("tail_s",),
     "--tail = 1 s is too short; allowed: --tail >= 3 s"),
    # a formula keeps its symbol; a name not listed is not touched
    ("the node mass (ki+kp)*dt^2 is small; a smaller dt", ("dt",),
     "the node mass (ki+kp)*dt^2 is small; a smaller --dt"),
    ("the step dt = 1e-5 s", (), "the step dt = 1e-5 s"),
    # a flag already written stays; a name with no flag stays
    ("--dt = '1' is out of range", ("dt",), "--dt = '1' is out of range"),
    ("average_steps=0 is out of range", (), "average_steps=0 is out of range"),
])
def test_translate_writes_the_flags(message, arguments, expected):
    typed = argparse.Namespace(threads="2", dt="1e-3")
    assert translate(message, arguments, flags=FLAGS, typed=typed) == expected


def test_a_value_given_shows_the_text_typed():
    typed = argparse.Namespace(seed="x", max_error="0.5%")
    got = translate("seed=x is not an integer; more than max_error=0.005", flags=FLAGS,
                    typed=typed)
    assert got == "--seed = 'x' is not an integer; more than --max-error = '0.5%'"


def test_option_strings_of_a_parser():
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--max-error")
    p.add_argument("-q", "--quiet", action="store_true")
    assert option_strings(p) == {"max_error": "--max-error", "quiet": "--quiet"}


def test_arguments_survive_pickling():
    # a sweep's worker raises, the client translates
    err = pickle.loads(pickle.dumps(ParameterError("dt = 1 s", arguments=("dt",))))
    assert isinstance(err, ParameterError) and err.arguments == ("dt",) and str(err) == "dt = 1 s"


def test_a_repr_is_the_value_given_and_double_quotes_a_value_to_use():
    typed = argparse.Namespace(dt="auto")
    got = translate("dt='auto' is not available; allowed: dt=\"auto\" elsewhere", ("dt",),
                    flags=FLAGS, typed=typed)
    assert got == "--dt = 'auto' is not available; allowed: --dt auto elsewhere"

"""Helpers and fixtures shared by the test modules.

Plain helpers (a lab's CSV writer, the impulse-invariant reference system, the
OpenGL probe) are imported by the modules that use them,
``from conftest import write_lab_csv``: ``tests/`` is not a package, so pytest
puts this folder on ``sys.path`` when it loads this file (the default
``prepend`` import mode), before any test module is imported. Keep this the
only ``conftest.py`` outside a package, so that the name stays unambiguous.

The ``opengl`` fixture skips a test when no OpenGL backend starts here; a
module that renders asks for it with
``pytestmark = pytest.mark.usefixtures("opengl")``.

The suite runs on pytest-xdist workers (``-n auto --dist loadfile``, pyproject's
addopts): each test file runs on one worker, so a module's fixture is computed
once, and the files run side by side. ``pytest -n 0`` runs in one process
(``--pdb``, a single test).
"""

from __future__ import annotations

import functools
import os
import signal

# One BLAS thread per worker process (as scripts/test.sh sets): the xdist workers already
# fill the cores, and OpenBLAS's threads on top cost a third more CPU. Set before the
# workers start (they inherit it) and before this process's numpy, where not yet loaded.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np
import pytest


def write_lab_csv(path, rec, *, grams=False, sign=1.0, t0_s=12.5,
                  comment="exported by a lab's acquisition", time_fmt="%.9f", fmt="%.9f"):
    """Write a recording as a lab's acquisition exports it, for ``rig identify``.

    Columns ``time_s``, ``force_N`` (``force_g`` with ``grams``) and ``stimulus``
    (stimuli counted on the sample of their time), under an optional ``#``
    comment line; the clock starts at ``t0_s`` (a lab's clock need not start at 0).

    Parameters
    ----------
    path : pathlib.Path
        The file to write.
    rec : object
        Anything with ``force_N`` (N, one per sample), ``interval_s`` (s) and
        ``stimulus_times_s`` (s, on the sample clock): a rig ``Recording``, an
        ``InputRecording`` or ``rig.identify.synthetic_recording``'s result.
    grams : bool
        Write the force in grams weight (column ``force_g``).
    sign : float
        Transducer sign (-1: an inverted transducer).
    t0_s : float
        Time of the first sample, s.
    comment : str or None
        The first line's text after ``#``; None: no comment line.
    time_fmt, fmt : str
        printf formats of the time and force columns.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from rig.model import units

    force = np.asarray(rec.force_N, dtype=float)
    n = force.size
    t = np.arange(n) * rec.interval_s + t0_s
    counts = np.bincount(np.round(np.asarray(rec.stimulus_times_s) / rec.interval_s).astype(int),
                         minlength=n)[:n]
    force = sign * (units.force_from_si(force) if grams else force)
    lines = [] if comment is None else [f"# {comment}"]
    lines.append("time_s,%s,stimulus" % ("force_g" if grams else "force_N"))
    lines += [f"{time_fmt % t[k]},{fmt % force[k]},{counts[k]}" for k in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return path


def refused(capsys, *argv, prefix: str | None = None) -> str:
    """``rig ARGV --quiet`` refused as bad input: exit 2, nothing on stdout, one stderr line.

    ``prefix``: what the line must start with (the command's name). Returns the line.
    """
    from rig.cli import main
    assert main([*argv, "--quiet"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines                                   # one line, no traceback
    assert prefix is None or lines[0].startswith(prefix), lines[0]
    return lines[0]


def impulse_invariant(r1, r2, g0, fs):
    """(b, a) of the two-rate low-pass sampled by impulse invariance.

    The impulse response is sampled exactly, h[n] = g(n/fs), with
    g(t) = G0 r1 r2 (exp(-r1 t) - exp(-r2 t)) / (r2 - r1) (Eq. 7's form with rates
    r1, r2 in 1/s and static gain G0 in N*s/impulse): b = [0, K (p1 - p2)],
    a = [1, -(p1 + p2), p1 p2], p_i = exp(-r_i/fs), K = G0 r1 r2 / (r2 - r1).
    Driven with counts per sample, ``freqz(b, a) / fs`` is its exact frequency
    response in N*s per impulse.
    """
    dt = 1.0 / fs
    p1, p2 = np.exp(-r1 * dt), np.exp(-r2 * dt)
    k = g0 * r1 * r2 / (r2 - r1)
    return np.array([0.0, k * (p1 - p2)]), np.array([1.0, -(p1 + p2), p1 * p2])


@functools.cache
def opengl_unavailable() -> str | None:
    """Why no OpenGL backend starts here (None: one does); probed once per session."""
    from rig.output import render

    try:
        with render.SceneRenderer(64, 48):
            return None
    except render.RenderError as exc:
        return str(exc)


@pytest.fixture(scope="session")
def opengl():
    """Skip unless an OpenGL backend starts (OSMesa: ``apt-get install -y libosmesa6``)."""
    reason = opengl_unavailable()
    if reason is not None:
        pytest.skip(f"no OpenGL backend: {reason}")


@pytest.fixture(scope="session")
def lti_twitch():
    """``rig.twitch`` of plantaris on 66 g/mm and 300 g, 0.3 s, lti engine (read-only)."""
    import rig
    return rig.twitch(rig.preset("plantaris"), rig.Load.from_paper_units(ke=66, M=300),
                      duration_s=0.3, engine="lti")


@pytest.fixture(scope="session")
def lti_response():
    """``rig.response`` of plantaris on 66 g/mm, an 8 s train, lti engine (read-only)."""
    import rig
    return rig.response(rig.preset("plantaris"), rig.Load.from_paper_units(ke=66),
                        duration_s=8.0, engine="lti")


@pytest.fixture(autouse=True)
def _sigint_not_ignored():
    """Each test starts with SIGINT handled, as a process started from a shell has it.

    An ignored SIGINT is inherited across exec: a test earlier in the same xdist worker
    that left it ignored made a later test's child process deaf to the Ctrl-C it sends
    (tests/output/test_render_failures.py::test_signal_mid_render_leaves_nothing, once).
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield


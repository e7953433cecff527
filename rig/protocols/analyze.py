"""``rig analyze``: the classic analyses on a lab's trials (issue 23).

:func:`analyze` reads each file (:func:`rig.protocols.trial.load_trial`:
``.ddf``, the rig's recordings, lab CSVs), takes its type from its protocol
(:meth:`rig.protocols.trial.Trial.declared_type`) or ``type=``, and gives:

* twitch and tetanus: the isometric timing table
  (:func:`rig.protocols.timing.isometric_timing`, workloopR's definition; the
  same keys as ``rig protocol tetanus``'s ``isometric_timing``);
* work loop: the length and force corrected for the gear ratio (length / GR,
  force * GR, :func:`rig.protocols.cycles.gear_ratio_correct`), the cycles of
  the low-passed length (:func:`rig.protocols.cycles.select_cycles`), and per
  cycle ``work_J`` (-closed integral F dx, trapezoids, J) and ``net_power_W``
  (work * f, W; :mod:`rig.protocols.analyze_work`, with workloopR's own net
  power beside it): the keys of ``rig protocol workloop``'s ``cycles``;
* several work-loop trials: each trial's mean work and net power over its
  kept cycles, and workloopR's ``time_correct``
  (:mod:`rig.protocols.analyze_session`).

Times are the files' own (a ``.ddf`` sample k at k/fs; workloopR's reader
puts it at (k+1)/fs, so its times are 1/fs later).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError
from rig.protocols.analyze_session import (
    cycles_table,
    time_correct,
    time_correct_table,
    timing_table,
)
from rig.protocols.analyze_work import cycle_works, workloopR_net_power
from rig.protocols.cycles import DEFINITIONS, Cycles, check_keep, gear_ratio_correct, select_cycles
from rig.protocols.timing import (
    RELAXING_DEFAULT,
    RISING_DEFAULT,
    IsometricTiming,
    check_set_points,
    isometric_timing,
)
from rig.protocols.trial import TYPES, Trial, load_trial

__all__ = ["AnalyzeResult", "TrialAnalysis", "analyze", "analyze_trial"]


@dataclass(frozen=True, eq=False)
class TrialAnalysis:
    """One trial's analysis (SI; :meth:`to_dict` in s, mN, J, W).

    Attributes
    ----------
    trial : Trial
        The file as read.
    type : str
        ``twitch``, ``tetanus`` or ``workloop``.
    length_m, force_N : ndarray
        After the gear-ratio correction, m and N.
    gear_ratio : float
    timing : IsometricTiming or None
        Twitch and tetanus.
    cycles : Cycles or None
        Work loop: the kept cycles' samples.
    cycle_frequency_hz : float or None
    work_J, net_power_W, net_power_workloopR_W : ndarray or None
        Per kept cycle (:mod:`rig.protocols.analyze_work`).
    """

    trial: Trial
    type: str
    length_m: np.ndarray
    force_N: np.ndarray
    gear_ratio: float
    timing: IsometricTiming | None = None
    cycles: Cycles | None = None
    cycle_frequency_hz: float | None = None
    work_J: np.ndarray | None = None
    net_power_W: np.ndarray | None = None
    net_power_workloopR_W: np.ndarray | None = None

    def __repr__(self) -> str:
        if self.timing is not None:
            tm = self.timing
            what = f"peak {1e3 * tm.force_peak_N:.5g} mN at {tm.time_peak_s:.4g} s"
        else:
            what = (f"{self.work_J.size} {self.cycles.definition} cycles of "
                    f"{self.cycle_frequency_hz:g} Hz, mean work {self.mean_work_J:.4g} J")
        return f"<TrialAnalysis {self.trial.path.name!r} {self.type}: {what}>"

    @property
    def mean_work_J(self) -> float | None:
        """Mean work over the kept cycles, J (None: not a work loop)."""
        return None if self.work_J is None else float(np.mean(self.work_J))

    @property
    def mean_net_power_W(self) -> float | None:
        """Mean net power (work * f) over the kept cycles, W (None: not a work loop)."""
        return None if self.net_power_W is None else float(np.mean(self.net_power_W))

    def to_dict(self) -> dict:
        """``{file, mtime, type, sample_frequency_hz, gear_ratio, ...}``: the timing table or the cycles."""
        tr = self.trial
        out = {"file": str(tr.path), "mtime": tr.mtime, "type": self.type,
               "source": tr.source, "sample_frequency_hz": tr.sample_frequency_hz,
               "samples": int(tr.time_s.size), "gear_ratio": self.gear_ratio}
        if self.timing is not None:
            return {**out, "isometric_timing": self.timing.to_dict()}
        t = tr.time_s
        c = self.cycles
        cyc = [{"cycle": int(n), "start_s": float(t[a]), "end_s": float(t[b]),
                "work_J": float(w), "net_power_W": float(p), "net_power_workloopR_W": float(q)}
               for n, (a, b), w, p, q in zip(c.numbers, c.bounds, self.work_J, self.net_power_W,
                                              self.net_power_workloopR_W)]
        return {**out, "cycle_definition": c.definition,
                "cycle_frequency_hz": self.cycle_frequency_hz, "total_cycles": c.total,
                "cycles": cyc, "mean_work_J": self.mean_work_J,
                "mean_net_power_W": self.mean_net_power_W}


@dataclass(frozen=True, eq=False)
class AnalyzeResult:
    """The analyses of one or more trials.

    Attributes
    ----------
    trials : tuple of TrialAnalysis
        In the order given.
    time_correct : dict or None
        workloopR's time correction (:func:`rig.protocols.analyze_session.time_correct`)
        when two or more trials are work loops; None otherwise.
    """

    trials: tuple
    time_correct: dict | None

    def to_dict(self) -> dict:
        """``trials: [...]``, ``time_correct``; one trial's own keys also at the top level."""
        rows = [t.to_dict() for t in self.trials]
        out = {"analysis": "analyze", "trials": rows, "time_correct": self.time_correct}
        if len(rows) == 1:
            one = {k: v for k, v in rows[0].items() if k not in ("file", "mtime")}
            out = {**one, **out}
        return out

    def tables(self) -> dict[str, str]:
        """CSV name -> text: ``analyze.csv`` (cycles, or the timing table when no trial is a
        work loop), ``timing.csv`` (beside cycles, when some are isometric), ``time_correct.csv``."""
        rows = [t.to_dict() for t in self.trials]
        wl = any(r["type"] == "workloop" for r in rows)
        iso = any(r["type"] != "workloop" for r in rows)
        out = {"analyze.csv": cycles_table(rows) if wl else timing_table(rows)}
        if wl and iso:
            out["timing.csv"] = timing_table(rows)
        if self.time_correct is not None and self.time_correct.get("rows"):
            out["time_correct.csv"] = time_correct_table(self.time_correct)
        return out

    def __repr__(self) -> str:
        parts = []
        for t in self.trials:
            if t.timing is not None:
                tm = t.timing
                parts.append(f"{t.trial.path.name}: {t.type}, peak {1e3 * tm.force_peak_N:.5g} "
                             f"mN at {tm.time_peak_s:.4g} s")
            else:
                parts.append(f"{t.trial.path.name}: {t.work_J.size} cycles, mean work "
                             f"{t.mean_work_J:.4g} J, {t.mean_net_power_W:.4g} W")
        return f"<AnalyzeResult {len(self.trials)} trial(s)\n " + "\n ".join(parts) + ">"

    def plot(self, ax=None):
        """The loops and per-cycle bars (work loops), the force with its set points (isometric)."""
        from rig.protocols.analyze_drawing import draw_analyze
        return draw_analyze(self, ax)


def _type_of(trial: Trial, type) -> str:
    if type is not None:
        return type
    t = trial.declared_type()
    if t is None:
        raise ParameterError(trial.no_type_reason() + "; give type='twitch', 'tetanus' or "
                             "'workloop'", arguments=("type",))
    return t


def _frequency(trial: Trial, cycle_frequency_hz) -> float:
    if cycle_frequency_hz is not None:
        return float(cycle_frequency_hz)
    f = trial.cycle_frequency_hz()
    if f is None:
        raise ParameterError(f"{trial.path}: states no cycle frequency (no Sine Wave in a "
                             ".ddf's protocol, no program in a recording); give "
                             "cycle_frequency_hz (Hz)", arguments=("cycle_frequency_hz",))
    return f


def analyze_trial(trial: Trial, *, type=None, cycle_definition: str = "lo", keep_cycles=None,
                  cycle_frequency_hz=None, gear_ratio: float = 1.0, rising=RISING_DEFAULT,
                  relaxing=RELAXING_DEFAULT) -> TrialAnalysis:
    """One trial's analysis (arguments as :func:`analyze`)."""
    kind = _type_of(trial, type)
    x, F = gear_ratio_correct(trial.length_m, trial.force_N, gear_ratio)
    gr = float(gear_ratio)
    if kind != "workloop":
        try:
            tm = isometric_timing(trial.time_s, F, trial.stimulus, rising=rising,
                                  relaxing=relaxing)
        except ParameterError as exc:
            if "rising" in exc.arguments or "relaxing" in exc.arguments:
                raise
            raise ParameterError(f"{trial.path}: {exc}", arguments=exc.arguments) from None
        return TrialAnalysis(trial, kind, x, F, gr, timing=tm)
    f = _frequency(trial, cycle_frequency_hz)
    try:
        cyc = select_cycles(trial.time_s, x, cycle_frequency_hz=f, definition=cycle_definition,
                            keep=keep_cycles)
    except ParameterError as exc:
        if exc.arguments == ("definition",):
            raise
        raise ParameterError(f"{trial.path}: {exc}", arguments=exc.arguments) from None
    w = cycle_works(x, F, cyc.bounds)
    return TrialAnalysis(trial, kind, x, F, gr, cycles=cyc, cycle_frequency_hz=f, work_J=w,
                         net_power_W=w * f,
                         net_power_workloopR_W=workloopR_net_power(x, F, cyc.bounds,
                                                                   trial.sample_frequency_hz))


def _check(type, cycle_definition, keep_cycles, cycle_frequency_hz, gear_ratio, rising,
           relaxing) -> None:
    """Every argument checked before a file is read."""
    if type is not None and type not in TYPES:
        raise ParameterError(f"type = {type!r} is not an analysis; allowed: None (from the "
                             "file's protocol), 'twitch', 'tetanus', 'workloop'",
                             arguments=("type",))
    if cycle_definition not in DEFINITIONS:
        raise ParameterError(f"cycle_definition = {cycle_definition!r} is not a cycle "
                             "definition; allowed: 'lo' (L0 to L0), 'p2p' (peak to peak), 't2t' "
                             "(trough to trough)", arguments=("cycle_definition",))
    try:
        check_keep(keep_cycles)
    except ParameterError:
        raise ParameterError(f"keep_cycles = {keep_cycles!r} is not a list of cycle numbers; "
                             "allowed: whole numbers >= 1 (e.g. 2, 3, 4), or None for all",
                             arguments=("keep_cycles",)) from None
    if cycle_frequency_hz is not None:
        f = float(cycle_frequency_hz)
        if not (math.isfinite(f) and f > 0):
            raise ParameterError(f"cycle_frequency_hz = {cycle_frequency_hz!r} Hz is out of "
                                 "range; allowed: > 0 Hz (finite), or None for the file's sine",
                                 arguments=("cycle_frequency_hz",))
    gear_ratio_correct(np.zeros(1), np.zeros(1), gear_ratio)
    check_set_points("rising", rising, increasing=True)
    check_set_points("relaxing", relaxing, increasing=False)


def analyze(paths, *, type=None, cycle_definition: str = "lo", keep_cycles=None,
            cycle_frequency_hz=None, gear_ratio: float = 1.0, rising=RISING_DEFAULT,
            relaxing=RELAXING_DEFAULT) -> AnalyzeResult:
    """The classic analyses of one or more trials (module docstring).

    Parameters
    ----------
    paths : path or sequence of paths
        ``.ddf``, ``.npz``, ``.nwb``, ``.csv`` files (:func:`rig.protocols.trial.load_trial`).
    type : {None, "twitch", "tetanus", "workloop"}
        None: each file's own (its protocol array or program).
    cycle_definition : {"lo", "p2p", "t2t"}
        Work loop: L0 to L0, peak to peak, trough to trough (workloopR's).
    keep_cycles : sequence of int, optional
        Work loop: the cycles kept, by number from 1 (None: all found).
    cycle_frequency_hz : float, optional
        Work loop: f, Hz (None: the file's sine or program).
    gear_ratio : float
        GR: length / GR, force * GR (workloopR's ``fix_GR``; 1 leaves them).
    rising, relaxing : sequence of float, %
        Twitch and tetanus set points (:mod:`rig.protocols.timing`).

    Returns
    -------
    AnalyzeResult

    Raises
    ------
    ParameterError
        Before any file is read: a bad argument. Then, naming the file (and
        its line): a file that cannot be read, no type given or declared (only
        unknown actions), no cycle frequency, no whole cycle, a cycle kept that
        the record does not have, no stimulus or no rise (isometric).
    """
    items = [paths] if isinstance(paths, (str, bytes)) or hasattr(paths, "__fspath__") \
        else list(paths)
    if not items:
        raise ParameterError("paths is empty; allowed: one or more trial files",
                             arguments=("paths",))
    _check(type, cycle_definition, keep_cycles, cycle_frequency_hz, gear_ratio, rising, relaxing)
    trials = [load_trial(p) for p in items]
    done = tuple(analyze_trial(t, type=type, cycle_definition=cycle_definition,
                               keep_cycles=keep_cycles, cycle_frequency_hz=cycle_frequency_hz,
                               gear_ratio=gear_ratio, rising=rising, relaxing=relaxing)
                 for t in trials)
    wl = [t for t in done if t.type == "workloop"]
    tc = None
    if len(wl) >= 2:
        tc = time_correct([{"file": str(t.trial.path), "mtime": t.trial.mtime,
                            "mean_work_J": t.mean_work_J, "mean_net_power_W": t.mean_net_power_W}
                           for t in wl])
    return AnalyzeResult(done, tc)

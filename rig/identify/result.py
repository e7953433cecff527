"""Results of :func:`rig.identify.identify`: frozen dataclasses, SI inside, JSON at the edge.

:meth:`IdentifyResult.to_dict` gives the JSON of ``rig identify --json``
(issue 9, "Output"): ``format_version``, ``parameters`` (paper units),
``parameters_si``, ``per_recording``, ``loads_used``, ``method``,
``methods``, ``paper_way`` and ``diagnostics``. Every estimate is
``{"value": v, "ci95": [lo, hi]}``; one that cannot be given is
``{"value": null, "ci95": null, "reason": "..."}``; a held (``fix``) value
is ``{"value": v, "ci95": null, "fixed": true, "reason": "held fixed"}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig.errors import ParameterError
from rig.io.jsonable import jsonable
from rig.model import units
from rig.model.params import Load, Muscle

__all__ = ["Estimate", "FORMAT_VERSION", "IdentifyResult", "MethodResult", "PAPER_UNITS",
           "RecordingEstimate", "parameter_lines", "parameters_dict"]

#: Version of the identify JSON.
FORMAT_VERSION = 1

#: name -> (paper key, SI key, SI -> paper conversion)
PARAMETER_KEYS = {
    "ki": ("ki_g_per_mm", "ki_N_per_m", units.stiffness_from_si),
    "kp": ("kp_g_per_mm", "kp_N_per_m", units.stiffness_from_si),
    "B": ("B_g_s_per_mm", "B_N_s_per_m", units.viscosity_from_si),
    "C": ("C_g", "C_N", units.force_from_si),
    "beta": ("beta_per_s", "beta_per_s", float),
    "k": ("k_g_per_mm", "k_N_per_m", units.stiffness_from_si),
}


#: name -> the paper's unit, as the repr prints it
PAPER_UNITS = {"ki": "g/mm", "kp": "g/mm", "B": "g*s/mm", "C": "g", "beta": "1/s", "k": "g/mm"}


def parameter_lines(parameters: dict) -> list[str]:
    """One short line per parameter, paper units: the value and its 95 % interval, or why not.

    Examples
    --------
    >>> parameter_lines({"beta": Estimate(40.0, (39.5, 40.5)),
    ...                  "C": Estimate.null("one load: C and kp are not told apart")})
    ['beta  40 [39.5, 40.5] 1/s', 'C     - (one load: C and kp are not told apart)']
    """
    out = []
    for name, est in parameters.items():
        conv = PARAMETER_KEYS[name][2] if name in PARAMETER_KEYS else float
        unit = PAPER_UNITS.get(name, "")
        if est.value is None:
            why = str(est.reason or "not given")
            out.append(f"{name:<5} - ({why if len(why) <= 60 else why[:57] + '...'})")
            continue
        ci = "" if est.ci95 is None else f" [{conv(est.ci95[0]):.4g}, {conv(est.ci95[1]):.4g}]"
        held = " (held)" if est.fixed else ""
        out.append(f"{name:<5} {conv(est.value):.4g}{ci} {unit}{held}")
    return out


def parameters_dict(parameters: dict, si: bool = False) -> dict:
    """The JSON's ``parameters`` (paper units) or ``parameters_si`` of name -> Estimate."""
    out = {}
    for name, (paper_key, si_key, conv) in PARAMETER_KEYS.items():
        out[si_key if si else paper_key] = parameters[name].to_dict(float if si else conv)
    return out


@dataclass(frozen=True)
class Estimate:
    """A value (SI) with its 95 % interval, or the reason it cannot be given."""

    value: float | None
    ci95: tuple | None = None
    reason: str | None = None
    fixed: bool = False

    @classmethod
    def null(cls, reason: str) -> "Estimate":
        """No value, for the stated reason."""
        return cls(None, None, reason)

    def to_dict(self, convert=float) -> dict:
        """JSON form, converted by ``convert`` (SI -> the unit wanted)."""
        if self.value is None:
            return {"value": None, "ci95": None, "reason": self.reason}
        out = {"value": convert(self.value),
               "ci95": None if self.ci95 is None else [convert(self.ci95[0]),
                                                       convert(self.ci95[1])]}
        if self.fixed:
            out["fixed"] = True
        if self.reason and (self.ci95 is None or self.fixed):
            out["reason"] = self.reason
        return out


@dataclass(frozen=True)
class RecordingEstimate:
    """What one recording gave (SI).

    ``rates`` ascending (1/s; :data:`rig.analysis.eq8.RATE_ORDER`; the JSON's
    ``rates_per_s`` lists them fastest first); ``alpha``, ``beta`` (1/s)
    assigned by the joint beta or a fixed one; ``G0`` in N*s per impulse;
    ``sign`` +1, or -1 for an inverted transducer (corrected before fitting).
    """

    file: str
    ke: float
    M: float
    D: float
    rates: tuple
    alpha: Estimate
    beta: Estimate
    G0: Estimate
    coherence_mean: float
    sign: int

    def to_dict(self) -> dict:
        """The ``per_recording`` entry of the JSON (paper units)."""
        return {
            "file": self.file,
            **Load(ke=self.ke, M=self.M, D=self.D).to_dict("paper_named"),
            "rates_per_s": [r.to_dict() for r in reversed(self.rates)],   # fastest first
            "alpha_per_s": self.alpha.to_dict(),
            "beta_per_s": self.beta.to_dict(),
            "G0_g_s_per_impulse": self.G0.to_dict(units.force_from_si),
            "coherence_mean": float(self.coherence_mean),
            "sign": int(self.sign),
        }


@dataclass(frozen=True)
class MethodResult:
    """One method's full answer (``"freq"`` or ``"time"``).

    ``fit_muscle``: the joint fit's muscle wherever it converged with every
    parameter identified, also when it is not given as the answer (a model
    that does not fit); for the tests that compare models (``shared_beta``),
    not in the JSON.
    """

    name: str
    ok: bool
    parameters: dict               # name (ki, kp, B, C, beta, k) -> Estimate, SI
    per_recording: tuple
    loads_used: dict
    diagnostics: dict
    fit_muscle: Muscle | None = field(default=None, repr=False, compare=False)

    @property
    def muscle(self) -> Muscle | None:
        """This method's answer as a :class:`rig.Muscle` (SI), or None when any of
        ki, kp, B, C, beta has no value (the reason in :attr:`parameters`)."""
        vals = {n: self.parameters[n].value for n in ("ki", "kp", "B", "C", "beta")}
        if any(v is None for v in vals.values()):
            return None
        return Muscle(**vals)

    def parameters_dict(self, si: bool = False) -> dict:
        """``parameters`` (paper units) or ``parameters_si`` of the JSON."""
        return parameters_dict(self.parameters, si)

    def to_dict(self) -> dict:
        """JSON form of this method's answer."""
        return {"ok": bool(self.ok), "parameters": self.parameters_dict(),
                "parameters_si": self.parameters_dict(si=True),
                "per_recording": [r.to_dict() for r in self.per_recording],
                "loads_used": self.loads_used, "diagnostics": self.diagnostics}


@dataclass(frozen=True, eq=False)
class IdentifyResult:
    """Result of :func:`rig.identify.identify`.

    :attr:`muscle` is the answer as a Muscle (None, with the reasons in
    :attr:`parameters`, when the recordings do not determine every
    parameter); :meth:`to_dict` is the JSON of ``rig identify --json``.

    Attributes
    ----------
    ok : bool
        Every method asked for gave an answer (False: the CLI exits 1 with
        the JSON; the reasons are in ``diagnostics``).
    method : str
        ``"freq"``, ``"time"``, ``"both"`` or ``"sysid"``.
    methods : dict
        name -> MethodResult, for each method run (``"sysid"`` -> its
        :class:`rig.identify.sysid.SysidResult`, beside the freq run it started from).
    paper_way : dict
        The paper's straight lines (JSON-ready, paper units).
    diagnostics : dict
        JSON-ready: per-recording and joint-fit details, messages.
    analyses : tuple
        Per-recording spectra and fits, for figures (not in the JSON).
    timing_s : dict
        Wall times, s (not in the JSON, which must not change between runs).

    Examples
    --------
    One load cannot tell alpha from beta: no Muscle, and the reason says why.

    >>> import rig
    >>> from rig.identify import synthetic_recording
    >>> rec = synthetic_recording(rig.preset("table1"), rig.Load.from_paper_units(ke=30),
    ...                           duration_s=8, noise_fraction=0.05)
    >>> res = rig.identify([rec])
    >>> res.ok, res.muscle, res.parameters["ki"].reason[:9]
    (True, None, 'one load:')
    >>> res.to_dict()["per_recording"][0]["rates_per_s"][0]["value"] > 0
    True
    """

    ok: bool
    method: str
    methods: dict
    paper_way: dict
    diagnostics: dict
    analyses: tuple = field(default=(), repr=False)
    timing_s: dict = field(default_factory=dict, repr=False)

    @property
    def primary(self) -> MethodResult:
        """The spectral method run (freq unless only time ran): its per-recording fits,
        loads and paper's way are the JSON's; its parameters are the answer unless
        ``method`` is ``"sysid"``."""
        if "freq" in self.methods:
            return self.methods["freq"]
        if "time" in self.methods:
            return self.methods["time"]
        return next(iter(self.methods.values()))      # the one method of a lever result

    @property
    def answer(self):
        """The method whose answer fills ``parameters``: :attr:`primary`, or with
        ``method="sysid"`` the :class:`rig.identify.sysid.SysidResult`."""
        return self.methods["sysid"] if self.method == "sysid" else self.primary

    @property
    def reason(self) -> str | None:
        """Why there is no answer, in one line (None when there is one): the adequacy
        rule's first reason where it refused, else the answer's first message."""
        if self.ok:
            return None
        adequacy = self.answer.diagnostics.get("adequacy") or {}
        if adequacy.get("rejected") and adequacy.get("reasons"):
            return adequacy["reasons"][0]
        own = self.answer.diagnostics.get("messages") or []
        return own[0] if own else "a fit failed"

    @property
    def parameters(self) -> dict:
        """The answer's ki, kp, B, C, beta and k: name -> :class:`Estimate` (SI), with reasons."""
        return self.answer.parameters

    @property
    def muscle(self) -> Muscle | None:
        """The answer as a :class:`rig.Muscle` (SI), or None.

        None when any of ki, kp, B, C, beta has no value: the reason is in
        :attr:`parameters` (``parameters["ki"].reason``). With ``method="both"``
        it is the frequency method's answer, as ``parameters`` is; with
        ``method="sysid"``, sysid's.
        """
        return self.answer.muscle

    def __repr__(self) -> str:
        head = (f"<IdentifyResult {self.method}: "
                + ("answer given" if self.ok else "NO answer (see diagnostics)")
                + f", {len(self.primary.per_recording)} recording(s)")
        return "\n  ".join([head, *parameter_lines(self.parameters)]) + ">"

    def plot(self, ax=None, *, figure="fig2"):
        """Draw one of the report's figures (:mod:`rig.identify.drawing`) and return its Axes.

        Parameters
        ----------
        ax : Axes or sequence of Axes, optional
            None: a new Figure (its own Agg canvas, never pyplot's). A
            recording's figure takes two (gain, phase), the others one.
        figure : {"fig2", "fig3", "parameters"} or int
            ``"fig2"``: alpha against ke with the joint fit's Eq. (9) and the
            paper's line (``fig2.png``); ``"fig3"``: ``1/(G0 beta)`` against
            ``1/ke`` (``fig3.png``); an int: that recording's gain and phase
            with its fits (``recording_<i>.png``); ``"parameters"``: the
            answer's 95 % intervals relative to it (with sysid, its start).

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
        """
        from rig.identify import drawing
        if isinstance(figure, (int, np.integer)) and not isinstance(figure, bool):
            return drawing.draw_recording(self, int(figure), ax)
        if figure == "fig2":
            return drawing.draw_fig2(self, ax)
        if figure == "fig3":
            return drawing.draw_fig3(self, ax)
        if figure == "parameters":
            start = self.answer.diagnostics.get("start") if self.method == "sysid" else None
            return drawing.draw_parameters(self.parameters, start, ax,
                                           title=f"{self.method}: estimates with their 95 % "
                                                 "intervals")
        raise ParameterError(f"figure = {figure!r} is not allowed; allowed: 'fig2', 'fig3', "
                             "'parameters' or a recording's index")

    def to_dict(self) -> dict:
        """The JSON of ``rig identify --json`` (see module doc)."""
        p, a = self.primary, self.answer
        diag = dict(self.diagnostics)
        diag["ok"] = bool(self.ok)
        return jsonable({
            "format_version": FORMAT_VERSION,
            "parameters": a.parameters_dict(),
            "parameters_si": a.parameters_dict(si=True),
            "per_recording": [r.to_dict() for r in p.per_recording],
            "loads_used": p.loads_used,
            "method": self.method,
            # sysid's wall time stays out: the JSON must not change between runs
            "methods": {name: (m.to_dict(timing=False) if name == "sysid" else m.to_dict())
                        for name, m in self.methods.items()},
            "paper_way": self.paper_way,
            "diagnostics": diag,
        })

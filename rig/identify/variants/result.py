"""The comparison's result: one row per model, the model picked and the verdict, JSON and figure.

:meth:`ModelComparison.to_dict` is the ``model_comparison`` of ``rig identify
--variants --json``::

    {"models": [{"model", "parameters": {name: {"value", "ci95"}}, "lack_of_fit_p",
                 "refused_reason", "log_likelihood", "n_params", "aic", "bic",
                 "lr_statistic", "lr_p"}, ...],
     "picked", "verdict", "ok", "alpha", "rule", "evaluations", "noise_measured_on"}

Parameters are in the paper's units (``ki_g_per_mm`` ... as identify's JSON;
a variant's strength under its field's name and unit, ``kp3_g_per_mm3``,
``fv_vmax_mm_per_s``, ``act_max_impulses``). ``log_likelihood`` is
``-X/2`` with ``X`` the weighted squared residual of :mod:`.problem`, up to
a constant shared by the models (the linear row's is the simulated linear
model's fit, the null of every likelihood-ratio test; its parameters,
lack of fit and verdict are identify's own). ``evaluations``: model evaluations
per fit (each one simulation of every recording); ``noise_measured_on``: the
model on whose residual the noise was measured (:mod:`.problem`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig.io.jsonable import jsonable

__all__ = ["RULE", "ModelComparison", "ModelRow"]


#: The comparison's rule, said in the JSON (rig.identify.variants.compare applies it).
RULE = ("likelihood ratio against the linear model at alpha/K each (K variants; chi2_1, or "
        "1/2 chi2_0 + 1/2 chi2_1 where the linear model is on the bound: fv-vmax, act-max); "
        "among accepted variants that reject the linear model, the smallest BIC; else the "
        "linear model if accepted; a variant not told from a refused linear model is refused "
        "with it; a model the adequacy rule refuses is listed with its reason")


@dataclass(frozen=True)
class ModelRow:
    """One model of the comparison (JSON-ready values, paper units)."""

    model: str
    parameters: dict
    lack_of_fit_p: float | None
    refused_reason: str | None
    log_likelihood: float | None
    n_params: int
    aic: float | None
    bic: float | None
    lr_statistic: float | None = None
    lr_p: float | None = None

    @property
    def accepted(self) -> bool:
        """The adequacy rule did not refuse it."""
        return self.refused_reason is None

    def to_dict(self) -> dict:
        """JSON form (one entry of ``model_comparison.models``)."""
        return jsonable({"model": self.model, "parameters": self.parameters,
                         "lack_of_fit_p": self.lack_of_fit_p,
                         "refused_reason": self.refused_reason,
                         "log_likelihood": self.log_likelihood, "n_params": self.n_params,
                         "aic": self.aic, "bic": self.bic, "lr_statistic": self.lr_statistic,
                         "lr_p": self.lr_p})


@dataclass(frozen=True, eq=False)
class ModelComparison:
    """Result of :func:`rig.identify.variants.compare_models`.

    Attributes
    ----------
    models : tuple of ModelRow
        ``linear`` first, then each variant in the order asked.
    picked : str
        The model the comparison picks (:mod:`.compare`'s rule).
    verdict : str
        The comparison's verdict in words.
    ok : bool
        The picked model is accepted by the adequacy rule (the CLI's exit 0).
    alpha : float
        Family-wise level of the likelihood-ratio tests.
    identify : IdentifyResult
        identify's own answer (the linear model).
    fits : dict
        Model name -> :class:`.fit.ModelFit` (not in the JSON).
    cost : dict
        Wall time (s) and model evaluations of each fit (the JSON has the
        evaluations only: same inputs, same JSON).
    """

    models: tuple
    picked: str
    verdict: str
    ok: bool
    alpha: float
    identify: object = field(repr=False)
    fits: dict = field(default_factory=dict, repr=False)
    cost: dict = field(default_factory=dict, repr=False)

    def row(self, name: str) -> ModelRow:
        """The row of one model."""
        for r in self.models:
            if r.model == name:
                return r
        raise KeyError(name)

    def to_dict(self) -> dict:
        """The JSON's ``model_comparison`` (module doc)."""
        return jsonable({"models": [r.to_dict() for r in self.models], "picked": self.picked,
                         "verdict": self.verdict, "ok": bool(self.ok), "alpha": self.alpha,
                         "rule": RULE,
                         "evaluations": {k: v["evaluations"] for k, v in self.cost.items()
                                         if isinstance(v, dict)},
                         "noise_measured_on": self.cost.get("noise_measured_on")})

    def document(self) -> dict:
        """The whole JSON of ``rig identify --variants``: identify's own answer
        (:meth:`IdentifyResult.to_dict`) with ``model_comparison`` (:meth:`to_dict`)."""
        d = self.identify.to_dict()
        d["model_comparison"] = self.to_dict()
        return d

    def _recorded(self) -> list:
        """(file, sample interval s, force N sign-corrected) of each recording compared."""
        datas = getattr(self.identify, "lever_data", None)
        if datas:                      # lever recordings (rig.identify.variants.lever)
            return [(d.name, d.interval_s, np.asarray(d.force_N, float)) for d in datas]
        return [(a.rec.file, a.rec.sample_interval_s, a.sign * np.asarray(a.rec.g_N, float))
                for a in self.identify.analyses]

    def plot(self, seconds: float = 2.0):
        """Each model's force drawn over each recording (first ``seconds``); returns the axes.

        The recorded force (sign-corrected, its mean removed) in grey and
        each fitted model in colour (``linear`` is the simulated linear fit of
        :mod:`.fit`, the likelihood-ratio tests' null), in g weight against s.
        """
        import matplotlib.pyplot as plt
        from rig.model import units
        recs = self._recorded()
        fig, axes = plt.subplots(len(recs), 1, figsize=(8, 2.4 * len(recs)), squeeze=False)
        for i, ((file, h, y), ax) in enumerate(zip(recs, axes[:, 0])):
            n = min(y.size, int(round(seconds / h)))
            t = np.arange(n) * h
            ax.plot(t, units.force_from_si(y[:n] - y.mean()), color="0.6", lw=0.8,
                    label="recording")
            for name, f in self.fits.items():
                if not f.forces:
                    continue
                g = f.forces[i]
                lab = name + (" (picked)" if name == self.picked else "")
                ax.plot(t, units.force_from_si(g[:n] - g.mean()), lw=1.0, label=lab)
            ax.set_ylabel("force (g)")
            ax.set_title(str(file), fontsize=8)
        axes[-1, 0].set_xlabel("time (s)")
        axes[0, 0].legend(fontsize=7, ncol=3)
        fig.tight_layout()
        return axes

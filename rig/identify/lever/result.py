"""The lever method's result: an IdentifyResult whose ``plot`` draws the model over the force.

:class:`LeverIdentifyResult` is an :class:`rig.identify.result.IdentifyResult`
(the same JSON: ``parameters`` in the paper's units with 95 % intervals,
``diagnostics``, ``method`` ``"lever-time"``); its :meth:`~LeverIdentifyResult.plot`
draws, for each recording, the measured force, the model's force (the fit's
F = Hx X + Hu U + F0) and the residual, and the imposed length below.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig.errors import ParameterError
from rig.identify.result import IdentifyResult

__all__ = ["LeverIdentifyResult"]


@dataclass(frozen=True, eq=False, repr=False)
class LeverIdentifyResult(IdentifyResult):
    """:class:`IdentifyResult` of lever recordings.

    ``analyses`` is empty (it holds a load's spectra); the lever fit
    (rig.identify.lever.fit.LeverFit, None when there was no start) and the
    fit's view of each recording (rig.identify.lever.model.LeverData) are
    ``lever_fit`` and ``lever_data``.
    """

    lever_fit: object = field(default=None, repr=False)
    lever_data: tuple = field(default=(), repr=False)

    @property
    def primary(self):
        """The time method's answer: always the answer of a lever result (with
        ``method="both"`` the frequency method beside it is a check, ``methods["freq"]``)."""
        return self.methods["time"]

    def __repr__(self) -> str:
        from rig.identify.result import parameter_lines
        head = (f"<IdentifyResult {self.method}: "
                + ("answer given" if self.ok else "NO answer (see diagnostics)")
                + f", {len(self.lever_data)} lever recording(s)")
        return "\n  ".join([head, *parameter_lines(self.parameters)]) + ">"

    def plot(self, ax=None, *, figure=0):
        """Draw recording ``figure`` (an index): force and model (top), length (bottom).

        Parameters
        ----------
        ax : sequence of two Axes, optional
            None: a new Figure (its own Agg canvas, never pyplot's).
        figure : int
            The recording's index.

        Returns
        -------
        numpy.ndarray of Axes
        """
        fit, datas = self.lever_fit, self.lever_data
        if (isinstance(figure, bool) or not isinstance(figure, (int, np.integer))
                or not 0 <= figure < len(datas)):
            raise ParameterError(f"figure = {figure!r} is not allowed; allowed: a recording's "
                                 f"index, 0 to {len(datas) - 1}", arguments=("figure",))
        from rig.analysis.drawing import subplots
        d = datas[int(figure)]
        if ax is None:
            _, ax = subplots(2, 1, sharex=True, figsize=(8, 5))
        top, bottom = ax[0], ax[1]
        top.plot(d.t_s, d.force_N * 1e3, lw=0.6, color="0.5", label="measured")
        if fit is not None:
            model = fit.fitted_N[int(figure)]
            top.plot(d.t_s, model * 1e3, lw=0.8, color="C0", label="model")
            top.plot(d.t_s, (d.force_N - model) * 1e3, lw=0.5, color="C3", label="residual")
        top.set_ylabel("force (mN)")
        top.legend(loc="upper right", fontsize="small")
        top.set_title(f"{d.name}: {self.method} ({'answer' if self.ok else 'NO answer'})")
        bottom.plot(d.t_s, d.x_m * 1e3, lw=0.6, color="C2")
        if d.stimulus_times_s.size:
            bottom.plot(d.stimulus_times_s, np.zeros(d.stimulus_times_s.size), "|",
                        color="k", ms=6, label="stimuli")
            bottom.legend(loc="upper right", fontsize="small")
        bottom.set_ylabel("length change (mm)")
        bottom.set_xlabel("time (s)")
        return np.asarray(ax)

"""Predicted twitch error of a run, known before simulating, and the automatic dt.

The engine equals the exact discrete map (rig.theory.discrete_map) to round-off
(``rig regress`` checks it), so the error a user gets from a twitch at a given
dt, integrator and node-mass rule is the map's twitch against the paper's
massless Eq. (7):

    predicted_max_rel_error = max_k |g_map(t_k) - g_Eq7(t_k)| / max_k |g_Eq7(t_k)|

over the record, transducer force (the figure ``rig regress`` reports as
``max_rel_error_continuous``). Both traces are computed by block doubling
(rig.theory.discrete_map.power_sequence; the closed form through the matrix
exponential of the realisation rig.theory.closed_form.impulse_response uses), so a
1 s twitch at dt = 1e-5 s (10^5 steps) takes a few ms.

:func:`auto_dt` picks the largest dt on a grid of divisors of the analysis
interval (1e-3/n s) whose predicted error is within a bound and whose node
masses leave a load mass 0 < M unchanged within 1 %.

Examples
--------
>>> from rig.model.params import Load, preset
>>> e = predicted_max_rel_error(preset("plantaris"), Load.from_paper_units(ke=66.0), 2e-5)
>>> bool(0.001 < e < 0.002)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from rig.theory import closed_form as cf
from rig.theory.discrete_map import map_twitch_fast, power_sequence, step_matrices
from rig.errors import ParameterError, check_range
from rig.model.builder import check_integrator, node_masses
from rig.model.params import Load, Muscle

#: Twitch record of the prediction, s (= rig.experiments.TWITCH_DURATION_S).
DEFAULT_DURATION_S = 1.0
#: The analysis interval the dt grid divides, s (= rig.experiments.ANALYSIS_INTERVAL_S).
ANALYSIS_INTERVAL_S = 1e-3
#: Default grid of auto_dt: 1e-3 s divided by these integers (1e-3 ... 1e-5 s).
GRID_DIVISORS = (1, 2, 4, 5, 8, 10, 20, 25, 40, 50, 100)
#: A node mass may exceed a load mass 0 < M by at most this fraction.
LOAD_MASS_TOLERANCE = 0.01


def nonlinear_reason(nonlinearity) -> str | None:
    """Why there is no predicted error for a run with variants (None for the linear model).

    The prediction is the exact map of the *linear* update against Eq. (7);
    no closed form exists for a variant, so ``predicted_max_rel_error`` is null
    and ``--dt auto`` (which chooses dt by this prediction) is refused.
    """
    if nonlinearity is None or nonlinearity.is_linear:
        return None
    return (f"no prediction with {nonlinearity.options()}: predicted_max_rel_error is the exact "
            "map of the linear model against Eq. (7), and a variant has no closed form")


def n_steps(duration_s: float, dt: float) -> int:
    """Steps of a record, as rig.model.stimulus.StimulusTrain.n_steps: max(1, round(duration/dt))."""
    return max(1, int(round(duration_s / dt)))


def fast_impulse_response(tf: tuple, dt: float, n: int) -> np.ndarray:
    """rig.theory.closed_form.impulse_response on t_k = k dt, k < n, by block doubling.

    Same controllable canonical realisation and the same y(0) = c b
    convention; the state is advanced by expm(A dt) in doubling blocks.
    """
    def trim(c):
        c = np.trim_zeros(np.atleast_1d(np.asarray(c, dtype=float)), "f")
        return c if c.size else np.array([0.0])

    num, den = trim(tf[0]), trim(tf[1])
    order = den.size - 1
    if num.size > order or den[0] == 0.0:
        raise ParameterError("transfer function must be strictly proper")
    if not np.any(num) or order == 0:
        return np.zeros(n)
    a = den[1:] / den[0]
    c = np.concatenate([np.zeros(order - num.size), num / den[0]])
    A = np.zeros((order, order))
    A[0, :] = -a
    A[1:, :-1] = np.eye(order - 1)
    x0 = np.zeros(order)
    x0[0] = 1.0
    return power_sequence(scipy.linalg.expm(A * dt), x0, n) @ c


def eq7_twitch(muscle: Muscle, load: Load, dt: float, n: int,
               masses: tuple[float, float] | None = None) -> np.ndarray:
    """Transducer-force twitch of Eq. (7) (or of the node-mass network) at k dt, N."""
    if masses is None:
        return fast_impulse_response(cf.tf_G(muscle, load), dt, n)
    return fast_impulse_response(cf.network_tf(muscle, load, masses[0], masses[1], "g"), dt, n)


def load_mass_excess(muscle: Muscle, load: Load, dt: float,
                     integrator: str = "implicitfast") -> float:
    """m2/M - 1 for a load mass M > 0 (0 when M = 0 or isometric): what the node mass adds."""
    if load.is_isometric or load.M == 0.0:
        return 0.0
    return node_masses(muscle, load, dt, integrator).m2 / load.M - 1.0


def node_mass_alters_load(muscle: Muscle, load: Load, dt: float,
                          integrator: str = "implicitfast",
                          tolerance: float = LOAD_MASS_TOLERANCE) -> bool:
    """True when the load node's mass exceeds a load mass 0 < M by more than ``tolerance``."""
    return load_mass_excess(muscle, load, dt, integrator) > tolerance


def predicted_max_rel_error(muscle: Muscle, load: Load, dt: float,
                            integrator: str = "implicitfast",
                            duration_s: float = DEFAULT_DURATION_S) -> float:
    """The twitch error a run will have: exact map vs the paper's massless Eq. (7).

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : str
        A key of rig.model.builder.ALL_INTEGRATORS (node masses follow its rule).
    duration_s : float
        Record length, s.

    Returns
    -------
    float
        max |g_map - g_Eq7| / max |g_Eq7| over the record (dimensionless);
        ``inf`` where the map diverges.
    """
    check_integrator(integrator)
    dt = check_range("dt", dt, "s", low=0.0)
    duration_s = check_range("duration", duration_s, "s", low=0.0)
    n = n_steps(duration_s, dt)
    g_map = map_twitch_fast(step_matrices(muscle, load, dt, integrator), n)
    g_cf = eq7_twitch(muscle, load, dt, n)
    err = float(np.max(np.abs(g_map - g_cf)) / np.max(np.abs(g_cf)))
    return err if math.isfinite(err) else math.inf


def dt_grid(divisors=GRID_DIVISORS) -> tuple[float, ...]:
    """Timesteps ANALYSIS_INTERVAL_S/n, s, largest first."""
    return tuple(ANALYSIS_INTERVAL_S / n for n in sorted(set(int(d) for d in divisors)))


def divides_analysis_interval(dt: float) -> bool:
    """True when ANALYSIS_INTERVAL_S/dt is an integer (to 1e-9 relative)."""
    r = ANALYSIS_INTERVAL_S / dt
    return r >= 1.0 - 1e-9 and abs(r - round(r)) <= 1e-9 * r


@dataclass(frozen=True)
class DtChoice:
    """The timestep :func:`auto_dt` picked.

    Attributes
    ----------
    dt_s : float
        Timestep, s.
    predicted_max_rel_error : float
        Its predicted twitch error (fraction of the peak).
    node_mass_m1_kg, node_mass_m2_kg : float or None
        Node masses at that dt, kg (m2 None when isometric).
    """

    dt_s: float
    predicted_max_rel_error: float
    node_mass_m1_kg: float
    node_mass_m2_kg: float | None


def auto_dt(muscle: Muscle, load: Load, integrator: str = "implicitfast",
            max_error: float = 0.005, grid=None,
            duration_s: float = DEFAULT_DURATION_S) -> DtChoice:
    """Largest dt on a grid whose predicted twitch error is within ``max_error``.

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    integrator : str
        A key of rig.model.builder.ALL_INTEGRATORS.
    max_error : float
        Bound on :func:`predicted_max_rel_error`, a fraction (0.005 = 0.5 %).
    grid : sequence of float, optional
        Candidate timesteps, s, each dividing ANALYSIS_INTERVAL_S (default
        :func:`dt_grid`: 1e-3 ... 1e-5 s). Tried largest first.
    duration_s : float
        Record length of the prediction, s.

    Returns
    -------
    DtChoice

    Raises
    ------
    ParameterError
        For a grid value that does not divide the analysis interval, or when
        no grid value meets the bound (the message names the smallest error
        reached).
    """
    check_integrator(integrator)
    max_error = check_range("max_error", max_error, "(fraction)", low=0.0)
    grid = dt_grid() if grid is None else tuple(grid)
    for dt in grid:
        check_range("dt", dt, "s", low=0.0)
        if not divides_analysis_interval(dt) or dt > ANALYSIS_INTERVAL_S:
            raise ParameterError(f"dt = {dt:g} s in the grid does not divide the analysis "
                                 f"interval {ANALYSIS_INTERVAL_S:g} s; allowed: "
                                 f"{ANALYSIS_INTERVAL_S:g}/n s for an integer n >= 1")
    best = math.inf
    for dt in sorted(grid, reverse=True):
        if node_mass_alters_load(muscle, load, dt, integrator):
            continue
        err = predicted_max_rel_error(muscle, load, dt, integrator, duration_s)
        best = min(best, err)
        if err <= max_error:
            nm = node_masses(muscle, load, dt, integrator)
            return DtChoice(dt_s=dt, predicted_max_rel_error=err, node_mass_m1_kg=nm.m1,
                            node_mass_m2_kg=None if load.is_isometric else nm.m2)
    raise ParameterError(
        f"max_error = {100 * max_error:g} % is out of reach on the dt grid "
        f"({min(grid):g} ... {max(grid):g} s): the smallest predicted twitch error is "
        f"{100 * best:.3g} %; allowed: a larger max_error or a finer grid")


#: Default bound on the predicted twitch error, a fraction of the peak (``--max-error 0.5%``).
DEFAULT_MAX_ERROR = 0.005


@dataclass(frozen=True)
class Prediction:
    """The timestep of a run and its predicted twitch error, known before it runs.

    Attributes
    ----------
    dt_s : float
        Timestep, s (chosen by :func:`auto_dt` for ``dt="auto"``).
    predicted_max_rel_error : float or None
        :func:`predicted_max_rel_error` at ``dt_s`` (fraction of the peak);
        None with a nonlinear variant, which has no closed form.
    max_error : float
        The bound it was held to (fraction of the peak).
    reason : str or None
        Why there is no prediction (:func:`nonlinear_reason`).
    """

    dt_s: float
    predicted_max_rel_error: float | None
    max_error: float
    reason: str | None = None

    def to_dict(self) -> dict:
        """The JSON keys of a run's prediction (``predicted_max_rel_error``, ``max_error``)."""
        d = {"predicted_max_rel_error": self.predicted_max_rel_error,
             "max_error": self.max_error}
        if self.reason:
            d["predicted_max_rel_error_reason"] = self.reason
        return d


def resolve_dt(muscle: Muscle, load: Load, dt, integrator: str = "implicitfast", *,
               max_error: float = DEFAULT_MAX_ERROR, duration_s: float = DEFAULT_DURATION_S,
               nonlinearity=None) -> Prediction:
    """The timestep of one condition and its predicted twitch error.

    Parameters
    ----------
    muscle, load : Muscle, Load
        SI.
    dt : float or "auto"
        Timestep, s. ``"auto"``: the largest step on the grid 1e-3/n s whose
        predicted error is within ``max_error`` (:func:`auto_dt`).
    integrator : str
        A key of rig.model.builder.ALL_INTEGRATORS.
    max_error : float
        Bound on the predicted error, a fraction of the peak in (0, 1]; a
        given ``dt`` whose predicted error exceeds it is refused, naming the
        largest step that would do; 1 accepts any error knowingly.
    duration_s : float
        Record length, s; the prediction covers at most its first second.
    nonlinearity : rig.model.nonlinearity.Nonlinearity, optional
        With a variant on there is no prediction (:func:`nonlinear_reason`) and
        ``dt="auto"`` is refused.

    Returns
    -------
    Prediction

    Raises
    ------
    ParameterError
        Naming ``dt`` or ``max_error`` (the command line names ``--dt``,
        ``--max-error``), or the engine's limits (rig.model.limits).

    Examples
    --------
    >>> from rig.model.params import Load, preset
    >>> p = resolve_dt(preset("plantaris"), Load.from_paper_units(ke=66.0), "auto")
    >>> p.dt_s <= 1e-3 and p.predicted_max_rel_error <= p.max_error
    True
    """
    from rig.model.limits import check_engine_limits
    try:
        bad = not 0.0 < float(max_error) <= 1.0
    except (TypeError, ValueError):
        bad = True
    if bad:
        raise ParameterError(f"max_error={max_error!r} is out of range; allowed: a fraction of "
                             "the peak > 0 and <= 1 (0.005 = 0.5 %; 1 accepts any error)",
                             arguments=("max_error",))
    max_error = float(max_error)
    auto = isinstance(dt, str) and dt.strip().lower() == "auto"
    if not auto:
        if isinstance(dt, str) or isinstance(dt, bool):
            raise ParameterError(f"dt={dt!r} is not a timestep; allowed: a number of seconds "
                                 '> 0 and <= 0.001, or dt="auto"', arguments=("dt",))
        dt = check_range("dt", dt, "s", low=0.0)
    reason = nonlinear_reason(nonlinearity)
    if reason:
        if auto:
            raise ParameterError(
                f"dt={dt!r} is not available with {nonlinearity.names()}: it chooses the step by "
                "the linear model's predicted twitch error, which a variant does not have; "
                "allowed: a fixed dt (the default 2e-05 s keeps the variants within 0.5 % of "
                "an independent solution, docs/nonlinear-variants.md)",
                arguments=("dt", *nonlinearity.active))
        check_engine_limits(muscle, load, dt, integrator=integrator)
        return Prediction(dt_s=dt, predicted_max_rel_error=None, max_error=max_error,
                          reason=reason)
    duration_s = min(duration_s, 1.0) if duration_s > 0 else 1.0

    def largest() -> DtChoice:
        try:
            return auto_dt(muscle, load, integrator, max_error, duration_s=duration_s)
        except ParameterError as exc:
            raise ParameterError(f"max_error={max_error!r} cannot be met: "
                                 + str(exc).split(": ", 1)[-1],
                                 arguments=("max_error",)) from None

    if auto:
        choice = largest()
        return Prediction(dt_s=choice.dt_s, predicted_max_rel_error=choice.predicted_max_rel_error,
                          max_error=max_error)
    check_engine_limits(muscle, load, dt, integrator=integrator)
    err = predicted_max_rel_error(muscle, load, dt, integrator, duration_s)
    if err > max_error and max_error < 1.0:       # max_error 1 accepts any error knowingly
        best = largest()
        raise ParameterError(
            f"dt={dt!r}: the predicted twitch error is {100 * err:.3g} % of the peak, more "
            f"than max_error={max_error!r}; allowed: dt <= {best.dt_s:g} s (predicted "
            f'{100 * best.predicted_max_rel_error:.3g} %), dt="auto", or a larger max_error '
            "(1, that is 100 %, accepts any error)", arguments=("dt", "max_error"))
    return Prediction(dt_s=dt, predicted_max_rel_error=err, max_error=max_error)

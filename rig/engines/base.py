"""What every engine takes and gives: the Condition, and the Recording built from its logs.

The engines (:mod:`rig.engines.mujoco`, :mod:`rig.engines.lti`, :mod:`rig.engines.mjx`)
share these, so that a condition means the same thing to each and their
recordings agree field for field.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from rig.errors import ParameterError, check_range
from rig.io.recording import RECORDING_FORMAT_VERSION, Recording
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Load, Muscle
from rig.model.stimulus import StimulusTrain
from rig.version import __version__

#: A muscle length change beyond this is taken as divergence, m (real ones are mm).
DIVERGENCE_LIMIT_M = 1.0

#: ``progress(steps_done, steps_total)``, called after each chunk.
ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class Condition:
    """One simulated experiment: a muscle, a load and a stimulus train.

    Attributes
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    stimulus : StimulusTrain
        The stimuli.
    dt : float
        Timestep, s.
    integrator : str
        ``"implicitfast"`` (default), ``"implicit"``, ``"euler"`` or ``"rk4"``
        (rig.model.builder.ALL_INTEGRATORS; the last two with heavier node
        masses; the mjx engine runs all but ``"implicit"``).
    name : str
        Label used in messages and files.
    average_steps : int
        Log the mean of each block of this many steps (1: every step). The
        stimulus counts are summed over the same blocks, so a frequency
        response of the averaged signals is unbiased (rig.analysis.spectra).
    nonlinearity : Nonlinearity
        Nonlinear variants of the muscle and load (rig.model.nonlinearity);
        default all off, the linear model.

    Examples
    --------
    >>> import rig
    >>> cond = rig.Condition(rig.preset("plantaris"), rig.Load.from_paper_units(ke=66),
    ...                      rig.poisson_train(20.0, 2.0, seed=0), average_steps=50)
    >>> rec = rig.simulate(cond, engine="lti")          # one Condition in, one Recording out
    >>> rec.sample_interval_s, rec.g_N.size             # 50 steps of 2e-5 s per sample
    (0.001, 2000)
    """

    muscle: Muscle
    load: Load
    stimulus: StimulusTrain
    dt: float = DEFAULT_DT
    integrator: str = "implicitfast"
    name: str = ""
    average_steps: int = 1
    nonlinearity: Nonlinearity = LINEAR

    def __repr__(self) -> str:
        nl = getattr(self, "nonlinearity", LINEAR)
        variants = "" if nl.is_linear else f", variants {', '.join(nl.active)}"
        return (f"<Condition {self.name!r}: {self.load!r}, {self.stimulus.describe()}, dt "
                f"{self.dt:g} s {self.integrator}, average_steps {self.average_steps}{variants}"
                f"\n {self.muscle!r}>")

    def __post_init__(self) -> None:
        """Every field checked once, here: the engines trust a Condition."""
        check_muscle_load(self.muscle, self.load)
        if not isinstance(self.stimulus, StimulusTrain):
            raise TypeError(f"stimulus={self.stimulus!r} is not a StimulusTrain; allowed: "
                            "rig.single_stimulus(...), rig.poisson_train(...), "
                            "rig.regular_train(...)")
        if isinstance(self.dt, (bool, str)) or not isinstance(self.dt, numbers.Real):
            raise TypeError(f"dt={self.dt!r} is not a number of seconds")
        check_range("dt", self.dt, "s", low=0.0)
        if not isinstance(self.integrator, str):
            raise TypeError(f"integrator={self.integrator!r} is not a name; allowed: "
                            "'implicitfast', 'implicit' (rig.model.builder.ALL_INTEGRATORS)")
        if not isinstance(self.name, str):
            raise TypeError(f"name={self.name!r} is not a str")
        avg = self.average_steps
        if isinstance(avg, bool) or not isinstance(avg, numbers.Integral) or avg < 1:
            raise ParameterError(f"average_steps = {avg!r} is out of range; "
                                 "allowed: an integer >= 1", arguments=("average_steps",))
        if not isinstance(self.nonlinearity, Nonlinearity):
            raise TypeError(f"nonlinearity={self.nonlinearity!r} is not a Nonlinearity; "
                            "allowed: rig.model.nonlinearity.Nonlinearity (LINEAR: none)")


def check_muscle_load(muscle, load) -> None:
    """TypeError naming ``muscle`` or ``load`` when either is of the wrong type (or swapped)."""
    if isinstance(muscle, Load) and isinstance(load, Muscle):
        raise TypeError("muscle and load are swapped: the arguments are (muscle, load), e.g. "
                        "(rig.preset('plantaris'), rig.Load.from_paper_units(ke=66))")
    if not isinstance(muscle, Muscle):
        raise TypeError(f"muscle={muscle!r} is not a Muscle; allowed: rig.preset('plantaris') "
                        "or rig.Muscle(ki=..., kp=..., B=..., C=..., beta=...) (SI)")
    if not isinstance(load, Load):
        raise TypeError(f"load={load!r} is not a Load; allowed: rig.Load.from_paper_units"
                        "(ke=66, M=300), rig.Load(ke=...) (SI) or rig.Load.isometric()")


def check_variants(cond: Condition, engine: str = "mujoco") -> None:
    """Refuse, before a run, variants the engine or the condition cannot carry (exit 2).

    ``lti`` is exact for the linear model only; ``mjx`` ignores tendon
    polynomials; friction needs a moving load mass; polynomials need MuJoCo
    >= 3.7.0; and a polynomial that loses its sign within the range the linear
    model reaches for this train (rig.theory.reference.linear_ranges) is
    refused: an element that softens toward its root stretches at least as far
    as the linear one. The run's own range is checked after it (exit 3).
    """
    nl = getattr(cond, "nonlinearity", LINEAR)
    if nl.is_linear:
        return
    if engine == "lti":
        raise ParameterError(f'{nl.names()} with engine="lti": the lti engine is the exact map '
                             'of the linear model only; allowed: engine="mujoco"',
                             arguments=nl.active)
    if engine == "mjx" and nl.polynomial:
        raise ParameterError(f'{nl.names(nl.polynomial)} with engine="mjx": MJX (mujoco-mjx '
                             "3.17) silently ignores tendon polynomial stiffness and damping; "
                             'allowed: engine="mujoco"', arguments=nl.polynomial)
    nl.check_load(cond.load)
    nl.check_mujoco(mujoco.__version__)
    if nl.polynomial:
        from rig.theory.reference import linear_ranges
        stim = cond.stimulus
        nl.check_ranges(cond.muscle, linear_ranges(cond.muscle, cond.load,
                                                   stim.quantized_times(cond.dt),
                                                   stim.n_steps(cond.dt) * cond.dt),
                        before_run=True)


def check_condition(cond: Condition, engine: str = "mujoco") -> None:
    """Preflight of one Condition before any work: variants, engine limits, then size.

    What a run checks before it allocates anything: the variants the engine
    can carry (:func:`check_variants`), the engine's limits for one stimulus
    per step, the memory the record needs (rig.model.limits.check_run_size),
    then the limits for the most stimuli that fall on one step of this train.
    :func:`rig.twitch` and :func:`rig.response` run it; :func:`simulate` does
    not, so that a condition beyond the limits can still be run to see it fail.

    Raises
    ------
    ParameterError
        Naming the argument (``dt``, ``C``, ``M``, ``duration_s``) and what is allowed.
    """
    from rig.model.limits import check_engine_limits, check_run_size
    check_variants(cond, engine)
    check_engine_limits(cond.muscle, cond.load, cond.dt, integrator=cond.integrator)
    stim = cond.stimulus
    check_run_size(stim.duration_s, cond.dt, average_steps=cond.average_steps,
                   rate_hz=(stim.times_s.size / stim.duration_s))
    idx = stim.step_indices(cond.dt)
    most = int(np.max(np.unique(idx, return_counts=True)[1])) if idx.size else 1
    check_engine_limits(cond.muscle, cond.load, cond.dt, max_stimuli_per_step=most,
                        integrator=cond.integrator)


#: Margin on the linear model's series extension when sizing the load node for --ki2/--ki3.
SERIES_REACH_MARGIN = 1.5


def build_condition(cond: Condition):
    """The compiled rig of one condition (rig.model.builder.build), variants included.

    A stiffening series spring (``--ki2``/``--ki3``) on a light load makes the
    undamped load node stiffer than its mass was sized for; node 2 is then
    sized by the spring's largest tangent stiffness over the linear model's
    series extension for this train, times SERIES_REACH_MARGIN (an over-estimate
    for a stiffening spring, so on the stable side).
    """
    from rig.model.builder import build
    from rig.model.polynomial import max_tangent
    nl = getattr(cond, "nonlinearity", LINEAR)
    ks = None
    if (nl.ki2 or nl.ki3) and not cond.load.is_isometric:
        from rig.theory.reference import linear_ranges
        stim = cond.stimulus
        lo, hi = linear_ranges(cond.muscle, cond.load, stim.quantized_times(cond.dt),
                               stim.n_steps(cond.dt) * cond.dt)["x2"]
        ks = max_tangent(cond.muscle.ki, nl.ki2, nl.ki3, SERIES_REACH_MARGIN * lo,
                         SERIES_REACH_MARGIN * hi)
    return build(cond.muscle, cond.load, cond.dt, cond.integrator, nl, series_stiffness=ks)


def logged_ranges(x1: np.ndarray, x: np.ndarray, interval_s: float, isometric: bool) -> dict:
    """Ranges of x2, x1 (m) and x1' (m/s, from successive samples) a run reached."""
    x2 = -x1 if isometric else x - x1
    v1 = np.diff(x1) / interval_s if x1.size > 1 else np.zeros(1)
    return {k: (float(np.min(v)), float(np.max(v))) for k, v in
            (("x2", x2), ("x1", x1), ("v1", v1))}


def recording_from_logs(cond: Condition, masses, binned: np.ndarray, x1, x, act, *,
                        engine: str = "mujoco") -> Recording:
    """The Recording of one condition from its logged x1, x and active force.

    One builder for every engine (mujoco, lti, mjx), so that fields and meta
    keys agree; ``masses`` is the rig.model.builder.NodeMasses simulated;
    ``binned`` the stimuli per sample, rig.model.stimulus.stimulus_counts.
    """
    muscle, load = cond.muscle, cond.load
    nl = getattr(cond, "nonlinearity", LINEAR)
    f = muscle.ki * (x - x1)                      # Eq. (20): f = ki*x2
    if nl.ki2 or nl.ki3:
        f = nl.series_force(muscle.ki, x - x1)    # the series spring's own law
    if not nl.is_linear and x1.size:
        nl.check_ranges(muscle, logged_ranges(x1, x, cond.dt * cond.average_steps,
                                              load.is_isometric), before_run=False)
    g = f.copy() if load.is_isometric else -load.ke * x   # Eq. (6)
    avg = cond.average_steps
    m = binned.size
    meta = {
        "format_version": RECORDING_FORMAT_VERSION, "engine": engine,
        "name": cond.name, "dt_s": cond.dt, "integrator": cond.integrator,
        "mujoco_version": mujoco.__version__, "rig_version": __version__,
        "seed": cond.stimulus.seed, "stimulus": cond.stimulus.describe(),
        "stimulus_kind": cond.stimulus.kind, "rate_hz": cond.stimulus.rate_hz,
        "node_mass_m1_kg": masses.m1,
        "node_mass_m2_kg": None if load.is_isometric else masses.m2,
        "average_steps": avg, "sample_interval_s": cond.dt * avg,
        "nonlinearity": nl.to_dict(),
    }
    return Recording(time_s=np.arange(m) * cond.dt * avg, g_N=g, f_N=f, x_m=x, x1_m=x1,
                     active_N=act, stimulus_counts=binned,
                     stimulus_times_s=cond.stimulus.quantized_times(cond.dt),
                     muscle=muscle, load=load, meta=meta)

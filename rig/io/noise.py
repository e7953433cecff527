"""Measurement noise on a recording: the one rule behind ``rig response --noise``.

White Gaussian noise on the transducer force, its standard deviation a
fraction of the noise-free force's over the train (the silent tail
excluded), its stream from the train's seed and the load
(:func:`noise_seed_sequence`), or from an explicit noise seed. The
command, :meth:`rig.io.recording.Recording.with_noise` and the workflows all
call :func:`add_noise`, so a notebook makes exactly what the command makes.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import replace

import numpy as np

from rig.errors import ParameterError
from rig.model.params import Load

__all__ = ["add_noise", "noise_seed_sequence"]


def _check_seed(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ParameterError(f"{name}={value!r} is not an integer >= 0; allowed: an integer "
                             "from 0 to 2**63 - 1", arguments=(name,))
    return int(value)


def noise_seed_sequence(seed: int, load: Load, noise_seed: int | None = None) -> np.random.SeedSequence:
    """The seed sequence of a recording's noise: derived from the train's seed and the load.

    ``SeedSequence([seed, 1, *load words])``, where the load words are the exact
    bits of its SI values (ke, M, D; float64), so that recordings of one study
    under different loads carry independent noise (``rig identify``'s joint fit
    assumes it), while the same seed and load under another muscle or duration
    carry the same noise stream (common random numbers across muscles). With
    ``noise_seed`` given, ``SeedSequence([noise_seed, 2])`` instead, whatever
    the load.

    Examples
    --------
    >>> from rig.model.params import Load
    >>> a = noise_seed_sequence(7, Load(ke=196.0)).generate_state(1)
    >>> b = noise_seed_sequence(7, Load.isometric()).generate_state(1)
    >>> bool(a[0] != b[0])
    True
    """
    if noise_seed is not None:
        return np.random.SeedSequence([int(noise_seed), 2])
    words = []
    for v in (load.ke, load.M, load.D):
        bits = int(np.float64(v).view(np.uint64))
        words += [bits & 0xFFFFFFFF, bits >> 32]
    return np.random.SeedSequence([int(seed), 1, *words])


def _std(x) -> float:
    """``np.std(x)`` without squaring tiny numbers: scaled by a power of two first.

    Below ~1e-154 N a force's square underflows and ``np.std`` returns 0
    (no noise at all). Scaling by ``2**-e`` (e the exponent of max|x|) and
    back is exact in float64, so for ordinary forces the result is
    bit-for-bit ``np.std(x)``.

    Examples
    --------
    >>> float(_std(np.array([0.0, 2e-200]))) == 1e-200
    True
    """
    x = np.asarray(x, dtype=float)
    top = float(np.max(np.abs(x))) if x.size else 0.0
    if top == 0.0 or not math.isfinite(top):
        return float(np.std(x))
    e = math.frexp(top)[1]
    return math.ldexp(float(np.std(np.ldexp(x, -e))), e)


def add_noise(rec, noise_fraction: float, seed: int, *, noise_seed: int | None = None):
    """The recording with seeded white Gaussian noise on the transducer force.

    Parameters
    ----------
    rec : rig.io.recording.Recording
        A noise-free recording.
    noise_fraction : float
        Standard deviation of the noise as a fraction of that of the
        noise-free force over the train (the silent tail excluded), in [0, 1];
        0 returns ``rec`` itself (``--noise 5%`` is 0.05).
    seed : int
        The train's seed: with the load, it derives the noise stream
        (:func:`noise_seed_sequence`).
    noise_seed : int, optional
        Seed of the noise stream instead of the derived one (``--noise-seed``).

    Returns
    -------
    rig.io.recording.Recording
        With the noisy ``g_N``; the meta records ``noise_fraction``,
        ``noise_sd_N`` (N) and ``noise_seed`` (null when derived).
    """
    try:
        fraction = float(noise_fraction)
    except (TypeError, ValueError):
        fraction = math.nan
    if not 0.0 <= fraction <= 1.0:
        raise ParameterError(f"noise_fraction={noise_fraction!r} is out of range; allowed: a "
                             "fraction >= 0 and <= 1 (0.05 = 5 % of the force's std)",
                             arguments=("noise_fraction",))
    seed = _check_seed("seed", seed)
    if noise_seed is not None:
        noise_seed = _check_seed("noise_seed", noise_seed)
    if fraction == 0.0:
        return rec
    last = rec.stimulus_times_s.max() if rec.stimulus_times_s.size else rec.time_s[-1]
    train = rec.g_N[rec.time_s <= last]
    sd = fraction * _std(train if train.size > 1 else rec.g_N)
    rng = np.random.default_rng(noise_seed_sequence(seed, rec.load, noise_seed))
    g = rec.g_N + sd * rng.standard_normal(rec.g_N.size)
    meta = {**rec.meta, "noise_fraction": fraction, "noise_sd_N": sd,
            "noise_seed": noise_seed}
    return replace(rec, g_N=g, meta=meta)

"""Damage to the force itself that no fit can see: a clipped transducer, a mirrored spectrum.

Both are checks of the recorded force alone, made before any fit is trusted
(:mod:`rig.identify.adequacy.checks` turns a finding into a rejection without a
p-value):

* :func:`clipped` - a transducer or amplifier at full scale: the force sits at its
  extreme value in many separate runs of samples. The lack-of-fit test cannot see it
  (for a random train the clipped part behaves like noise).
* :func:`mirrored` - the top of the spectrum holds a mirror of the response (every
  other sample zeroed, an interleaved channel), or aliasing: outside any fitted band.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CLIPPED_FRACTION", "CLIPPED_RUNS", "MIRROR_MIN_BINS", "MIRROR_RATIO", "clipped",
           "mirrored"]

#: A force at its extreme value (within 1e-9 of its range) in more than this
#: fraction of its samples is clipped (a continuous signal's extreme is one sample;
#: a 12-bit ADC's a few in 64 000).
CLIPPED_FRACTION = 1e-3
#: ... and reaches it in at least this many separate runs of samples.
CLIPPED_RUNS = 5

def clipped(force_N) -> str | None:
    """Why a force looks clipped (module doc), or None.

    Examples
    --------
    >>> t = np.linspace(0.0, 100.0, 20000)
    >>> clipped(np.sin(t)) is None
    True
    >>> clipped(np.minimum(np.sin(t), 0.5))[:33]
    'sits at its largest value (0.5 N)'
    >>> clipped(np.concatenate([np.zeros(500), 1.0 + np.sin(t)])) is None   # at rest, once
    True
    """
    g = np.asarray(force_N, dtype=float)
    tol = 1e-9 * float(np.ptp(g))
    for name, v, at in (("largest", float(g.max()), g >= g.max() - tol),
                        ("smallest", float(g.min()), g <= g.min() + tol)):
        n = int(np.count_nonzero(at))
        runs = int(np.count_nonzero(np.diff(at.astype(np.int8)) == 1)) + int(at[0])
        # many separate visits: a noise-free record at rest before its first stimulus
        # sits at one value too, but in one run
        if runs >= CLIPPED_RUNS and n > CLIPPED_FRACTION * g.size:
            return (f"sits at its {name} value ({v:.4g} N) in {100.0 * n / g.size:.3g} % of its "
                    "samples: a transducer or amplifier at full scale (clipped); the linear "
                    "model does not describe it")
    return None


#: The top of a force's spectrum (the last 0.5 % of its bins below the Nyquist frequency,
#: at least :data:`MIRROR_MIN_BINS`) holds more than this times the median power of the
#: bins from half to 90 % of the Nyquist frequency: not noise, not a muscle's response
#: (which falls with frequency), but a mirror of the low-frequency response (module doc).
MIRROR_RATIO = 30.0
#: Fewest bins in the top band (a median over fewer is too noisy to judge).
MIRROR_MIN_BINS = 16


def mirrored(force_N) -> str | None:
    """Why the top of a force's spectrum looks like a mirror of its bottom, or None.

    A force with every other sample zeroed (an interleaved channel),
    ``g[n] (1 + (-1)**n) / 2``, has the spectrum ``(G(f) + G(f - fs/2)) / 2``:
    half the response where it belongs and its mirror image at ``fs/2 - f``,
    outside any fitted band. A muscle's response falls with frequency and
    white noise is flat, so the median power of the top bins is at most about
    that of the bins from fs/4 to 0.45 fs; the mirror puts the response near DC,
    far above both, there. Aliased high-frequency content does the same.

    Examples
    --------
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(0)
    >>> u = (rng.random(20000) < 0.02).astype(float)          # a Poisson train, 1 kHz
    >>> g = lfilter([1.0], [1.0, -1.95, 0.951], u) + 0.01 * rng.standard_normal(u.size)
    >>> mirrored(g) is None
    True
    >>> g[1::2] = 0.0
    >>> mirrored(g)[:40]
    'has 1.7e+05 times the power of its mid-b'
    """
    g = np.asarray(force_N, dtype=float)
    n = g.size // 2
    top = max(MIRROR_MIN_BINS, n // 200)
    if n < 8 * top:
        return None
    P = np.abs(np.fft.rfft(g - g.mean())) ** 2
    mid = float(np.median(P[n // 2:int(0.9 * n)]))
    hi = float(np.median(P[n - top:n]))
    if not (mid > 0.0 and hi > MIRROR_RATIO * mid):
        return None
    return (f"has {hi / mid:.3g} times the power of its mid-band at the top of its spectrum "
            "(just below the Nyquist frequency), where neither noise nor a muscle's response "
            "puts it: a mirror of the response (every other sample zeroed, an interleaved "
            "channel?) or aliasing; the model does not describe it")

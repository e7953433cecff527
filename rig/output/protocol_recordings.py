"""The lever protocols' Recordings under their file names (``rig protocol``'s files).

The Recordings are the results' own (:mod:`rig.protocols.recordings`:
``IsovelocityResult.recordings``, ``IsotonicResult.recordings``,
``ImpedanceResult.recording``); here each gets the name ``rig protocol``
writes it under: ``protocol-ramp<n>.<fmt>``, ``protocol-clamp<n>.<fmt>``
(numbered from 1 in the result's order), ``protocol.<fmt>``.
"""

from __future__ import annotations

from rig.errors import ParameterError

__all__ = ["lever_recordings"]


def lever_recordings(name: str, res, muscle, fmt: str) -> dict:
    """File name -> Recording for a lever protocol's result (``{}`` if it has no runs).

    Parameters
    ----------
    name : str
        The protocol: "isovelocity", "isotonic" or "impedance" (others: ``{}``).
    res : IsovelocityResult, IsotonicResult or ImpedanceResult
    muscle : Muscle
        The parameters the protocol ran with; must be the result's own
        (``res.muscle``), which the Recordings carry.
    fmt : str
        The files' extension ("npz", "csv", "nwb", "ddf").

    Raises
    ------
    ParameterError
        ``muscle`` is not the one the result ran with.
    """
    if name not in ("isovelocity", "isotonic", "impedance"):
        return {}
    if muscle != res.muscle:
        raise ParameterError(f"muscle = {muscle!r} is not the muscle this {name} result ran "
                             f"with ({res.muscle!r}); allowed: the result's own (res.muscle)",
                             arguments=("muscle",))
    if name == "impedance":
        return {f"protocol.{fmt}": res.recording}
    stem = "ramp" if name == "isovelocity" else "clamp"
    return {f"protocol-{stem}{n}.{fmt}": rec for n, rec in enumerate(res.recordings, start=1)}

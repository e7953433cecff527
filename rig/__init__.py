"""The virtual muscle rig: Bawa, Mannard & Stein (1976) as a MuJoCo model.

Public names are re-exported here, one per line, and loaded on first use, so
that ``import rig`` (and the ``rig`` command's start-up, where Ctrl-C must be
handled) stays cheap.

Layers, lowest first (each imports only those before it):

* :mod:`.errors` - the exception hierarchy (``RigError``, ``ParameterError``, ...);
* :mod:`.version` - the version, from the installed package's metadata;
* :mod:`.model` - units, parameters, stimulus trains, the MJCF builder, the variants;
* :mod:`.analysis` - spectra, fits and twitch features of recorded signals;
* :mod:`.theory` - the closed form and everything exact that never touches MuJoCo;
* :mod:`.io` - recordings and the files they come in;
* :mod:`.engines` - a Condition in, a Recording out (MuJoCo, lti, mjx);
* :mod:`.identify` - a muscle's parameters from recordings, with 95 % intervals;
* :mod:`.protocols` - the lab's lever protocols: work loops, tetanus, force-frequency;
* :mod:`.workflows` - the experiments the commands run, and the sweeps;
* :mod:`.output` - figures, reports and videos of the workflows' results;
* :mod:`.cli` - the ``rig`` command, a thin layer over the above.
"""

__version__ = "0.2.0"

_EXPORTS = {
    "Condition": ("rig.engines", "Condition"),
    "DivergenceError": ("rig.errors", "DivergenceError"),
    "FrequencyResponse": ("rig.analysis.response", "FrequencyResponse"),
    "IdentifyResult": ("rig.identify.result", "IdentifyResult"),
    "InputRecording": ("rig.io.input_recording", "InputRecording"),
    "Load": ("rig.model.params", "Load"),
    "Muscle": ("rig.model.params", "Muscle"),
    "ParameterError": ("rig.errors", "ParameterError"),
    "Recording": ("rig.io.recording", "Recording"),
    "RigError": ("rig.errors", "RigError"),
    "analyze": ("rig.protocols.analyze", "analyze"),
    "closed_form": ("rig.theory.closed_form", None),
    "fit_eq8": ("rig.analysis.api", "fit_eq8"),
    "frequency_response": ("rig.analysis.api", "frequency_response"),
    "identify": ("rig.identify", None),          # the package, callable: rig.identify(inputs)
    "poisson_train": ("rig.model.stimulus", "poisson_train"),
    "preset": ("rig.model.params", "preset"),
    "protocols": ("rig.protocols", None),
    "regular_train": ("rig.model.stimulus", "regular_train"),
    "response": ("rig.workflows.prepared", "response"),
    "simulate": ("rig.engines", "simulate"),
    "single_stimulus": ("rig.model.stimulus", "single_stimulus"),
    "sweep": ("rig.cli.sweep", "sweep"),
    "twitch": ("rig.workflows.prepared", "twitch"),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    import importlib
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'rig' has no attribute {name!r}") from None
    mod = importlib.import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)

"""The virtual muscle rig: Bawa, Mannard & Stein (1976) as a MuJoCo model.

Public names are re-exported here, one per line; the modules hold the rest.
"""

__version__ = "0.1.0"

from . import closed_form  # noqa: E402
from .errors import DivergenceError  # noqa: E402
from .errors import ParameterError  # noqa: E402
from .errors import RigError  # noqa: E402
from .params import Load  # noqa: E402
from .params import Muscle  # noqa: E402
from .params import preset  # noqa: E402
from .recording import Recording  # noqa: E402
from .stimulus import poisson_train  # noqa: E402
from .stimulus import regular_train  # noqa: E402
from .stimulus import single_stimulus  # noqa: E402

__all__ = [
    "DivergenceError",
    "Load",
    "Muscle",
    "ParameterError",
    "Recording",
    "RigError",
    "closed_form",
    "poisson_train",
    "preset",
    "regular_train",
    "single_stimulus",
]

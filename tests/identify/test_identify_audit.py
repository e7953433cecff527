"""The edges issue 21's hostile audit found at identify's door and in its inputs (section 4).

Each case is refused before any work with a ParameterError (a ValueError) or a TypeError
whose one line names the Python argument, its value and what is allowed; none reaches a
traceback from inside the fit.
"""


import numpy as np
import pytest

from rig.errors import ParameterError
from rig.identify import identify
from rig.identify.api import check_options



# --------------------------------------------------------------------------- booleans

@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, 0.0])
def test_allow_misfit_is_a_boolean(value):
    """allow_misfit="no" was truthy and answered a misfit with ok=True."""
    with pytest.raises(ParameterError, match=r"allow_misfit = .* allowed: True or False"):
        identify([], allow_misfit=value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_allow_misfit_takes_true_and_false(value):
    check_options(allow_misfit=value)


def test_nthread_is_not_a_boolean():
    """True is an int to Python, not a thread count."""
    with pytest.raises(ParameterError, match=r"nthread = True"):
        check_options(nthread=True)

"""Which model? The linear muscle against its nonlinear variants on the same recordings.

``rig.identify.variants.compare_models(inputs, ["act-max", "kp3"])`` (``rig
identify --variants act-max,kp3``) takes identify's linear answer and fits
each variant's strength with the five linear parameters, MuJoCo in the loop,
then compares the models by likelihood ratio and BIC. The flow, top to
bottom::

    names           -> strengths: each variant's strength z, scale, bounds, null
    recordings      -> problem: identify's bins and noise, the simulated model's residual
                       (lever: the lever run's residual in time, second-difference noise)
    the reach       -> scales: the linear model's extensions, speed, active state
    one model       -> fit: least squares with MuJoCo in the loop, Wald intervals, lack of fit
    all models      -> compare: the likelihood-ratio tests, AIC/BIC, the pick
    the answer      -> result: ModelComparison (to_dict is the JSON's model_comparison, plot)

Modules, one per line:

* :mod:`rig.identify.variants.compare` - :func:`compare_models`, the tests and the pick
* :mod:`rig.identify.variants.fit` - one model's fit, intervals and lack of fit
* :mod:`rig.identify.variants.problem` - the recordings as one residual of a simulated model
* :mod:`rig.identify.variants.lever` - lever recordings as that residual, in time, on the lever
* :mod:`rig.identify.variants.scales` - the linear model's reach: the strengths' units
* :mod:`rig.identify.variants.strengths` - the fittable variants and their strengths
* :mod:`rig.identify.variants.result` - :class:`ModelComparison` and its rows
"""

from rig.identify.variants.compare import LR_ALPHA as LR_ALPHA
from rig.identify.variants.compare import VARIANT_NAMES as VARIANT_NAMES
from rig.identify.variants.compare import compare_models as compare_models
from rig.identify.variants.compare import parse_variants as parse_variants
from rig.identify.variants.result import ModelComparison as ModelComparison
from rig.identify.variants.result import ModelRow as ModelRow

__all__ = ["LR_ALPHA", "ModelComparison", "ModelRow", "VARIANT_NAMES", "compare_models",
           "parse_variants"]

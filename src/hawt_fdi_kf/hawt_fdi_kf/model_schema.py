"""The schema section ``estimator_model``: the model every estimator builds (registered in
``hawt.schema`` by this package's setup.cfg; :func:`hawt_fdi_kf.augmented.estimator_series`).

``actuator: pade`` is the thesis's model, the 2nd-order Pade block of the delay (3.6), whose
gain tends to 1 at high frequency: a command reaches the nodding acceleration in the same
sample. ``transport`` is the exact delay, the path no physical actuator lacks
(docs/physical_plant.md).
"""

from __future__ import annotations

from hawt_common.fields import Section, choice

ESTIMATOR_MODEL = Section(
    {
        "actuator": choice(
            "pade",
            ("pade", "transport"),
            "the pitch delay in the estimators' model: the thesis's Pade block (3.6) or an "
            "exact transport delay z^-l (fractional delays exact at ZOH)",
        ),
    },
    doc="the linear model the estimators build (hawt_fdi_kf.augmented)",
)

"""The estimator kind of this package, declared once (:mod:`hawt_fdi_common.registry`): the
turbine's one diagnosis, fusing the analytical-redundancy residuals and the KF (issue 21)."""

from __future__ import annotations

from typing import Any

from hawt_fdi_common.inputs import INPUTS
from hawt_fdi_common.registry import EstimatorKind, OutputLayout

from hawt_fdi_diag import topics as DT
from hawt_fdi_diag.schema import DIAGNOSIS as SCHEMA

LAYOUT = OutputLayout({}, DT.DIAGNOSIS_STATE, DT.STATE_KEYS, DT.STATE_KEYS)


def _layout(estimator: Any) -> OutputLayout:
    return LAYOUT


DIAGNOSIS = EstimatorKind(
    kind="diagnosis",
    doc="one diagnosis per turbine: sensor and actuator faults isolated (hawt_fdi_diag)",
    label="diagnosis",
    fault="all",
    bank=False,
    schema=SCHEMA,
    estimator="hawt_fdi_diag.diagnoser:Diagnoser",
    node="hawt_fdi_diag.diagnosis_node:DiagnosisNode",
    package="hawt_fdi_diag",
    executable="diagnosis",
    node_name="diagnosis",
    topics=DT.DIAGNOSIS_TOPICS,
    alarm=DT.DIAGNOSIS,
    sync=DT.DIAGNOSIS_STATE,
    layout=_layout,
    inputs=INPUTS,
)

"""The estimator kinds of this package, each declared once (:mod:`hawt_fdi_common.registry`):
the augmented Kalman filter (6.1), the window KF (6.3) and separable least squares (6.4)."""

from __future__ import annotations

from typing import Any

from hawt_fdi_common.registry import EstimatorKind, OutputLayout, ScadaValue

from hawt_fdi_kf import schema
from hawt_fdi_kf import topics as KT

KF_LAYOUT = OutputLayout(
    KT.KF_SCALAR_OUTPUTS, KT.KF_INNOVATION, KT.KF_INNOVATION_KEYS, KT.KF_INNOVATION_LABELS
)
WINDOW_LAYOUT = OutputLayout(
    KT.WINDOW_SCALAR_OUTPUTS,
    KT.WINDOW_INNOVATION,
    KT.WINDOW_INNOVATION_KEYS,
    KT.KF_INNOVATION_LABELS,
)
SLS_LAYOUT = OutputLayout(
    KT.SLS_SCALAR_OUTPUTS, KT.SLS_INNOVATION, KT.SLS_INNOVATION_KEYS, KT.KF_INNOVATION_LABELS
)


def _fixed(layout: OutputLayout) -> Any:
    return lambda estimator: layout


KF = EstimatorKind(
    kind="kf",
    doc="augmented Kalman filter: wind speed and pitch actuator gain sigma (6.9-6.15)",
    label="KF (sigma_hat)",
    fault="gain",
    bank=False,
    schema=schema.KF,
    check=schema.check_kf,
    estimator="hawt_fdi_kf.estimator:KFEstimator",
    node="hawt_fdi_kf.kf_node:KFNode",
    package="hawt_fdi_kf",
    executable="kf_estimator",
    node_name="kf_estimator",
    topics=KT.KF_TOPICS,
    alarm=KT.KF_ALARM,
    sync=KT.KF_INNOVATION,
    layout=_fixed(KF_LAYOUT),
    scada_values=(
        ScadaValue("WindSpeed", KT.KF_WIND, "estimated rotor-effective wind (KF)"),
        ScadaValue("PitchGain", KT.KF_GAIN, "estimated pitch actuator gain sigma (KF)"),
        ScadaValue("PitchGainStd", KT.KF_GAIN_STD, "standard deviation of sigma (KF)"),
    ),
)

WINDOW = EstimatorKind(
    kind="window",
    doc="Kalman filter over a moving window: sigma as the window's average (6.3)",
    label="window KF",
    fault="gain",
    bank=False,
    schema=schema.WINDOW,
    estimator="hawt_fdi_kf.window:WindowEstimator",
    node="hawt_fdi_kf.window_node:WindowNode",
    package="hawt_fdi_kf",
    executable="window_estimator",
    node_name=KT.WINDOW_NODE,
    topics=KT.WINDOW_TOPICS,
    alarm=KT.WINDOW_ALARM,
    sync=KT.WINDOW_SYNC,
    layout=_fixed(WINDOW_LAYOUT),
)

SLS = EstimatorKind(
    kind="sls",
    doc="separable least squares over a moving window: sigma minimising (6.56) (6.4)",
    label="SLS",
    fault="gain",
    bank=False,
    schema=schema.SLS,
    estimator="hawt_fdi_kf.sls:SLSEstimator",
    node="hawt_fdi_kf.sls_node:SLSNode",
    package="hawt_fdi_kf",
    executable="sls_estimator",
    node_name=KT.SLS_NODE,
    topics=KT.SLS_TOPICS,
    alarm=KT.SLS_ALARM,
    sync=KT.SLS_SYNC,
    layout=_fixed(SLS_LAYOUT),
)

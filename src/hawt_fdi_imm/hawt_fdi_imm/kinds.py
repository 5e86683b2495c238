"""The estimator kinds of this package, each declared once (:mod:`hawt_fdi_common.registry`):
the IMM over the gain bank and over the delay bank (chapter 7), one node class for both."""

from __future__ import annotations

from typing import Any

from hawt_fdi_common.registry import EstimatorKind, OutputLayout, ScadaValue

from hawt_fdi_imm import schema
from hawt_fdi_imm.topics import imm_topics


def _layout(bank: str) -> Any:
    """The outputs of an IMM of ``bank``: the estimate and the wind, then the labelled mode
    probabilities (how many modes depends on the scenario's model set)."""
    tp = imm_topics(bank)

    def layout(estimator: Any) -> OutputLayout:
        n = len(estimator.mode_names)
        return OutputLayout(
            {estimator.estimate_key: tp["estimate"], "wind_speed": tp["wind"]},
            tp["probabilities"],
            tuple(f"p_{j}" for j in range(n)),
            tuple(estimator.mode_names),
        )

    return layout


def _imm(bank: str, section: dict[str, Any], doc: str, value: ScadaValue) -> EstimatorKind:
    tp = imm_topics(bank)
    return EstimatorKind(
        kind=f"imm_{bank}",
        doc=doc,
        label=f"IMM {bank}",
        fault=bank,
        bank=True,
        schema=section,
        check=schema.check_imm,
        preflight="hawt_fdi_imm.preflight:check",
        estimator="hawt_fdi_imm.estimator:IMMEstimator",
        estimator_args={"kind": bank},
        node="hawt_fdi_imm.imm_node:IMMNode",
        parameters={"kind": bank},
        package="hawt_fdi_imm",
        executable="imm_estimator",
        node_name=f"imm_{bank}",
        topics=tuple(tp.values()),
        alarm=tp["alarm"],
        sync=tp["probabilities"],
        layout=_layout(bank),
        scada_values=(value,),
        scada_modes=ScadaValue(bank, tp["probabilities"], f"mode probabilities, {bank} bank"),
    )


IMM_GAIN = _imm(
    "gain",
    schema.IMM_GAIN,
    "IMM over a bank of pitch actuator gains: mode probabilities and sigma (7.9)",
    ScadaValue("ImmPitchGain", imm_topics("gain")["estimate"], "sigma, gain IMM (7.9)"),
)
IMM_DELAY = _imm(
    "delay",
    schema.IMM_DELAY,
    "IMM over a bank of pitch actuator delays: mode probabilities and the delay (7.9)",
    ScadaValue("PitchDelay", imm_topics("delay")["estimate"], "delay, IMM (7.9)"),
)

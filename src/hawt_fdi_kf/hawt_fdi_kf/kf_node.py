"""KF estimator node: wind speed and pitch-actuator gain from the measurement topics (6.1)."""

from __future__ import annotations

from typing import Any

from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator_node import ScalarEstimatorNode

from hawt_fdi_kf import topics as KT
from hawt_fdi_kf.estimator import KFEstimator


class KFNode(ScalarEstimatorNode):
    """The ROS node of :class:`KFEstimator`: its values on Float64 topics, the labelled
    innovation, the alarm (the sample loop is :class:`EstimatorNode`'s)."""

    alarm_topic = KT.KF_ALARM
    scalar_topics = KT.KF_SCALAR_OUTPUTS
    innovation_topic = KT.KF_INNOVATION
    innovation_keys = KT.KF_INNOVATION_KEYS
    innovation_labels = KT.KF_INNOVATION_LABELS

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__("kf_estimator", cfg, **kwargs)

    def make_estimator(self, cfg: dict[str, Any]) -> KFEstimator:
        """The KF estimator of a scenario."""
        return KFEstimator.from_config(cfg)


def main(args: list[str] | None = None) -> int:
    """Run the KF estimator node (``-p namespaces:=[...]``: one for several turbines)."""
    return run_nodes(lambda ctx: [KFNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())

"""SLS estimator node (section 6.4): sigma by separable least squares over a moving window and
the wind speed."""

from __future__ import annotations

from typing import Any

from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator_node import ScalarEstimatorNode

from hawt_fdi_kf import topics as KT
from hawt_fdi_kf.sls import SLSEstimator


class SLSNode(ScalarEstimatorNode):
    """The ROS node of :class:`SLSEstimator`: wind speed and pitch gain on Float64 topics, the
    labelled innovation, the alarm latched and on /diagnostics (the sample loop is
    :class:`EstimatorNode`'s)."""

    alarm_topic = KT.SLS_ALARM
    scalar_topics = KT.SLS_SCALAR_OUTPUTS
    innovation_topic = KT.SLS_INNOVATION
    innovation_keys = KT.SLS_INNOVATION_KEYS
    innovation_labels = KT.KF_INNOVATION_LABELS

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__(KT.SLS_NODE, cfg, **kwargs)

    def make_estimator(self, cfg: dict[str, Any]) -> SLSEstimator:
        """The SLS estimator of a scenario."""
        return SLSEstimator.from_config(cfg)


def main(args: list[str] | None = None) -> int:
    """Run the SLS estimator node."""
    return run_nodes(lambda ctx: [SLSNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())

"""Window KF estimator node (section 6.3): sigma over a moving window and the wind speed."""

from __future__ import annotations

from typing import Any

from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator_node import ScalarEstimatorNode

from hawt_fdi_kf import topics as KT
from hawt_fdi_kf.window import WindowEstimator


class WindowNode(ScalarEstimatorNode):
    """The ROS node of :class:`WindowEstimator`: wind speed and pitch gain on Float64 topics, the
    labelled innovation, the alarm latched and on /diagnostics (the sample loop is
    :class:`EstimatorNode`'s)."""

    alarm_topic = KT.WINDOW_ALARM
    scalar_topics = KT.WINDOW_SCALAR_OUTPUTS
    innovation_topic = KT.WINDOW_INNOVATION
    innovation_keys = KT.WINDOW_INNOVATION_KEYS
    innovation_labels = KT.KF_INNOVATION_LABELS

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__(KT.WINDOW_NODE, cfg, **kwargs)

    def make_estimator(self, cfg: dict[str, Any]) -> WindowEstimator:
        """The window KF of a scenario."""
        return WindowEstimator.from_config(cfg)


def main(args: list[str] | None = None) -> int:
    """Run the window KF estimator node."""
    return run_nodes(lambda ctx: [WindowNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())

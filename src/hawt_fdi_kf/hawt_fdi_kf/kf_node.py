"""KF estimator node: wind speed and pitch-actuator gain from the measurement topics (6.1)."""

from __future__ import annotations

from typing import Any

from hawt_common.runtime import namespaced_nodes, run_nodes
from hawt_fdi_common.estimator import Output
from hawt_fdi_common.estimator_node import EstimatorNode, labelled_array
from std_msgs.msg import Float64, Float64MultiArray

from hawt_fdi_kf import topics as KT
from hawt_fdi_kf.estimator import KFEstimator

SCALARS = KT.KF_SCALAR_OUTPUTS
INNOVATION_KEYS = KT.KF_INNOVATION_KEYS


class KFNode(EstimatorNode):
    """The ROS node of :class:`KFEstimator`: its values on Float64 topics, the labelled
    innovation, the alarm (the sample loop is :class:`EstimatorNode`'s)."""

    alarm_topic = KT.KF_ALARM

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__("kf_estimator", cfg, **kwargs)
        self.estimator = KFEstimator.from_config(self.cfg)
        self.pubs = self.float_publishers(SCALARS)
        self.pub_innovation = self.publisher(KT.KF_INNOVATION, Float64MultiArray)

    def publish_output(self, out: Output) -> None:
        """Publish one estimator output."""
        for key, pub in self.pubs.items():
            pub.publish(Float64(data=out.values[key]))
        self.pub_innovation.publish(
            labelled_array([out.values[k] for k in INNOVATION_KEYS], list(KT.KF_INNOVATION_LABELS))
        )


def main(args: list[str] | None = None) -> int:
    """Run the KF estimator node."""
    return run_nodes(lambda ctx: namespaced_nodes(ctx, KFNode), args)


if __name__ == "__main__":
    raise SystemExit(main())

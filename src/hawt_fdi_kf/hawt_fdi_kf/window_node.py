"""Window KF estimator node (section 6.3): sigma over a moving window and the wind speed."""

from __future__ import annotations

from typing import Any

from hawt_common.runtime import namespaced_nodes, run_nodes
from hawt_fdi_common.estimator import Output
from hawt_fdi_common.estimator_node import EstimatorNode, labelled_array
from std_msgs.msg import Float64, Float64MultiArray

from hawt_fdi_kf import topics as KT
from hawt_fdi_kf.window import WindowEstimator


class WindowNode(EstimatorNode):
    """The ROS node of :class:`WindowEstimator`: wind speed and pitch gain on Float64 topics, the
    labelled innovation, the alarm latched and on /diagnostics (the sample loop is
    :class:`EstimatorNode`'s)."""

    alarm_topic = KT.WINDOW_ALARM

    def __init__(self, cfg: dict | None = None, **kwargs: Any) -> None:
        super().__init__(KT.WINDOW_NODE, cfg, **kwargs)
        self.estimator = WindowEstimator.from_config(self.cfg)
        self.pubs = self.float_publishers(KT.WINDOW_SCALAR_OUTPUTS)
        self.pub_innovation = self.publisher(KT.WINDOW_INNOVATION, Float64MultiArray)

    def publish_output(self, out: Output) -> None:
        """Publish one estimator output (the innovation last: the plant waits for it)."""
        for key, pub in self.pubs.items():
            pub.publish(Float64(data=out.values[key]))
        self.pub_innovation.publish(
            labelled_array(
                [out.values[k] for k in KT.WINDOW_INNOVATION_KEYS], list(KT.KF_INNOVATION_LABELS)
            )
        )


def main(args: list[str] | None = None) -> int:
    """Run the window KF estimator node."""
    return run_nodes(lambda ctx: namespaced_nodes(ctx, WindowNode), args)


if __name__ == "__main__":
    raise SystemExit(main())

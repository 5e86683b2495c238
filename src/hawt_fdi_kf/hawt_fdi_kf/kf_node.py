"""KF estimator node: wind speed and pitch-actuator gain from the measurement topics (6.1)."""

from __future__ import annotations

from hawt_plant_sim.runtime import run_nodes
from std_msgs.msg import Float64, Float64MultiArray

from hawt_fdi_kf import topics as KT
from hawt_fdi_kf.estimator import KFEstimator, Output
from hawt_fdi_kf.fdi_node import EstimatorNode, labelled_array

SCALARS = {
    "wind_speed": KT.KF_WIND,
    "wind_speed_std": KT.KF_WIND_STD,
    "pitch_gain": KT.KF_GAIN,
    "pitch_gain_std": KT.KF_GAIN_STD,
}
INNOVATION_KEYS = ("innovation_rotor_speed", "innovation_acc_nodding")


class KFNode(EstimatorNode):
    alarm_topic = KT.KF_ALARM

    def __init__(self, cfg: dict | None = None, **kwargs) -> None:
        super().__init__("kf_estimator", cfg, **kwargs)
        self.estimator = KFEstimator.from_config(self.cfg)
        self.pubs = self.float_publishers(SCALARS)
        self.pub_innovation = self.publisher(KT.KF_INNOVATION, Float64MultiArray)

    def publish_output(self, out: Output) -> None:
        for key, pub in self.pubs.items():
            pub.publish(Float64(data=out.values[key]))
        self.pub_innovation.publish(labelled_array([out.values[k] for k in INNOVATION_KEYS], ["rotor_speed", "acc_nodding"]))


def main(args: list[str] | None = None) -> int:
    return run_nodes(lambda ctx: [KFNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())

"""Output topics of the KF estimator node (relative to the turbine namespace)."""

from __future__ import annotations

from hawt_common.topics import Topic

KF_WIND = Topic(
    "fdi/kf/wind_speed",
    "std_msgs/msg/Float64",
    "stream",
    "m/s",
    "estimated rotor-effective wind speed (absolute)",
)
KF_WIND_STD = Topic(
    "fdi/kf/wind_speed_std",
    "std_msgs/msg/Float64",
    "stream",
    "m/s",
    "standard deviation of the wind estimate",
)
KF_GAIN = Topic(
    "fdi/kf/pitch_gain",
    "std_msgs/msg/Float64",
    "stream",
    "-",
    "estimated pitch actuator gain sigma",
)
KF_GAIN_STD = Topic(
    "fdi/kf/pitch_gain_std",
    "std_msgs/msg/Float64",
    "stream",
    "-",
    "standard deviation of the sigma estimate",
)
KF_INNOVATION = Topic(
    "fdi/kf/innovation",
    "std_msgs/msg/Float64MultiArray",
    "stream",
    "rad/s, m/s^2",
    "innovation [rotor_speed, acc_nodding], labelled",
)
KF_ALARM = Topic(
    "fdi/kf/alarm", "diagnostic_msgs/msg/DiagnosticArray", "state", "-", "alarm state, latched"
)

KF_TOPICS = (KF_WIND, KF_WIND_STD, KF_GAIN, KF_GAIN_STD, KF_INNOVATION, KF_ALARM)

# What the node publishes per sample: Output.values key -> Float64 topic, and the innovation array.
KF_SCALAR_OUTPUTS = {
    "wind_speed": KF_WIND,
    "wind_speed_std": KF_WIND_STD,
    "pitch_gain": KF_GAIN,
    "pitch_gain_std": KF_GAIN_STD,
}
KF_INNOVATION_KEYS = ("innovation_rotor_speed", "innovation_acc_nodding")
KF_INNOVATION_LABELS = ("rotor_speed", "acc_nodding")

# The window Kalman filter (section 6.3, hawt_fdi_kf.window_node): the KF's types and QoS.
WINDOW_WIND = Topic(
    "fdi/window/wind_speed",
    "std_msgs/msg/Float64",
    "stream",
    "m/s",
    "window KF: rotor-effective wind speed x(k|k) given the window's sigma (absolute)",
)
WINDOW_GAIN = Topic(
    "fdi/window/pitch_gain",
    "std_msgs/msg/Float64",
    "stream",
    "-",
    "window KF: pitch actuator gain sigma, the average over the last w samples",
)
WINDOW_ALARM = Topic(
    "fdi/window/alarm",
    "diagnostic_msgs/msg/DiagnosticArray",
    "state",
    "-",
    "window KF alarm state (low-pass of sigma under a threshold), latched",
)
WINDOW_INNOVATION = Topic(
    "fdi/window/innovation",
    "std_msgs/msg/Float64MultiArray",
    "stream",
    "rad/s, m/s^2",
    "window KF: innovation e(k) [rotor_speed, acc_nodding] given the window's sigma, labelled",
)
WINDOW_TOPICS = (WINDOW_WIND, WINDOW_GAIN, WINDOW_INNOVATION, WINDOW_ALARM)
# What the node publishes per sample: Output.values key -> Float64 topic, then the innovation
WINDOW_SCALAR_OUTPUTS = {"wind_speed": WINDOW_WIND, "pitch_gain": WINDOW_GAIN}
WINDOW_INNOVATION_KEYS = KF_INNOVATION_KEYS
WINDOW_SYNC = WINDOW_INNOVATION  # the last headerless output the node publishes per sample
WINDOW_NODE = "window_estimator"

# The SLS estimator (section 6.4, hawt_fdi_kf.sls_node): the window KF's types and QoS.
SLS_WIND = Topic(
    "fdi/sls/wind_speed",
    "std_msgs/msg/Float64",
    "stream",
    "m/s",
    "SLS: rotor-effective wind speed x(k|k) of the closed-loop window at sigma-hat (absolute)",
)
SLS_GAIN = Topic(
    "fdi/sls/pitch_gain",
    "std_msgs/msg/Float64",
    "stream",
    "-",
    "SLS: pitch actuator gain sigma-hat minimising (6.56) over the last w samples",
)
SLS_ALARM = Topic(
    "fdi/sls/alarm",
    "diagnostic_msgs/msg/DiagnosticArray",
    "state",
    "-",
    "SLS alarm state (low-pass of sigma under a threshold), latched",
)
SLS_INNOVATION = Topic(
    "fdi/sls/innovation",
    "std_msgs/msg/Float64MultiArray",
    "stream",
    "rad/s, m/s^2",
    "SLS: innovation e(k) [rotor_speed, acc_nodding] at sigma-hat, labelled",
)
SLS_TOPICS = (SLS_WIND, SLS_GAIN, SLS_INNOVATION, SLS_ALARM)
SLS_SCALAR_OUTPUTS = {"wind_speed": SLS_WIND, "pitch_gain": SLS_GAIN}
SLS_INNOVATION_KEYS = KF_INNOVATION_KEYS
SLS_SYNC = SLS_INNOVATION  # the last headerless output the node publishes per sample
SLS_NODE = "sls_estimator"

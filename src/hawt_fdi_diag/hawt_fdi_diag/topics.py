"""Output topics of the diagnosis node (relative to the turbine namespace)."""

from __future__ import annotations

from hawt_common.topics import Topic

DIAGNOSIS = Topic(
    "fdi/diagnosis",
    "diagnostic_msgs/msg/DiagnosticArray",
    "state",
    "-",
    "the turbine's diagnosis, latched: fault_type, estimate, onset_time, confidence, evidence",
)
# the fault types of the diagnosis, in the order of their codes on fdi/diagnosis/state
FAULT_TYPES = (
    "none",
    "pitch_gain",
    "pitch_delay",
    "pitch_dynamics",
    "rotor_speed_sensor",
    "generator_speed_sensor",
    "pitch_sensor",
    "accelerometer",
    "not_observable",
    "input_invalid",
)
DIAGNOSIS_STATE = Topic(
    "fdi/diagnosis/state",
    "std_msgs/msg/Float64MultiArray",
    "stream",
    "-",
    "[level, fault, confidence] per sample, labelled; fault: the code of the fault type ("
    + ", ".join(f"{i} {f}" for i, f in enumerate(FAULT_TYPES))
    + ")",
)
DIAGNOSIS_TOPICS = (DIAGNOSIS_STATE, DIAGNOSIS)
STATE_KEYS = ("level", "fault", "confidence")

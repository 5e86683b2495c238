"""Output topics of an IMM estimator node of kind 'gain' or 'delay' (relative to the namespace).

The fault estimate is ``fdi/imm/pitch_gain`` or ``fdi/imm/pitch_delay``; the other outputs sit
under ``fdi/imm/<kind>/`` so that a gain and a delay IMM can run side by side in one namespace.
"""

from __future__ import annotations

from hawt_common.topics import Topic


def imm_topics(kind: str) -> dict[str, Topic]:
    """The output topics of the IMM node of ``kind`` ('gain' | 'delay'), by role."""
    estimate = "pitch_gain" if kind == "gain" else "pitch_delay"
    unit = "-" if kind == "gain" else "s"
    return {
        "estimate": Topic(
            f"fdi/imm/{estimate}",
            "std_msgs/msg/Float64",
            "stream",
            unit,
            f"combined estimate (7.9) of the {estimate}",
        ),
        "probabilities": Topic(
            f"fdi/imm/{kind}/mode_probabilities",
            "std_msgs/msg/Float64MultiArray",
            "stream",
            "-",
            "mode probabilities, mode names in layout.dim[0].label",
        ),
        "wind": Topic(
            f"fdi/imm/{kind}/wind_speed",
            "std_msgs/msg/Float64",
            "stream",
            "m/s",
            "combined wind speed estimate (absolute)",
        ),
        "alarm": Topic(
            f"fdi/imm/{kind}/alarm",
            "diagnostic_msgs/msg/DiagnosticArray",
            "state",
            "-",
            "alarm state, latched",
        ),
    }

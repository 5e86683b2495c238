"""Output topics of the estimator nodes the scenario enables, and the controller's excitation
when it is on (for recording and docs)."""

from __future__ import annotations

from typing import Any

from hawt_common.topics import EXCITATION, Topic
from hawt_fdi_common.registry import enabled_kinds


def output_topics(cfg: dict[str, Any]) -> list[Topic]:
    """Every output topic of the estimators the scenario enables (and control/excitation)."""
    out = [EXCITATION] if cfg["controller"]["excitation"]["kind"] != "none" else []
    for k in enabled_kinds(cfg):
        out += list(k.topics)
    return out


def sync_topics(cfg: dict[str, Any]) -> list[Topic]:
    """The last headerless output each enabled estimator publishes per sample: the plant (the
    farm clock) waits for it in fast pacing; none in real time, where the 10 Hz tick paces."""
    if cfg["pacing"] == "realtime":
        return []
    return [k.sync for k in enabled_kinds(cfg)]

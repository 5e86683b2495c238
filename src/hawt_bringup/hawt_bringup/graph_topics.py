"""Output topics of the estimator nodes the scenario enables, and the controller's excitation
when it is on (for recording and docs)."""

from __future__ import annotations

from typing import Any

from hawt_common.topics import Topic
from hawt_fdi_imm.topics import imm_topics
from hawt_fdi_kf.topics import KF_TOPICS, SLS_TOPICS, WINDOW_TOPICS


def output_topics(cfg: dict[str, Any]) -> list[Topic]:
    """Every output topic of the estimators the scenario enables (and control/excitation)."""
    est = cfg["estimators"]
    out: list[Topic] = []
    if cfg["controller"]["excitation"]["kind"] != "none":
        from hawt_common.topics import EXCITATION

        out.append(EXCITATION)
    if est["kf"]["enabled"]:
        out += list(KF_TOPICS)
    if est["window"]["enabled"]:
        out += list(WINDOW_TOPICS)
    if est["sls"]["enabled"]:
        out += list(SLS_TOPICS)
    for kind in ("gain", "delay"):
        if est[f"imm_{kind}"]["enabled"]:
            out += list(imm_topics(kind).values())
    return out


def sync_topics(cfg: dict[str, Any]) -> list[Topic]:
    """The last headerless output each enabled estimator publishes per sample: the plant (the
    farm clock) waits for it in fast pacing; none in real time, where the 10 Hz tick paces."""
    from hawt_fdi_kf.topics import KF_INNOVATION

    if cfg["pacing"] == "realtime":
        return []
    est = cfg["estimators"]
    out = [KF_INNOVATION] if est["kf"]["enabled"] else []
    if est["window"]["enabled"]:
        from hawt_fdi_kf.topics import WINDOW_SYNC

        out.append(WINDOW_SYNC)
    if est["sls"]["enabled"]:
        from hawt_fdi_kf.topics import SLS_SYNC

        out.append(SLS_SYNC)
    for kind in ("gain", "delay"):
        if est[f"imm_{kind}"]["enabled"]:
            out.append(imm_topics(kind)["probabilities"])
    return out

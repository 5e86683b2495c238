"""The operators' acknowledgements kept across restarts of the bridge (``scada.state_file``)."""

from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path

from hawt_scada.alarms import Acknowledgement

LOG = logging.getLogger("hawt_scada")


def load_acks(path: str | None) -> dict[tuple[str, str], Acknowledgement]:
    """The acknowledgements kept by a previous run (none if the file is missing or bad)."""
    if not path:
        return {}
    try:
        data = json.loads(Path(path).expanduser().read_text(encoding="utf-8"))
        out = {}
        for item in data:
            onset = item["onset_time"]
            ack = Acknowledgement(
                str(item["user"]),
                float(item["time"]),
                str(item["comment"]),
                math.nan if onset is None else float(onset),
                int(item["level"]),
            )
            out[(str(item["namespace"]), str(item["path"]))] = ack
        return out
    except FileNotFoundError:
        return {}
    except (OSError, ValueError, TypeError, KeyError) as exc:
        LOG.warning("ignoring the acknowledgements file %s: %s", path, exc)
        return {}


def save_acks(path: str | None, acks: dict[tuple[str, str], Acknowledgement]) -> None:
    """Write the acknowledgements atomically (a temporary file renamed over the old one)."""
    if not path:
        return
    target = Path(path).expanduser()
    items = [
        {"namespace": ns, "path": p, "user": a.user, "time": a.time, "comment": a.comment,
         "onset_time": None if math.isnan(a.onset_time) else a.onset_time, "level": a.level}
        for (ns, p), a in acks.items()
    ]  # fmt: skip
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(target.suffix + ".tmp")
        tmp.write_text(json.dumps(items, indent=1), encoding="utf-8")
        os.replace(tmp, target)
    except OSError as exc:
        LOG.warning("could not keep the acknowledgements in %s: %s", path, exc)

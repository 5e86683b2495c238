"""Fuzzing replay (issue 13, part 7): :func:`hawt_analysis.replay.replay` on bags whose file
bytes or input CDR payloads are mangled (the mutations of fuzz_bags.py) finishes or raises
:class:`ReplayError` with a clear message, within the watchdog's time, and writes only finite
outputs. A case costs ~50 ms: these tests run a fifth of the profile's cases (25 in "ci")."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from fuzz_bags import (
    META_TEXT,
    REPLAY,
    TMP,
    bag_dir,
    byte_mutations,
    mutate,
    payload_bag,
    payload_mutations,
    watchdog,
)
from hawt_analysis.replay import ReplayError, replay
from hawt_common.config import load_scenario
from hypothesis import given

from hawt_bag import BagReader, BagWarning, cdr

pytestmark = pytest.mark.fuzz

CFG = load_scenario(None, ["estimators.kf.enabled=true"])


def clear_replay_error(exc: ReplayError) -> None:
    """replay's own messages (hawt_analysis.replay) name what was found, some not the expected."""
    text = str(exc)
    assert "found" in text or "expected" in text, f"unclear error: {text!r}"


def check_replay(bag: Path) -> None:
    out = TMP / "replay_out"
    shutil.rmtree(out, ignore_errors=True)
    try:
        with watchdog(), warnings.catch_warnings():
            warnings.simplefilter("ignore", BagWarning)
            replay(bag, "kf", CFG, out)
    except ReplayError as exc:
        clear_replay_error(exc)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)
        with BagReader(out) as r:
            for topic, typ, _t, d in r.messages():
                if typ == "std_msgs/msg/Float64":
                    values = [cdr.decode_float64(d)]
                elif typ == "std_msgs/msg/Float64MultiArray":
                    values = cdr.decode_float64_multi_array(d)[0]
                else:
                    continue
                assert np.all(np.isfinite(values)), f"non-finite output on {topic}: {values}"


@REPLAY
@given(payload_mutations())
def test_fuzz_replay_input_payloads(case):
    check_replay(payload_bag(case)[0])


@REPLAY
@given(byte_mutations())
def test_fuzz_replay_file_bytes(case):
    check_replay(bag_dir(META_TEXT.encode(), mutate(case)[0]))

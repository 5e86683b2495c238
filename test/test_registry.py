"""The estimator registry: every record is consistent with its package, every registered kind runs
through ``hawt launch`` and ``hawt replay`` with the same bytes, and a kind added by one
registration reaches the launcher, the schema, the topic lists and the CLI."""

from __future__ import annotations

import configparser
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hawt_common.config import load_scenario, schema
from hawt_fdi_common.estimator_node import EstimatorNode
from hawt_fdi_common.registry import RegistryError, get, kind_names, kinds, resolve

from hawt_bag import BagReader

REPO = Path(__file__).resolve().parents[1]


def _console_scripts(package: str) -> dict[str, str]:
    cp = configparser.ConfigParser()
    cp.read(REPO / "src" / package / "setup.cfg")
    lines = cp["options.entry_points"]["console_scripts"].strip().splitlines()
    return dict(tuple(part.strip() for part in line.split("=")) for line in lines)


def test_the_five_kinds_of_the_thesis_are_registered():
    assert set(kind_names()) >= {"kf", "imm_gain", "imm_delay", "window", "sls"}
    with pytest.raises(RegistryError, match=r"expected one of \[.*'kf'.*\], found 'kalman'"):
        get("kalman")


@pytest.mark.parametrize("kind", kind_names())
def test_record_is_consistent_with_its_package(kind):
    """The executable is its package's console script of the node's module; the node class is an
    EstimatorNode; the estimator builds; the alarm, the sync topic and every layout topic are
    among the kind's topics and the layout's keys among the estimator's outputs."""
    k = get(kind)
    assert _console_scripts(k.package)[k.executable] == f"{k.module}:main"
    assert k.module.startswith(k.package + ".")
    assert issubclass(resolve(k.node), EstimatorNode)
    assert schema()["estimators"][kind] is k.schema
    cfg = load_scenario(None, [f"estimators.{kind}.enabled=true"])
    est = k.make_estimator(cfg)
    assert est.kind == kind
    lay = k.layout(est)
    names = {t.name for t in k.topics}
    assert {k.alarm.name, k.sync.name, lay.array.name} <= names
    assert {t.name for t in lay.scalars.values()} <= names
    assert set(lay.scalars) | set(lay.array_keys) <= set(est.output_keys)
    assert len(lay.array_keys) == len(lay.array_labels)
    assert lay.array == k.sync  # the last output per sample is the one the plant waits for
    assert k.fault in ("gain", "delay", "all") and k.label


@pytest.mark.slow
def test_every_registered_kind_runs_live_and_replays_to_the_same_bytes(tmp_path):
    """``hawt launch`` with every registered kind enabled starts each kind's node; ``hawt replay
    --estimator <kind>`` of the bag writes every output topic of the kind, its alarm included,
    with the payloads the live node published, byte for byte, at the same log times."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    sets = ["duration=20", "faults.gain.start=10", "seed=3"]
    sets += [f"estimators.{k}.enabled=true" for k in kind_names()]
    bag = tmp_path / "live"
    args = [sys.executable, "-m", "hawt_bringup.cli", "launch", "--record", str(bag)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    cfg = load_scenario(None, sets)
    for k in kinds():
        out = tmp_path / f"rep_{k.kind}"
        r = subprocess.run(
            [sys.executable, "-m", "hawt_bringup.cli", "replay", str(bag), "--estimator",
             k.kind, "--out", str(out), *sum((["--set", s] for s in sets), [])],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert r.returncode == 0, (k.kind, r.stderr[-3000:])
        lay = k.layout(k.make_estimator(cfg))
        topics = [f"/wt01/{t.name}" for t in (*lay.scalars.values(), lay.array)]
        with BagReader(bag) as live, BagReader(out) as rep:
            for topic in topics:
                a = [(t, d) for _, _, t, d in live.messages([topic])]
                b = [(t, d) for _, _, t, d in rep.messages([topic])]
                assert len(a) == 200 and a == b, (k.kind, topic)
            # the alarms too, counters included, field by field: a DDS payload's padding bytes
            # are not ours to set (test_replay.test_alarm_encoder_equals_rclpy)
            alarm = f"/wt01/{k.alarm.name}"
            a = [(t, deserialize_message(d, DiagnosticArray))
                 for _, _, t, d in live.messages([alarm])]  # fmt: skip
            b = [(t, deserialize_message(d, DiagnosticArray))
                 for _, _, t, d in rep.messages([alarm])]  # fmt: skip
            assert len(a) >= 20 and a == b, (k.kind, alarm, len(a), len(b))


NEW_KIND = """
import dataclasses
from hawt_common.topics import Topic
from hawt_fdi_kf import kinds

T = [Topic(t.name.replace("fdi/kf/", "fdi/kf2/"), t.type, t.qos, t.unit,
           t.description)
     for t in kinds.KF.topics]
LAYOUT = dataclasses.replace(
    kinds.KF_LAYOUT,
    scalars={k: T[kinds.KF.topics.index(t)] for k, t in kinds.KF_LAYOUT.scalars.items()},
    array=T[4],
)
KF2 = dataclasses.replace(
    kinds.KF, kind="kf2", node_name="kf2_estimator", topics=tuple(T), alarm=T[5], sync=T[4],
    layout=lambda est: LAYOUT,
)
"""

PROBE = """
import json
from hawt_common.config import load_scenario
from hawt_bringup.cli import build_parser
from hawt_bringup.graph_topics import output_topics, sync_topics
from hawt_bringup.launch import graph_specs
cfg = load_scenario(None, ["estimators.kf2.enabled=true", "estimators.kf2.threshold.hold=1.5"])
choices = [a.choices for p in build_parser()._subparsers._group_actions[0].choices.values()
           for a in p._actions if a.dest == "estimator"]
print(json.dumps({
    "hold": cfg["estimators"]["kf2"]["threshold"]["hold"],
    "nodes": [s.name for s in graph_specs(cfg)],
    "topics": [t.name for t in output_topics(cfg)],
    "sync": [t.name for t in sync_topics(cfg)],
    "choices": [list(c) for c in choices if c],
}))
"""


def test_a_kind_added_by_one_registration_reaches_every_consumer(tmp_path):
    """A new kind, one module and one entry point (a dist-info on the path, as ``pip install``
    writes it): the schema has its section, the launcher its node, the graph its topics and sync
    topic, and ``hawt replay --estimator`` offers it."""
    (tmp_path / "kf2_kind.py").write_text(textwrap.dedent(NEW_KIND))
    info = tmp_path / "kf2_kind-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: kf2-kind\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hawt.estimators]\nkf2 = kf2_kind:KF2\n")
    r = subprocess.run(
        [sys.executable, "-c", PROBE],
        capture_output=True,
        text=True,
        timeout=120,
        env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)},
    )
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout)
    assert got["hold"] == 1.5
    assert "kf2_estimator" in got["nodes"]
    assert "fdi/kf2/alarm" in got["topics"] and got["sync"] == ["fdi/kf2/innovation"]
    assert got["choices"] and all("kf2" in c for c in got["choices"])

"""The SCADA bridge's functional core without ROS or OPC UA: alarm logic, topics, users."""

from __future__ import annotations

import math

import pytest
from hawt_common.config import ConfigError, defaults, validate
from hawt_scada.alarms import (
    ERROR,
    OK,
    SEVERITY,
    WARN,
    Acknowledgement,
    AlarmCondition,
    AlarmInput,
    parse_alarm,
)
from hawt_scada.users import UsersError, hash_password, load_users, verify_password

from hawt_scada import model


def fault(t: float, level: int = ERROR, onset: float = 10.0) -> AlarmInput:
    return AlarmInput(t, level, "pitch_gain" if level else "none", 0.66 if level else 1.0, onset)


def test_level_changes_give_events_with_the_severity_and_a_message_naming_the_fault():
    a = AlarmCondition("wt01", "kf")
    assert a.update(AlarmInput(1.0, OK)) is None  # already OK: nothing to tell
    ev = a.update(fault(12.0, WARN, 11.5))
    assert (ev.level, ev.severity) == (WARN, 500)
    ev = a.update(fault(13.0, ERROR, 11.5))
    assert (ev.level, ev.severity) == (ERROR, 900)
    assert "pitch_gain" in ev.message and "0.66" in ev.message and "11.5 s" in ev.message
    assert a.update(fault(14.0, ERROR, 11.5)) is None  # the 1 Hz repeat is not an event
    ev = a.update(AlarmInput(20.0, OK))
    assert (ev.level, ev.severity) == (OK, SEVERITY[OK]) == (OK, 100)


def test_a_chattering_level_becomes_one_standing_alarm_and_the_suppression_is_counted():
    a = AlarmCondition("wt01", "imm_gain", max_changes=5, window=60.0)
    events = []
    t = 0.0
    for _ in range(30):  # WARN <-> OK every 2 s: 30 changes a minute
        for level in (WARN, OK):
            t += 1.0
            ev = a.update(fault(t, level, t))
            if ev is not None:
                events.append(ev)
    # the raise and the first 5 changes are events; the 6th makes the alarm chatter: one last
    # event raises it to the standing WARN, and the 53 changes after that are suppressed
    assert len(events) == 1 + 5 + 1 and events[-1].level == WARN
    assert a.chattering and a.level == WARN
    assert a.changes == 59 and a.suppressed == 59 - 6
    # once the input has kept one level for a whole window, the alarm follows it again
    quiet = [a.update(AlarmInput(t + dt, OK)) for dt in range(1, 62)]
    assert [e.level for e in quiet if e is not None] == [OK]
    assert not a.chattering and a.level == OK


def test_below_the_chatter_limit_every_change_is_an_event():
    a = AlarmCondition("wt01", "kf", max_changes=5, window=60.0)
    events = [
        a.update(fault(t, WARN if i % 2 == 0 else OK, t)) for i, t in enumerate(range(0, 100, 20))
    ]
    assert all(e is not None for e in events) and a.suppressed == 0


def test_acknowledgement_covers_one_onset_up_to_its_level():
    a = AlarmCondition("wt01", "kf")
    a.update(fault(12.0, WARN, 11.0))
    assert not a.acked
    ack = a.acknowledge("alice", 1e9, "on it")
    assert ack == Acknowledgement("alice", 1e9, "on it", 11.0, WARN) and a.acked
    assert a.acknowledge("alice", 1e9, "again") is None  # nothing left to acknowledge
    a.update(fault(13.0, ERROR, 11.0))  # escalation: a new acknowledgement is needed
    assert not a.acked
    a.acknowledge("bob", 2e9, "")
    a.update(AlarmInput(30.0, OK))
    assert a.acked  # returned to normal and acknowledged
    a.update(fault(40.0, ERROR, 39.0))  # a new fault
    assert not a.acked


def test_a_restarted_bridge_takes_the_latched_acknowledgement_of_the_standing_alarm():
    ack = Acknowledgement("alice", 1e9, "seen", 11.0, ERROR)
    a = AlarmCondition("wt01", "kf")
    assert not a.restore_ack(ack)  # before the alarm arrives: kept for it
    a.update(fault(20.0, ERROR, 11.0))
    assert a.acked
    b = AlarmCondition("wt01", "kf")
    b.update(fault(20.0, ERROR, 15.0))  # another onset: the old acknowledgement does not apply
    assert not b.restore_ack(ack) and not b.acked


def test_malformed_alarm_messages_degrade_and_never_raise():
    a = parse_alarm(1.0, 3, {}, "stale")
    assert (a.level, a.fault_type) == (WARN, "stale")
    a = parse_alarm(math.inf, 7, {"estimate": "x", "onset_time": "[]"})
    assert a.level == WARN and math.isnan(a.estimate) and math.isnan(a.onset_time)
    assert math.isnan(a.stamp)
    a = parse_alarm(5.0, 2, {"fault_type": "pitch_gain", "estimate": "0.6667", "onset_time": ""})
    assert (a.level, a.fault_type, a.estimate) == (2, "pitch_gain", 0.6667)
    assert math.isnan(a.onset_time)
    c = AlarmCondition("wt01", "kf")
    assert c.update(a).level == ERROR  # a NaN stamp or onset still shows the level


def test_the_clock_going_back_forgets_the_chatter_history():
    a = AlarmCondition("wt01", "kf", max_changes=2, window=60.0)
    for t, level in ((1, WARN), (2, OK), (3, WARN), (4, OK)):
        a.update(fault(t, level, t))
    assert a.chattering
    a.update(AlarmInput(0.5, OK))  # a new run
    assert not a.chattering and a.level == OK


def test_topics_map_to_turbines_and_sources():
    assert model.parse_alarm_topic("/wt01/fdi/kf/alarm") == ("/wt01", "kf", "kf")
    assert model.parse_alarm_topic("/wt01/fdi/imm/gain/alarm") == ("/wt01", "imm_gain", "imm/gain")
    assert model.parse_alarm_topic("/farm/wt07/fdi/window/alarm")[0] == "/farm/wt07"
    assert model.parse_alarm_topic("/fdi/kf/alarm") == ("/", "kf", "kf")
    # the diagnosis's alarm is fdi/diagnosis (issue 21), its acknowledgement beside it
    assert model.parse_alarm_topic("/wt01/fdi/diagnosis") == ("/wt01", "diagnosis", "diagnosis")
    assert model.parse_alarm_topic("/fdi/diagnosis") == ("/", "diagnosis", "diagnosis")
    assert model.alarm_topic("diagnosis") == "fdi/diagnosis" and "diagnosis" in model.ALARM_PATHS
    assert model.acknowledge_topic("diagnosis") == "fdi/diagnosis/acknowledge"
    for bad in ("/wt01/fdi/alarm", "/wt01/fdi/kf/alarmx", "/wt01/kf/alarm", "/wt01/fdi/kf/wind",
                "/wt01/fdi/diagnosisx", "/wt01/fdi/diagnosis/state", "fdi/diagnosis"):
        assert model.parse_alarm_topic(bad) is None
    assert model.turbine_name("/wt01") == "wt01"
    assert model.turbine_name("/farm/wt07") == "farm_wt07"
    assert model.acknowledge_topic("imm/gain") == "fdi/imm/gain/acknowledge"
    assert model.RAD_PER_S.unit_id == (ord("2") << 8) | ord("A")
    assert model.M_PER_S.unit_id == 5067859  # Part 8's example value for "MTS"


def test_passwords_are_salted_scrypt_hashes():
    h1, h2 = hash_password("secret"), hash_password("secret")
    assert h1 != h2 and h1.startswith("scrypt$")  # salted
    assert verify_password("secret", h1) and not verify_password("Secret", h1)
    assert not verify_password("secret", "scrypt$1$1$1$zz$zz")
    assert not verify_password("secret", "plain")


def test_users_file_is_validated_naming_the_entry(tmp_path):
    good = tmp_path / "users.yaml"
    good.write_text(
        f"users:\n  - {{name: alice, password: '{hash_password('a')}', role: operator}}\n"
        f"  - {{name: bob, password: '{hash_password('b')}', role: viewer}}\n"
    )
    users = load_users(good)
    assert {u.name: u.role for u in users.values()} == {"alice": "operator", "bob": "viewer"}
    hashed = hash_password("a")
    cases = {
        "users:\n  - {name: a, password: plain, role: viewer}\n": "users[0].password",
        f"users:\n  - {{name: a, password: '{hashed}', role: admin}}\n": "users[0].role",
        "users: 3\n": "list 'users'",
        "users:\n  - {name: a}\n": "users[0].password: missing",
        f"users:\n  - {{name: a, password: '{hashed}'}}\n": "users[0].role: missing",
        f"users:\n  - {{name: a, password: '{hashed}', role: viewer, pw: x}}\n": "unknown key 'pw'",
        "users: [\n": "not a YAML users file",
    }
    for text, expected in cases.items():
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(UsersError, match=expected.replace("[", r"\[").replace("]", r"\]")):
            load_users(bad)
    with pytest.raises(UsersError, match="cannot read"):
        load_users(tmp_path / "missing.yaml")


def test_the_scada_block_of_the_schema_refuses_bad_values_naming_the_field():
    cfg = validate(defaults())
    assert cfg["scada"]["endpoint"].startswith("opc.tcp://127.0.0.1:")  # loopback by default
    assert cfg["scada"]["allow_anonymous"] is False
    assert "none" not in cfg["scada"]["security"]
    for field, value in (("security", ["None"]), ("security", []), ("endpoint", "http://x"),
                         ("chatter_max_changes", 0), ("allow_anonymous", "yes")):  # fmt: skip
        data = defaults()
        data["scada"][field] = value
        with pytest.raises(ConfigError, match=f"scada.{field}"):
            validate(data)


def test_hawt_scada_hashes_a_password_and_refuses_a_bad_users_file(tmp_path, monkeypatch, capsys):
    import io

    from hawt_bringup.cli import main

    monkeypatch.setattr("sys.stdin", io.StringIO("s3cret\n"))
    assert main(["scada", "--hash-password"]) == 0
    hashed = capsys.readouterr().out.strip()
    assert verify_password("s3cret", hashed) and not verify_password("s3cret\n", hashed)
    bad = tmp_path / "users.yaml"
    bad.write_text("users:\n  - {name: alice, password: alice, role: operator}\n")
    assert main(["scada", "--users", str(bad)]) == 2
    assert "users[0].password" in capsys.readouterr().err
    assert main(["scada", "--endpoint", "http://0.0.0.0:80"]) == 2
    assert "scada.endpoint" in capsys.readouterr().err


def test_hawt_launch_scada_adds_the_bridge_and_records_the_acknowledgements():
    from hawt_bringup.cli import build_parser
    from hawt_bringup.verbs.launch import launch_cfg as _launch_cfg

    from hawt_bringup.launch import graph_specs, recorded_topics

    args = build_parser().parse_args(
        ["launch", "--scada", "--set", "estimators.imm_gain.enabled=true"]
    )
    cfg = _launch_cfg(args)
    assert cfg["scada"]["enabled"] is True
    bridge = [s for s in graph_specs(cfg) if s.name == "scada_bridge"]
    assert len(bridge) == 1 and bridge[0].module == "hawt_scada.node" and bridge[0].subscribes == ()
    recorded = {name: (kind, qos) for name, kind, qos in recorded_topics(cfg)}
    ack = ("diagnostic_msgs/msg/DiagnosticStatus", "state")
    assert recorded["/wt01/fdi/kf/acknowledge"] == ack
    assert recorded["/wt01/fdi/imm/gain/acknowledge"] == ack
    plain = _launch_cfg(build_parser().parse_args(["launch"]))
    assert not [s for s in graph_specs(plain) if s.name == "scada_bridge"]
    assert not [n for n, _, _ in recorded_topics(plain) if n.endswith("/acknowledge")]


BAD_USERS = {  # users file -> what the refusal must name
    "missing": None,
    "unparsable": ("users: [ {name: a\n", "not a YAML users file"),
    "role": ("users:\n  - {name: a, password: 'HASH', role: admin}\n", "users[0].role"),
    "hash": ("users:\n  - {name: a, role: viewer}\n", "users[0].password: missing"),
}


def _bad_users(tmp_path, case: str):
    path = tmp_path / f"{case}.yaml"
    if BAD_USERS[case] is None:
        return path, "cannot read the users file"
    text, expected = BAD_USERS[case]
    path.write_text(text.replace("HASH", hash_password("a")))
    return path, expected


def _nothing_starts(monkeypatch) -> None:
    """Fail the test if a ROS context, a node process or the OPC UA server is started."""

    def started(*_a, **_k):
        raise AssertionError("something was started before the users file was checked")

    monkeypatch.setattr("hawt_common.runtime.init_context", started)
    monkeypatch.setattr("hawt_bringup.supervisor.Supervisor.start", started)
    monkeypatch.setattr("hawt_scada.server.ScadaServer.start", started)


@pytest.mark.parametrize("case", sorted(BAD_USERS))
def test_hawt_scada_refuses_a_bad_users_file_before_anything_starts(
    case, tmp_path, monkeypatch, capsys
):
    from hawt_bringup.cli import main

    _nothing_starts(monkeypatch)
    path, expected = _bad_users(tmp_path, case)
    assert main(["scada", "--users", str(path)]) == 2
    err = capsys.readouterr().err
    assert "scada.users" in err and str(path) in err and expected in err


@pytest.mark.parametrize("turbines", [1, 2])
@pytest.mark.parametrize("case", sorted(BAD_USERS))
def test_hawt_launch_scada_refuses_a_bad_users_file_before_anything_starts(
    case, turbines, tmp_path, monkeypatch, capsys
):
    from hawt_bringup.cli import main

    _nothing_starts(monkeypatch)
    path, expected = _bad_users(tmp_path, case)
    bag = tmp_path / "bag"
    argv = ["launch", "--scada", "--set", f"scada.users={path}", "--record", str(bag),
            "--turbines", str(turbines), "--duration", "5"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "scada.users" in err and expected in err
    assert not bag.exists()
    # the same file is no obstacle when the bridge is not launched
    from hawt_bringup.preflight import check_scada
    from hawt_common.config import load_scenario

    check_scada(load_scenario(None, [f"scada.users={path}"]))


def test_a_missing_trust_list_is_refused_before_anything_starts(tmp_path, monkeypatch, capsys):
    from hawt_bringup.cli import main

    _nothing_starts(monkeypatch)
    nowhere = tmp_path / "nowhere"
    assert main(["scada", "--trusted-certificates", str(nowhere)]) == 2
    assert "scada.trusted_certificates" in capsys.readouterr().err
    argv = ["launch", "--scada", "--set", f"scada.trusted_certificates={nowhere}",
            "--duration", "5"]  # fmt: skip
    assert main(argv) == 2
    assert "scada.trusted_certificates" in capsys.readouterr().err

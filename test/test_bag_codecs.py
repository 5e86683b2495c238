"""The struct-based CDR codecs of hawt_bag.cdr against rosbags' generic (de)serializer."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_bag.definitions import typestore as _typestore

from hawt_bag import BagError, cdr

JS = "sensor_msgs/msg/JointState"
IMU = "sensor_msgs/msg/Imu"
F64 = "std_msgs/msg/Float64"
FMA = "std_msgs/msg/Float64MultiArray"
CLOCK = "rosgraph_msgs/msg/Clock"
DIAG = "diagnostic_msgs/msg/DiagnosticArray"


def _store():
    return _typestore()


def _time(ns):
    T = _store().types
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ns, frame):
    return _store().types["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame)


STAMPS = [0, 1_500_000_123, 123 * 10**9 + 999_999_999]


@pytest.mark.parametrize("frame", ["", "a", "base_link", "tower"])
@pytest.mark.parametrize(
    "names,pos,vel,eff",
    [
        ([], [], [], []),
        (["rotor"], [], [1.25], []),
        (["blade_pitch"], [0.1], [], []),
        (["a", "bb", "ccc"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]),
        (["rotor"], [1.0], [2.0], [3.0]),
    ],
)
def test_joint_state_codec_matches_rosbags(frame, names, pos, vel, eff):
    store = _store()
    for ns in STAMPS:
        ref = store.types[JS](
            header=_header(ns, frame),
            name=names,
            position=np.array(pos, float),
            velocity=np.array(vel, float),
            effort=np.array(eff, float),
        )
        raw = bytes(store.serialize_cdr(ref, JS))
        ours = cdr.encode_joint_state(ns, frame, names, pos, vel, eff)
        assert ours == raw
        assert cdr.decode_joint_state(raw) == (ns, names, tuple(pos), tuple(vel), tuple(eff))
        assert cdr.stamp_ns_of(raw) == ns
        assert cdr.decode_joint_state_frame(raw) == frame


@pytest.mark.parametrize("frame", ["", "x", "tower_top", "abcdefg"])
def test_imu_codec_matches_rosbags(frame):
    store = _store()
    T = store.types
    v3 = T["geometry_msgs/msg/Vector3"]
    cov = np.arange(9, dtype=float)
    ref = T[IMU](
        header=_header(STAMPS[1], frame),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.1, y=0.2, z=0.3, w=0.9),
        orientation_covariance=cov + 1,
        angular_velocity=v3(x=1.0, y=2.0, z=3.0),
        angular_velocity_covariance=cov + 2,
        linear_acceleration=v3(x=-1.0, y=0.5, z=9.81),
        linear_acceleration_covariance=cov + 3,
    )
    raw = bytes(store.serialize_cdr(ref, IMU))
    ours = cdr.encode_imu(
        STAMPS[1],
        frame,
        (-1.0, 0.5, 9.81),
        tuple(cov + 3),
        (0.1, 0.2, 0.3, 0.9),
        tuple(cov + 1),
        (1.0, 2.0, 3.0),
        tuple(cov + 2),
    )
    assert ours == raw
    d = cdr.decode_imu(raw)
    assert d["stamp_ns"] == STAMPS[1] and d["frame_id"] == frame
    assert d["linear_acceleration"] == (-1.0, 0.5, 9.81) and d["orientation"] == (
        0.1,
        0.2,
        0.3,
        0.9,
    )
    assert d["angular_velocity_covariance"] == tuple(cov + 2)
    assert cdr.decode_imu_linear_acceleration(raw) == (STAMPS[1], (-1.0, 0.5, 9.81))
    default = store.deserialize_cdr(cdr.encode_imu(5, frame, (1.0, 2.0, 3.0)), IMU)
    assert default.orientation.w == 1.0 and default.linear_acceleration.z == 3.0


@pytest.mark.parametrize("value", [0.0, -1.5, 1e300, float("inf")])
def test_float64_codec_matches_rosbags(value):
    store = _store()
    raw = bytes(store.serialize_cdr(store.types[F64](data=value), F64))
    assert cdr.encode_float64(value) == raw
    assert cdr.decode_float64(raw) == value


@pytest.mark.parametrize(
    "dims,data,offset",
    [
        ([], [], 0),
        ([], [1.0], 0),
        ([("state", 3, 3)], [1.0, 2.0, 3.0], 0),
        ([("ab", 2, 6), ("cde", 3, 3)], list(np.arange(6.0)), 7),
        ([("x", 0, 0)], [], 0),
    ],
)
def test_float64_multi_array_codec_matches_rosbags(dims, data, offset):
    store = _store()
    T = store.types
    dim = T["std_msgs/msg/MultiArrayDimension"]
    layout = T["std_msgs/msg/MultiArrayLayout"](
        dim=[dim(label=l, size=s, stride=st) for l, s, st in dims], data_offset=offset
    )
    raw = bytes(store.serialize_cdr(T[FMA](layout=layout, data=np.array(data, float)), FMA))
    assert cdr.encode_float64_multi_array(data, dims, offset) == raw
    assert cdr.decode_float64_multi_array(raw) == (tuple(data), [tuple(d) for d in dims], offset)


@pytest.mark.parametrize("ns", STAMPS)
def test_clock_codec_matches_rosbags(ns):
    store = _store()
    raw = bytes(store.serialize_cdr(store.types[CLOCK](clock=_time(ns)), CLOCK))
    assert cdr.encode_clock(ns) == raw
    assert cdr.decode_clock(raw) == ns == cdr.stamp_ns_of(raw)


def test_stamp_of_diagnostic_array():
    store = _store()
    T = store.types
    status = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0, name="n", message="ok", hardware_id="h", values=[]
    )
    raw = bytes(store.serialize_cdr(T[DIAG](header=_header(STAMPS[2], ""), status=[status]), DIAG))
    assert cdr.stamp_ns_of(raw) == STAMPS[2]


@pytest.mark.parametrize("frame", ["", "f", "abcde"])
@pytest.mark.parametrize("values", [{}, {"k": "v"}, {"fault_type": "gain", "estimate": "0.66"}])
def test_diagnostic_status_decoder_matches_rosbags(frame, values):
    store = _store()
    T = store.types
    kvs = [T["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in values.items()]
    for level in (0, 1, 2):
        status = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level, name="fdi", message="m", hardware_id="wt01", values=kvs
        )
        msg = T[DIAG](header=_header(STAMPS[1], frame), status=[status])
        raw = bytes(store.serialize_cdr(msg, DIAG))
        assert cdr.decode_diagnostic_status(raw) == (level, values)
    empty = bytes(store.serialize_cdr(T[DIAG](header=_header(STAMPS[1], frame), status=[]), DIAG))
    assert cdr.decode_diagnostic_status(empty) == (0, {})
    for cut in range(len(raw)):
        with pytest.raises(cdr.CdrError, match="expected"):
            cdr.decode_diagnostic_status(raw[:cut])


def test_decoders_reject_truncated_and_wrong_data():
    js = cdr.encode_joint_state(STAMPS[1], "base", ["a", "bb"], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    imu = cdr.encode_imu(1, "tower_top", (1.0, 2.0, 3.0))
    fma = cdr.encode_float64_multi_array([1.0, 2.0], [("x", 2, 2)])
    cases = [
        (cdr.decode_joint_state, js),
        (cdr.decode_imu, imu),
        (cdr.decode_float64_multi_array, fma),
        (cdr.decode_float64, cdr.encode_float64(1.0)),
        (cdr.decode_clock, cdr.encode_clock(5)),
        (cdr.stamp_ns_of, cdr.encode_clock(5)),
    ]
    for decode, data in cases:
        for cut in range(len(data)):
            try:
                decode(data[:cut])
            except cdr.CdrError as exc:
                assert "expected" in str(exc) and "found" in str(exc)
            else:  # a prefix can only decode if it is itself a valid, shorter message
                assert decode in (cdr.decode_joint_state, cdr.decode_float64_multi_array)
    with pytest.raises(cdr.CdrError, match="encapsulation"):
        cdr.decode_joint_state(b"\x01\x00\x00\x00" + js[4:])
    with pytest.raises(cdr.CdrError, match="truncated"):
        cdr.decode_joint_state(js[:-8])
    with pytest.raises(BagError):  # CdrError is a BagError and a ValueError
        cdr.decode_imu(js[:10])
    with pytest.raises(ValueError):
        cdr.decode_float64(b"")
    with pytest.raises(cdr.CdrError):  # wrong type: a JointState is no Imu
        cdr.decode_imu(cdr.encode_joint_state(1, "", ["rotor"], [], [1.0], []))
    with pytest.raises(cdr.CdrError, match="Imu"):
        cdr.encode_imu(1, "", (1.0, 2.0))

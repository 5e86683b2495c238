"""hawt_bag.cdr_batch: the column decoders and row encoders give the generic codecs' values and
bytes; the DiagnosticArray encoder gives rosbags' bytes."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_bag.cdr import (
    decode_imu_linear_acceleration,
    decode_joint_state,
    encode_imu,
    encode_joint_state,
)
from hawt_bag.cdr_batch import (
    FieldReader,
    decode_column,
    encode_float64_multi_array_rows,
    encode_float64_rows,
    imu_nodding,
    joint_state_field,
)

from hawt_bag import cdr


def test_fixed_layout_readers_equal_generic_decoders():
    msgs = [encode_joint_state(10 * k, "", ["rotor"], velocity=[0.1 * k]) for k in range(5)]
    msgs += [encode_joint_state(100, "f", ["a", "rotor"], [1.0, 2.0], [3.0, 4.0])]  # layout change
    msgs += [encode_joint_state(110, "f", ["a", "rotor"], [1.5, 2.5], [3.5, 4.5])]
    msgs += [encode_joint_state(120, "", ["pitch"], velocity=[1.0])]  # joint absent: NaN
    msgs += [encode_joint_state(130 + k, "", ["rotor"], [9.0], [0.5 * k]) for k in range(3)]
    for field in (0, 1):
        cache = FieldReader(True)
        for data in msgs:
            stamp, names, pos, vel, _e = decode_joint_state(data)
            arr = (pos, vel)[field]
            ref = (
                arr[names.index("rotor")]
                if "rotor" in names and len(arr) > names.index("rotor")
                else float("nan")
            )
            got = joint_state_field(data, "rotor", field, cache)
            assert got[0] == stamp and (got[1] == ref or (np.isnan(ref) and np.isnan(got[1])))
    cache = FieldReader(False)
    imus = [encode_imu(5 * k, "tower", [0.01 * k, 0.2, 0.3], [0.1] * 9) for k in range(4)] + [
        encode_imu(99, "tower_long", [1.5, 0, 0])
    ]
    for data in imus:
        stamp, acc = decode_imu_linear_acceleration(data)
        assert imu_nodding(data, cache) == (stamp, acc[0])


def test_column_decoder_equals_per_message_decoding():
    """The numpy reading of a chunk's messages gives the per-message numbers, also across layout
    changes, absent joints and a bad message (reported at its position)."""
    msgs = [encode_joint_state(10 * k, "", ["rotor"], velocity=[0.1 * k]) for k in range(6)]
    msgs += [encode_joint_state(100, "f", ["a", "rotor"], [1.0, 2.0], [3.0, 4.0])]
    msgs += [encode_joint_state(120, "", ["pitch"], velocity=[1.0])]
    msgs += [encode_joint_state(130 + k, "", ["rotor"], velocity=[0.5 * k]) for k in range(3)]
    msgs += [encode_joint_state(140, "", ["rotor"], [7.0], [8.0])]  # same length as none before
    ref = [joint_state_field(d, "rotor", 1, FieldReader(True)) for d in msgs]
    cache = FieldReader(True)
    for lo, hi in ((0, 3), (3, len(msgs)), (0, len(msgs))):
        batch, want = msgs[lo:hi], ref[lo:hi]
        st, va, k, exc = decode_column(
            batch, lambda d: joint_state_field(d, "rotor", 1, cache), cache
        )
        assert exc is None and k == len(batch)
        assert st.tolist() == [w[0] for w in want]
        np.testing.assert_array_equal(va, [w[1] for w in want])
    imus = [encode_imu(5 * k, "tower", [0.01 * k, 0.2, 0.3], [0.1] * 9) for k in range(4)]
    cache = FieldReader(False)
    st, va, k, exc = decode_column(
        imus + [b"\x00\x01\x00\x00bad"] + imus, lambda d: imu_nodding(d, cache), cache
    )
    assert k == 4 and exc is not None
    assert st[:4].tolist() == [5 * j for j in range(4)] and va[:4].tolist() == [
        0.01 * j for j in range(4)
    ]


def test_row_encoders_equal_the_single_message_encoders():
    rng = np.random.default_rng(1)
    values = rng.normal(size=(7, 3))
    values[2, 1] = np.nan
    rows = encode_float64_rows(values[:, 1])
    assert [bytes(r) for r in rows] == [cdr.encode_float64(v) for v in values[:, 1].tolist()]
    dims = [("a,b,c", 3, 3)]
    rows = encode_float64_multi_array_rows(values, dims)
    assert [bytes(r) for r in rows] == [
        cdr.encode_float64_multi_array(v, dims) for v in values.tolist()
    ]
    assert cdr.decode_float64_multi_array(bytes(rows[0]))[1] == dims


@pytest.mark.parametrize("frame", ["", "f", "frame"])
def test_diagnostic_array_equals_rosbags(frame):
    from hawt_bag.definitions import typestore

    store = typestore()
    T = store.types
    for name, message, hw, values in [
        ("", "", "", {}),
        ("wt01/kf_estimator", "no fault \u00e9", "", {"a": "1", "bb": "22", "ccc": "333"}),
        ("x", "CUSUM 3.21 > 2.00", "hw", {"fault_type": "pitch_gain"}),
    ]:
        for level in (0, 1, 2, 3):
            msg = T["diagnostic_msgs/msg/DiagnosticArray"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=345), frame_id=frame
                ),
                status=[
                    T["diagnostic_msgs/msg/DiagnosticStatus"](
                        level=level,
                        name=name,
                        message=message,
                        hardware_id=hw,
                        values=[
                            T["diagnostic_msgs/msg/KeyValue"](key=k, value=v)
                            for k, v in values.items()
                        ],
                    )
                ],
            )
            ref = bytes(store.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))
            ours = cdr.encode_diagnostic_array(
                12_000_000_345, level, name, message, values, hw, frame
            )
            assert ours == ref


@pytest.mark.parametrize("joint", ["rotor", "generator"])
def test_reader_reads_either_joint_of_a_changing_array_at_its_offset(joint):
    """Rotor and generator speed share one velocity array whose values change every message:
    after the first, each message is read at the learned offset (the fast path), with the
    generic decoder's number; a message with the joints swapped (same length) is not."""
    msgs = [encode_joint_state(10 * k, "", ["rotor", "generator"], velocity=[0.1 * k, -0.2 * k])
            for k in range(6)]  # fmt: skip
    swapped = encode_joint_state(99, "", ["generator", "rotor"], velocity=[5.0, 6.0])
    cache = FieldReader(True)
    joint_state_field(msgs[0], joint, 1, cache)
    for data in msgs[1:]:
        stamp, names, _p, vel, _e = decode_joint_state(data)
        assert cache.read(data) == (stamp, vel[names.index(joint)])
    assert cache.read(swapped) is None
    st, va, k, exc = decode_column(msgs, lambda d: joint_state_field(d, joint, 1, cache), cache)
    want = [decode_joint_state(d)[3][["rotor", "generator"].index(joint)] for d in msgs]
    assert exc is None and k == len(msgs) and va.tolist() == want

"""Embedded message definitions: the ``ros2msg`` schema text and RIHS01 type hash of a type.

The types of the topic contract are tabled here (as rosbags' Jazzy typestore generates them;
test_bag.py checks them): importing the typestore costs ~0.2 s, more than replaying minutes of
data. Other types come from rosbags' typestore.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from hawt_bag.errors import BagError

__all__ = ["KNOWN_DEFINITIONS", "message_definition", "typestore"]


@lru_cache(maxsize=1)
def typestore() -> Any:
    """Rosbags' ROS 2 Jazzy typestore (imported on first use)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


# type: (definition, RIHS01 hash)
KNOWN_DEFINITIONS: dict[str, tuple[str, str]] = {
    "std_msgs/msg/Float64": (
        "float64 data\n",
        "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
    ),
    "std_msgs/msg/Float64MultiArray": (
        "std_msgs/MultiArrayLayout layout\n"
        "float64[] data\n"
        "================================================================================\n"
        "MSG: std_msgs/MultiArrayLayout\n"
        "std_msgs/MultiArrayDimension[] dim\n"
        "uint32 data_offset\n"
        "================================================================================\n"
        "MSG: std_msgs/MultiArrayDimension\n"
        "string label\n"
        "uint32 size\n"
        "uint32 stride\n",
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    ),
    "diagnostic_msgs/msg/DiagnosticArray": (
        "std_msgs/Header header\n"
        "diagnostic_msgs/DiagnosticStatus[] status\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\n"
        "builtin_interfaces/Time stamp\n"
        "string frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n"
        "================================================================================\n"
        "MSG: diagnostic_msgs/DiagnosticStatus\n"
        "byte OK=0\n"
        "byte WARN=1\n"
        "byte ERROR=2\n"
        "byte STALE=3\n"
        "byte level\n"
        "string name\n"
        "string message\n"
        "string hardware_id\n"
        "diagnostic_msgs/KeyValue[] values\n"
        "================================================================================\n"
        "MSG: diagnostic_msgs/KeyValue\n"
        "string key\n"
        "string value\n",
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    ),
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\n"
        "string[] name\n"
        "float64[] position\n"
        "float64[] velocity\n"
        "float64[] effort\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\n"
        "builtin_interfaces/Time stamp\n"
        "string frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n",
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    ),
    "sensor_msgs/msg/Imu": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\n"
        "float64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\n"
        "float64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\n"
        "float64[9] linear_acceleration_covariance\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\n"
        "builtin_interfaces/Time stamp\n"
        "string frame_id\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Quaternion\n"
        "float64 x\n"
        "float64 y\n"
        "float64 z\n"
        "float64 w\n"
        "================================================================================\n"
        "MSG: geometry_msgs/Vector3\n"
        "float64 x\n"
        "float64 y\n"
        "float64 z\n",
        "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
    ),
    "rosgraph_msgs/msg/Clock": (
        "builtin_interfaces/Time clock\n"
        "================================================================================\n"
        "MSG: builtin_interfaces/Time\n"
        "int32 sec\n"
        "uint32 nanosec\n",
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    ),
}


@lru_cache(maxsize=64)
def message_definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg definition text, RIHS01 type hash) of a ROS 2 message type."""
    known = KNOWN_DEFINITIONS.get(msgtype)
    if known is not None:
        return known
    store = typestore()
    if msgtype not in store.types:
        raise BagError(
            f"unknown message type {msgtype!r}: expected a ROS 2 Jazzy type such as "
            "'std_msgs/msg/Float64'"
        )
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)

"""Declared ROS parameters that bring a scenario into a node: ``scenario``, ``set`` and ``seed``."""

from __future__ import annotations

from typing import Any

from rclpy.node import Node

from hawt_common.config import load_scenario


def declare_scenario(node: Node) -> dict[str, Any]:
    """Declare the scenario parameters and load (validate) the scenario they name."""
    path = node.declare_parameter("scenario", "").value or None
    overrides = [s for s in node.declare_parameter("set", [""]).value if s]
    seed = node.declare_parameter("seed", -1).value
    return load_scenario(path, overrides, seed if seed >= 0 else None)


def ros_args(
    scenario: str, namespace: str | None, extra: dict[str, Any] | None = None
) -> list[str]:
    """Command-line ROS arguments of a node process started by the launcher.

    ``scenario`` is the path of the resolved scenario file, ``extra`` further parameters;
    ``namespace`` None: no ``__ns`` remap (a process serving several namespaces, whose nodes
    take theirs from the ``namespaces`` parameter: :func:`hawt_common.runtime.namespaced_nodes`).
    """
    out = ["--ros-args"] + (["-r", f"__ns:={namespace}"] if namespace is not None else [])
    out += ["-p", f"scenario:={scenario}"]
    for key, value in (extra or {}).items():
        if isinstance(value, list):  # (an empty list would have no type: [""], no entry)
            value = "[" + ",".join(f'"{v}"' for v in value or [""]) + "]"
        out += ["-p", f"{key}:={value}"]
    return out

"""IMM estimator node: pitch-actuator gain or delay and wind speed from the measurement topics (7).

One node runs one IMM bank, chosen by the ROS parameter ``kind`` ("gain" | "delay", default
"gain"); a gain and a delay node can run side by side in one namespace (:mod:`.topics`). Inputs,
pairing and the latched alarm come from :class:`~hawt_fdi_common.estimator_node.EstimatorNode`.

The node is named ``imm_<kind>``. The name has to be chosen before the node exists, so it is
taken from ``parameter_overrides`` (in-process) or, in :func:`main`, from the command line
(``-p kind:=...``); the launcher also remaps ``__node`` explicitly. The ``kind`` actually used is
always the declared parameter, read once the node exists (:attr:`IMMNode.kind`).
"""

from __future__ import annotations

import sys
from typing import Any

from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator_node import EstimatorNode
from hawt_fdi_common.registry import EstimatorKind
from rclpy.parameter import Parameter

from hawt_fdi_common import registry
from hawt_fdi_imm.imm import IMMError

DEFAULT_KIND = "gain"
KINDS = ("gain", "delay")  # the banks of hawt_fdi_imm.kinds


def kind_override(parameter_overrides: list[Parameter] | None) -> str | None:
    """The ``kind`` among explicit parameter overrides, if any."""
    for p in parameter_overrides or ():
        if p.name == "kind":
            return str(p.value)
    return None


def kind_from_args(args: list[str] | None) -> str | None:
    """The ``kind`` given on a command line as ``--ros-args ... -p [node:]kind:=X``, if any.

    The last one wins."""
    argv = list(sys.argv if args is None else args)
    kind = None
    in_ros = False
    for i, a in enumerate(argv):
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a in ("-p", "--param") and i + 1 < len(argv):
            name, sep, value = argv[i + 1].partition(":=")
            if sep and name.rpartition(":")[2] == "kind":
                kind = value.strip().strip("'\"")
    return kind


class IMMNode(EstimatorNode):
    """One IMM bank ('gain' or 'delay') as a node: estimate, wind speed, probabilities, alarm; the
    record (:mod:`hawt_fdi_imm.kinds`) is the one of the declared ``kind``."""

    def __init__(self, cfg: dict[str, Any] | None = None, **kwargs: Any) -> None:
        hint = kind_override(kwargs.get("parameter_overrides")) or DEFAULT_KIND
        super().__init__(cfg, f"imm_{hint}", **kwargs)  # reads self.record -> self.kind

    @property
    def record(self) -> EstimatorKind:  # type: ignore[override]
        """The registered kind of this node's bank."""
        return registry.get(f"imm_{self.kind}")

    @property
    def kind(self) -> str:
        """The declared ``kind`` parameter (declared on first use: while the base class builds)."""
        if not self.has_parameter("kind"):
            kind = self.declare_parameter("kind", DEFAULT_KIND).value
            if kind not in KINDS:
                raise IMMError(f"parameter kind: expected 'gain' or 'delay', found {kind!r}")
        return self.get_parameter("kind").value


def main(args: list[str] | None = None) -> int:
    """Run one IMM node; ``-p kind:=gain|delay`` on the command line picks the bank."""
    kind = kind_from_args(args)
    overrides = [Parameter("kind", value=kind)] if kind is not None else []
    return run_nodes(lambda ctx: [IMMNode(context=ctx, parameter_overrides=overrides)], args)


if __name__ == "__main__":
    raise SystemExit(main())

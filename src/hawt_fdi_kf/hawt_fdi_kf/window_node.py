"""Window KF estimator node (section 6.3): sigma over a moving window and the wind speed."""

from __future__ import annotations

from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator_node import EstimatorNode

from hawt_fdi_kf import kinds


class WindowNode(EstimatorNode):
    """The ROS node of :data:`hawt_fdi_kf.kinds.WINDOW`: its values on Float64 topics, the labelled
    innovation, the alarm latched and on /diagnostics (the sample loop is
    :class:`EstimatorNode`'s)."""

    record = kinds.WINDOW


def main(args: list[str] | None = None) -> int:
    """Run the node (``-p namespaces:=[...]``: one node for several turbines)."""
    return run_nodes(lambda ctx: [WindowNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())

"""Diagnosis node: the turbine's one diagnosis from its five input topics (issue 21)."""

from __future__ import annotations

from hawt_common.runtime import run_nodes
from hawt_fdi_common.estimator_node import EstimatorNode

from hawt_fdi_diag import kinds


class DiagnosisNode(EstimatorNode):
    """The ROS node of :data:`hawt_fdi_diag.kinds.DIAGNOSIS`: the labelled state array per
    sample, the diagnosis latched on ``fdi/diagnosis`` and on /diagnostics (the sample loop is
    :class:`EstimatorNode`'s)."""

    record = kinds.DIAGNOSIS


def main(args: list[str] | None = None) -> int:
    """Run the node (``-p namespaces:=[...]``: one node for several turbines)."""
    return run_nodes(lambda ctx: [DiagnosisNode(context=ctx)], args)


if __name__ == "__main__":
    raise SystemExit(main())

"""Markdown reports with PNG figures: of an evaluation campaign (``hawt evaluate``,
:mod:`hawt_analysis.report_campaign`) and of a bag (``hawt report BAG``,
:mod:`hawt_analysis.report_bag`); the figures are in :mod:`hawt_analysis.figures`."""

from __future__ import annotations

from hawt_analysis.figures import COLORS, LABELS, delay_figure, run_figure, tradeoff_figure
from hawt_analysis.report_bag import bag_report
from hawt_analysis.report_campaign import write_campaign_report

__all__ = [
    "COLORS",
    "LABELS",
    "bag_report",
    "delay_figure",
    "run_figure",
    "tradeoff_figure",
    "write_campaign_report",
]

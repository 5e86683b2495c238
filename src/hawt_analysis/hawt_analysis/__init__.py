"""hawt_analysis."""

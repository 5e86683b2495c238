"""hawt_common."""

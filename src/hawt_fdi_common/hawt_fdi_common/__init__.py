"""hawt_fdi_common."""

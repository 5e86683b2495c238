"""hawt_bag."""

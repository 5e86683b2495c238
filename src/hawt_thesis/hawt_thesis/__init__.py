"""hawt_thesis: the thesis experiments reproduced offline (``hawt experiment``); development."""

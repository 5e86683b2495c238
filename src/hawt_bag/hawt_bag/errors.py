"""The exceptions and warnings of :mod:`hawt_bag`: messages say what was expected and found."""

from __future__ import annotations

from hawt_common.errors import HawtError

__all__ = ["BagError", "BagWarning", "CdrError"]


class BagError(HawtError):
    """A bag that cannot be written or read; the message says what was expected and found."""


class CdrError(BagError, ValueError):
    """CDR data that cannot be decoded (truncated, wrong type, wrong encapsulation)."""


class BagWarning(UserWarning):
    """A bag that is readable but incomplete (writer killed, summary or metadata.yaml missing)."""

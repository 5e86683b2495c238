"""The schema section ``estimators.diagnosis``: ``enabled`` and the fields of
:class:`~hawt_fdi_diag.settings.DiagnoserSettings` (their defaults and meanings are there)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from hawt_common.fields import Field, positive

from hawt_fdi_diag.settings import DiagnoserSettings


def _field(f: Any) -> Field:
    doc = f.metadata["doc"]
    if f.type == "int":
        return Field(int, f.default, lambda v: v >= 1, "an integer >= 1", doc=doc)
    return positive(f.default, doc)


DIAGNOSIS: dict[str, Any] = {
    "enabled": Field(bool, False, doc="run the diagnosis (hawt_fdi_diag)"),
    **{f.name: _field(f) for f in fields(DiagnoserSettings)},
}

"""The IMM's preflight (run by ``hawt_bringup.preflight`` before anything of a run starts): the
model set must build and the transition matrix must be valid."""

from __future__ import annotations

from typing import Any

from hawt_turbine.linear import ModelError

from hawt_fdi_imm.banks import build_bank
from hawt_fdi_imm.imm import IMMError, transition_matrix


def check(cfg: dict[str, Any], kind: Any) -> None:
    """Raise :class:`IMMError` naming ``estimators.<kind>.values|transition`` if the bank of
    ``kind`` (a registry record) cannot run."""
    bank_kind = kind.estimator_args["kind"]
    e = cfg["estimators"][kind.kind]
    try:
        bank = build_bank(cfg, bank_kind)
    except (ModelError, ValueError, ArithmeticError) as exc:
        raise IMMError(f"{kind.section}.values: {exc}") from None
    try:
        transition_matrix(bank.n_modes, e["pi11"], e["transition"])
    except (ValueError, TypeError) as exc:
        raise IMMError(f"{kind.section}.transition: {exc}") from None

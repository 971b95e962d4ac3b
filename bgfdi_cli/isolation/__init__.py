"""Isolation: the structural fault signature matrix (FSM) and the candidate faults of an alarm pattern.

The FSM is derived from the model of the ARRs (:mod:`bgfdi_cli.model`, docs/design.md §3–§4), the
same term lists the residual engine evaluates, never typed by hand:

* :mod:`._names` — fault and residual names, the fault targets;
* :mod:`._fsm` — :class:`FaultSignatureMatrix` (signatures, candidates, isolability, views) and
  :func:`build_fsm`;
* :mod:`._signatures` — :class:`Stretch`: the residual engine re-evaluated on an alarm window
  under a fault hypothesis (the model's corrections, :mod:`bgfdi_cli.model.faults`);
* :mod:`._rank` — :class:`Fitter`, :func:`rank`, :class:`Estimate`: one magnitude per candidate by
  least squares, its interval and explained share, candidates most likely first;
* :mod:`._diagnoses` — :func:`minimal_diagnoses`: several faults at once (minimal hitting sets);
* :mod:`._words` — :func:`describe`: an estimate in words.
"""

from __future__ import annotations

from bgfdi_cli.isolation._diagnoses import conflicts, minimal_diagnoses, minimal_hitting_sets
from bgfdi_cli.isolation._fsm import FaultSignatureMatrix, build_fsm, candidates
from bgfdi_cli.isolation._names import (
    all_residual_names,
    split_fault,
    split_residual,
    vehicle_targets,
    wheel_targets,
)
from bgfdi_cli.isolation._rank import EXPLAINS, TIE, Estimate, Fitter, leading, onset_cost, rank, tied
from bgfdi_cli.isolation._signatures import Stretch
from bgfdi_cli.isolation._words import WHEEL_WORDS, describe, estimate_lines

__all__ = [
    "EXPLAINS",
    "TIE",
    "leading",
    "tied",
    "WHEEL_WORDS",
    "Estimate",
    "FaultSignatureMatrix",
    "Fitter",
    "Stretch",
    "all_residual_names",
    "build_fsm",
    "candidates",
    "conflicts",
    "describe",
    "estimate_lines",
    "minimal_diagnoses",
    "minimal_hitting_sets",
    "onset_cost",
    "rank",
    "split_fault",
    "split_residual",
    "vehicle_targets",
    "wheel_targets",
]

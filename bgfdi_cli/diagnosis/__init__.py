"""Diagnosis (docs/design.md §3, §4): residuals → alarm episodes → candidate faults.

Public face: :func:`diagnose` → :class:`Diagnosis` (computes, writes nothing), and
:func:`diagnose_blocks`, the same for a log read in blocks (bounded memory); the alarm logic
:func:`episodes`, :func:`assign_candidates`; the result types; the scoring of a diagnosis against
its ground truth, :func:`score` → :class:`DetectionScore`.

The output files are written by :mod:`bgfdi_cli.outputs` and the report by :mod:`bgfdi_cli.report`:
both read a :class:`Diagnosis`, and the command line composes them.

Names are imported on first use (PEP 562): the result types are light, while :func:`diagnose`
pulls in the residual engine (numba), so a caller that needs only :class:`DiagnoseSettings` does
not pay for it (``bgfdi diagnose`` loads numba on a thread while the log is read).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

_WHERE = {
    "Episode": "_alarms",
    "episodes": "_alarms",
    "assign_candidates": "_diagnose",
    "diagnose": "_diagnose",
    "diagnose_blocks": "_stream",
    "DetectionScore": "_scoring",
    "FaultScore": "_scoring",
    "score": "_scoring",
    "AlarmEpisode": "_result",
    "DiagnoseSettings": "_result",
    "Diagnosis": "_result",
    "FaultDiagnosis": "_result",
    "rank_alarms": "_ranking",
    "Unavailable": "_result",
}

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis._alarms import Episode, episodes
    from bgfdi_cli.diagnosis._diagnose import assign_candidates, diagnose
    from bgfdi_cli.diagnosis._ranking import rank_alarms
    from bgfdi_cli.diagnosis._result import (
        AlarmEpisode,
        DiagnoseSettings,
        Diagnosis,
        FaultDiagnosis,
        Unavailable,
    )
    from bgfdi_cli.diagnosis._scoring import DetectionScore, FaultScore, score
    from bgfdi_cli.diagnosis._stream import diagnose_blocks


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = [
    "AlarmEpisode",
    "DetectionScore",
    "DiagnoseSettings",
    "Diagnosis",
    "Episode",
    "FaultDiagnosis",
    "FaultScore",
    "Unavailable",
    "assign_candidates",
    "diagnose",
    "diagnose_blocks",
    "episodes",
    "rank_alarms",
    "score",
]

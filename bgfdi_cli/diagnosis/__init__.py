"""Diagnosis (DESIGN §3, §7): residuals → alarm episodes → candidate faults → output files.

Public face: :func:`diagnose` → :class:`Diagnosis`; :func:`write_outputs`; the alarm logic
:func:`episodes`; the result types.

Names are imported on first use (PEP 562): the result types are light, while :func:`diagnose`
pulls in the residual engine (numba) and the writers pyarrow.parquet, so a caller that needs only
:class:`DiagnoseSettings` does not pay for them (``bgfdi diagnose`` loads numba on a thread while
the log is read).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

_WHERE = {
    "Episode": "_alarms",
    "episodes": "_alarms",
    "assign_candidates": "_diagnose",
    "diagnose": "_diagnose",
    "ALARM_COLUMNS": "_outputs",
    "OUTPUT_FILES": "_outputs",
    "alarm_rows": "_outputs",
    "residual_table": "_outputs",
    "summary": "_outputs",
    "write_outputs": "_outputs",
    "AlarmEpisode": "_result",
    "DiagnoseSettings": "_result",
    "Diagnosis": "_result",
    "Unavailable": "_result",
}

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis._alarms import Episode, episodes
    from bgfdi_cli.diagnosis._diagnose import assign_candidates, diagnose
    from bgfdi_cli.diagnosis._outputs import (
        ALARM_COLUMNS,
        OUTPUT_FILES,
        alarm_rows,
        residual_table,
        summary,
        write_outputs,
    )
    from bgfdi_cli.diagnosis._result import AlarmEpisode, DiagnoseSettings, Diagnosis, Unavailable


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = [
    "ALARM_COLUMNS",
    "OUTPUT_FILES",
    "AlarmEpisode",
    "DiagnoseSettings",
    "Diagnosis",
    "Episode",
    "Unavailable",
    "alarm_rows",
    "assign_candidates",
    "diagnose",
    "episodes",
    "residual_table",
    "summary",
    "write_outputs",
]

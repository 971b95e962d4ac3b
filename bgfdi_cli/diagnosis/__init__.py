"""Diagnosis (DESIGN §3, §7): residuals → alarm episodes → candidate faults → output files.

Public face: :func:`diagnose` → :class:`Diagnosis`; :func:`write_outputs`; the alarm logic
:func:`episodes`; the result types.
"""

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

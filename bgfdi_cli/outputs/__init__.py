"""The output files of a diagnosis (docs/design.md §7): consumers of a :class:`~bgfdi_cli.diagnosis.Diagnosis`.

* :func:`write_outputs` — the output folder, atomic as a set: ``alarms.csv``, ``alarms.parquet``,
  ``residuals.parquet``, ``summary.json`` and, through the writer it is given, ``report.pdf``
  (:data:`OUTPUT_FILES`);
* the alarm table :func:`alarm_rows` (:data:`ALARM_COLUMNS`), :func:`write_alarms_csv`,
  :func:`alarm_table`, :func:`write_alarms_parquet`;
* the residual table :func:`residual_table` (:data:`UNITS`), :func:`write_residuals`;
* the summary document :func:`summary`, :func:`write_summary`; :func:`provenance`.

Every file is byte-deterministic: no creation times, sorted JSON keys, fixed float formatting,
parquet with fixed compression and no pandas metadata. Nothing here draws: the report is
``bgfdi_cli.report``, composed by the caller. Names are imported on first use (PEP 562): the
writers pull in pyarrow only when called.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bgfdi_cli._lazy import lazy_attributes

_WHERE = {
    "ALARM_COLUMNS": "_alarms",
    "alarm_rows": "_alarms",
    "alarm_table": "_alarms",
    "round_s": "_alarms",
    "write_alarms_csv": "_alarms",
    "write_alarms_parquet": "_alarms",
    "CAMPAIGN_FILES": "_campaign",
    "CASE_COLUMNS": "_campaign",
    "case_rows": "_campaign",
    "junit_xml": "_campaign",
    "write_campaign": "_campaign",
    "FLEET_COLUMNS": "_fleet",
    "FLEET_FILES": "_fleet",
    "fleet_rows": "_fleet",
    "write_fleet": "_fleet",
    "OUTPUT_FILES": "_folder",
    "REPORT_FILE": "_folder",
    "ReportWriter": "_folder",
    "write_outputs": "_folder",
    "jsonable": "_provenance",
    "json_text": "_provenance",
    "provenance": "_provenance",
    "UNITS": "_residuals",
    "residual_table": "_residuals",
    "write_residuals": "_residuals",
    "summary": "_summary",
    "write_summary": "_summary",
}

if TYPE_CHECKING:
    from bgfdi_cli.outputs._alarms import (
        ALARM_COLUMNS,
        alarm_rows,
        alarm_table,
        round_s,
        write_alarms_csv,
        write_alarms_parquet,
    )
    from bgfdi_cli.outputs._campaign import CAMPAIGN_FILES, CASE_COLUMNS, case_rows, junit_xml, write_campaign
    from bgfdi_cli.outputs._fleet import FLEET_COLUMNS, FLEET_FILES, fleet_rows, write_fleet
    from bgfdi_cli.outputs._folder import OUTPUT_FILES, REPORT_FILE, ReportWriter, write_outputs
    from bgfdi_cli.outputs._provenance import json_text, jsonable, provenance
    from bgfdi_cli.outputs._residuals import UNITS, residual_table, write_residuals
    from bgfdi_cli.outputs._summary import summary, write_summary


__getattr__, __dir__ = lazy_attributes(__name__, _WHERE, globals())


__all__ = [
    "ALARM_COLUMNS",
    "CAMPAIGN_FILES",
    "CASE_COLUMNS",
    "FLEET_COLUMNS",
    "FLEET_FILES",
    "OUTPUT_FILES",
    "REPORT_FILE",
    "UNITS",
    "ReportWriter",
    "alarm_rows",
    "alarm_table",
    "case_rows",
    "json_text",
    "fleet_rows",
    "jsonable",
    "junit_xml",
    "provenance",
    "residual_table",
    "round_s",
    "summary",
    "write_alarms_csv",
    "write_alarms_parquet",
    "write_campaign",
    "write_fleet",
    "write_outputs",
    "write_residuals",
    "write_summary",
]

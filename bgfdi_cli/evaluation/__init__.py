"""Evaluation campaigns (docs/design.md §9, ``bgfdi evaluate``): does the diagnosis catch every fault?

Each fault of a :class:`Catalogue` (:func:`default_catalogue`: every column of the fault signature
matrix; :func:`load_catalogue`: one's own TOML) is injected in memory at several onsets into each
healthy log (the co-simulation of :mod:`bgfdi_cli.injection`), every case is diagnosed and scored
against its ground truth (:func:`bgfdi_cli.diagnosis.score`); the healthy logs themselves are the
false-alarm cases. :func:`campaign_metrics` gives the rates, delays and isolation scores,
:func:`parse_gate` / :func:`check_gates` the CI gates, :func:`sweep` the smallest detectable
magnitude per class. Computes only: the files are written by :mod:`bgfdi_cli.outputs`, the PDF
by :mod:`bgfdi_cli.report`.
"""

from bgfdi_cli.evaluation._cases import (
    HEALTHY,
    CampaignRunner,
    Case,
    CaseResult,
    class_cases,
    generate_cases,
    log_name,
    score_case,
    truth_results,
)
from bgfdi_cli.evaluation._catalogue import (
    DEFAULT_KINDS,
    DEFAULT_ONSET_FRACTIONS,
    REFERENCE_MAGNITUDES,
    Catalogue,
    FaultClass,
    amplitude_key,
    default_catalogue,
    load_catalogue,
    parse_catalogue,
    scale_factors,
)
from bgfdi_cli.evaluation._gates import Gate, GateError, GateResult, check_gates, parse_gate
from bgfdi_cli.evaluation._metrics import (
    COLUMN_METRICS,
    FAULT_METRICS,
    HEALTHY_METRICS,
    MISSED,
    NO_CANDIDATE,
    campaign_metrics,
    confusion,
    fault_metrics,
    healthy_metrics,
)
from bgfdi_cli.evaluation._run import (
    CasesLost,
    RunSpec,
    SweepResult,
    campaign_cases,
    make_runner,
    run_cases,
    run_truth,
    sweep,
)

#: every metric name a gate may use
METRIC_NAMES: tuple[str, ...] = tuple(dict.fromkeys(
    (*FAULT_METRICS, *HEALTHY_METRICS, "false_alarms_healthy", *COLUMN_METRICS)))

__all__ = [
    "COLUMN_METRICS",
    "CasesLost",
    "DEFAULT_KINDS",
    "DEFAULT_ONSET_FRACTIONS",
    "FAULT_METRICS",
    "HEALTHY",
    "HEALTHY_METRICS",
    "METRIC_NAMES",
    "MISSED",
    "NO_CANDIDATE",
    "REFERENCE_MAGNITUDES",
    "CampaignRunner",
    "Case",
    "CaseResult",
    "Catalogue",
    "FaultClass",
    "Gate",
    "GateError",
    "GateResult",
    "RunSpec",
    "SweepResult",
    "amplitude_key",
    "campaign_cases",
    "campaign_metrics",
    "check_gates",
    "class_cases",
    "confusion",
    "default_catalogue",
    "fault_metrics",
    "generate_cases",
    "healthy_metrics",
    "load_catalogue",
    "log_name",
    "make_runner",
    "parse_catalogue",
    "parse_gate",
    "run_cases",
    "run_truth",
    "scale_factors",
    "score_case",
    "sweep",
    "truth_results",
]

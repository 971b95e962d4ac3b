"""Traction-system simulator (docs/design.md §2): plant, drives, sensors.

Public face:

* :func:`simulate` — a lift or road drive, with a scenario's plant faults → :class:`SimResult`;
* :func:`replay` — open-loop replay of given voltages (for ``bgfdi inject``), bitwise deterministic;
* :func:`initial_state_from_log` — plant state at a log's first sample, for :func:`replay`;
* :func:`check_physical`, :func:`check_finite` — a faulty plant's parameters in range, its
  outputs finite (``simulate`` and ``inject`` alike);
* :func:`measure` — sensors (noise, quantization, vehicle-rate sampling, sensor faults) → ``Log``;
* :func:`truth_document` — the ground-truth JSON document of a simulated log (:func:`road_truth`:
  its road segments and when each was in force);
* :func:`write_simulated` — a simulated log and its ground truth, written side by side.
"""

from bgfdi_cli.simulation._checks import check_finite, check_physical
from bgfdi_cli.simulation._drives import (
    DRIVES,
    PROFILES,
    YAW_PROFILES,
    lift_excitation,
    load_profile_csv,
    profile_names,
    speed_reference,
    yaw_reference,
)
from bgfdi_cli.simulation._io import write_simulated
from bgfdi_cli.simulation._plant import (
    SimResult,
    chain_matrix,
    initial_state_from_log,
    replay,
    rest_state,
    run_closed_loop,
    vehicle_vector,
)
from bgfdi_cli.simulation._sensors import (
    measure,
    measure_signals,
    quantize_angle,
    signals_to_log,
    vehicle_rate,
    vehicle_sample_index,
)
from bgfdi_cli.simulation._simulate import (
    CONTROLLERS,
    road_truth,
    simulate,
    time_base,
    true_parameters,
    truth_document,
)

__all__ = [
    "CONTROLLERS", "DRIVES", "PROFILES", "YAW_PROFILES", "SimResult", "chain_matrix", "check_finite", "check_physical",
    "initial_state_from_log", "lift_excitation", "load_profile_csv", "measure", "measure_signals",
    "profile_names", "quantize_angle", "replay", "rest_state", "road_truth", "run_closed_loop", "signals_to_log",
    "simulate", "speed_reference", "time_base", "true_parameters", "truth_document",
    "vehicle_rate", "vehicle_sample_index", "vehicle_vector", "write_simulated", "yaw_reference",
]

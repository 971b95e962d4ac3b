"""Fault injection (docs/design.md §6, ``bgfdi inject``): co-simulation with real data.

A healthy log's voltages drive the model twice, healthy and faulty; on a road log the healthy
replay follows the logged speed and yaw rate (:func:`drive_targets`) and the faulty one takes its
body force and yaw moment; the difference of the outputs is added to the logged signals
(:func:`plant_effect`, :func:`inject_stream`); sensor faults change
the logged signals directly. :func:`inject_file` writes the faulty log in the input's format and a
ground truth beside it, through the format-preserving rewriters of :mod:`bgfdi_cli.logs`;
:func:`inject_log` does the same on a loaded log in memory; :func:`check_paths` refuses outputs
that would overwrite the input or its ground truth; :func:`trajectories` gives the healthy and
faulty vehicle paths (paper Figs. 10, 12, 14), which :func:`bgfdi_cli.report.write_trajectory_plot`
draws.
"""

from bgfdi_cli.injection._effect import (
    VEHICLE_OUTPUTS,
    WHEEL_OUTPUTS,
    PlantEffect,
    drive_targets,
    inject_log,
    inject_stream,
    plant_effect,
    split_name,
)
from bgfdi_cli.injection._run import (
    InjectionResult,
    Trajectories,
    check_paths,
    inject_file,
    scenario_metadata,
    trajectories,
)

__all__ = [
    "VEHICLE_OUTPUTS",
    "WHEEL_OUTPUTS",
    "InjectionResult",
    "Trajectories",
    "PlantEffect",
    "check_paths",
    "drive_targets",
    "inject_file",
    "inject_log",
    "inject_stream",
    "plant_effect",
    "scenario_metadata",
    "split_name",
    "trajectories",
]

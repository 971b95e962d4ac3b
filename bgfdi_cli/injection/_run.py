"""``bgfdi inject`` as a library call: log file in, faulty log file (same format) and ground truth out."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bgfdi_cli import __version__
from bgfdi_cli._atomic import atomic_path
from bgfdi_cli._guards import refuse_overwrite, same_file
from bgfdi_cli.config import VehicleConfig, load_config
from bgfdi_cli.errors import LogError, ScenarioError
from bgfdi_cli.injection._effect import PlantEffect, inject_stream, plant_effect
from bgfdi_cli.params import ParameterSet
from bgfdi_cli.scenario import Scenario, ground_truth


@dataclass(frozen=True)
class InjectionResult:
    """What :func:`inject_file` did.

    output, truth : Path — the faulty log and its ground-truth JSON
    changed : int — CSV cells or MCAP messages whose values changed
    log : Log — the input log as loaded
    effect : PlantEffect — the replays and the plant outputs' differences
    scenario : Scenario
    truth_doc : dict — the ground truth written
    """

    output: Path
    truth: Path
    changed: int
    log: Any
    effect: PlantEffect
    scenario: Scenario
    truth_doc: dict[str, Any]


def _check_targets(scenario: Scenario, log: Any) -> None:
    for k, f in enumerate(scenario.faults, start=1):
        if f.is_sensor and f.wheel is None and f.target not in log.vehicle:
            raise ScenarioError(f"fault[{k}].target: the log {Path(log.provenance.path).name} has no "
                                f"{f.target!r} signal", scenario.path or "<scenario>")


def scenario_metadata(scenario: Scenario, *, seed: int, source_sha256: str, params_source: str) -> dict[str, str]:
    """The ``bgfdi.scenario`` MCAP metadata record: the scenario and how it was injected."""
    return {
        "name": scenario.name,
        "scenario": json.dumps(scenario.to_doc(), sort_keys=True, separators=(",", ":")),
        "seed": str(int(seed)),
        "source_sha256": source_sha256,
        "params": params_source,
        "bgfdi_version": __version__,
    }


def check_paths(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
    """Raise :class:`LogError` when the faulty log ``dst`` or its ground truth would overwrite the
    input log ``src`` or the input's ground truth (``base.csv`` → ``base.csv.gz`` share
    ``base.truth.json``): refused rather than written elsewhere, so a truth always sits beside its log."""
    from bgfdi_cli.truth import truth_path

    if same_file(truth_path(dst), truth_path(src)) and not same_file(dst, src):
        raise LogError(f"the output's ground truth {truth_path(dst)} would overwrite the input's ({Path(src).name} "
                       "and the output share the stem); choose another output name", dst)
    refuse_overwrite([dst, truth_path(dst)], [src, truth_path(src)], LogError)


def inject_file(src: str | os.PathLike[str], dst: str | os.PathLike[str], scenario: Scenario,
                params: ParameterSet | None = None, cfg: VehicleConfig | None = None, *,
                seed: int = 0, params_source: str | None = None) -> InjectionResult:
    """Inject ``scenario`` into the log ``src``; write the faulty log ``dst`` and its ground truth.

    The output keeps the input's format: CSV → CSV with the same header and columns (only changed
    cells re-formatted), MCAP → MCAP with the same topics, schemas and message times (changed
    messages re-encoded) and a ``bgfdi.scenario`` metadata record. The ground truth is written
    beside ``dst`` (``<stem>.truth.json``). Both files are written atomically; a fault that changes
    nothing gives a log with identical values.

    Raises
    ------
    LogError — unreadable input, output format not the input's, the output or its ground truth
    would overwrite the input or the input's ground truth
    ScenarioError — a fault the log cannot take (no such signal; a parameter driven ≤ 0)
    """
    from bgfdi_cli.logs import detect_format, read_log
    from bgfdi_cli.truth import write_truth

    cfg = cfg if cfg is not None else load_config()
    params = params if params is not None else ParameterSet.from_config(cfg)
    src_s, dst_p = str(src), Path(dst)
    src_fmt, dst_fmt = detect_format(src_s), detect_format(dst_p)
    if src_fmt not in ("mcap", "csv", "csv.gz", "csv.zst"):  # the rewriters keep CSV and MCAP only
        raise LogError(f"inject rewrites CSV and MCAP logs, not {src_fmt} (diagnose reads it)", src_s)
    section = "mcap" if src_fmt == "mcap" else "csv"
    tspec = cfg.signals.time.get(section)
    if cfg.signals.scaling.get(section) or (tspec is not None and tspec.unit != "s"):
        raise LogError("inject rewrites the logged values as they are and cannot apply the signal map's "
                       f"units or scaling ([signals.{section}]: "
                       f"{', '.join(sorted(cfg.signals.scaling.get(section, {})) or ['time'])})", src_s)
    if (src_fmt == "mcap") != (dst_fmt == "mcap"):
        raise LogError(f"the output must have the input's format ({'MCAP' if src_fmt == 'mcap' else 'CSV'}: "
                       f"{'.mcap' if src_fmt == 'mcap' else '.csv, .csv.gz or .csv.zst'})", dst_p)
    check_paths(src_s, dst_p)
    log = read_log(src_s, cfg)
    _check_targets(scenario, log)
    effect = plant_effect(log, params, scenario)
    counts = {"motor_angle": cfg.sensors.motor_counts_per_rev, "wheel_angle": cfg.sensors.wheel_counts_per_rev}

    def transform(name: str, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        return inject_stream(name, t, y, effect, scenario, seed=seed, encoder_counts=counts)

    psrc = params_source or str(params.meta.get("source", "reference vehicle"))
    with atomic_path(dst_p) as tmp:
        if src_fmt == "mcap":
            from bgfdi_cli.logs import rewrite_mcap

            md = {"bgfdi.scenario": scenario_metadata(scenario, seed=seed, source_sha256=log.provenance.sha256,
                                                      params_source=psrc)}
            changed = rewrite_mcap(src_s, str(tmp), cfg.signals.mcap, log.provenance.start_ns, transform,
                                   md, library=f"bgfdi {__version__} (inject)", time_field=cfg.signals.mcap_time)
        else:
            from bgfdi_cli.logs import rewrite_csv

            changed = rewrite_csv(src_s, str(tmp), src_fmt, dst_fmt, cfg.signals.csv, transform)
    doc = ground_truth(scenario, log.time)
    doc["source"] = "injected"
    if scenario.road:  # the surfaces and grades both replays drove on, and when
        from bgfdi_cli.simulation import road_truth

        doc["road"] = road_truth(scenario, log.time, effect.healthy)
    doc["injection"] = {"source_log": Path(src_s).name, "source_sha256": log.provenance.sha256,
                        "seed": int(seed), "params": psrc, "replay": "lift" if effect.lift else "road",
                        "tool": f"bgfdi {__version__}"}
    truth = write_truth(dst_p, doc)
    return InjectionResult(output=dst_p, truth=truth, changed=changed, log=log, effect=effect,
                           scenario=scenario, truth_doc=doc)


@dataclass(frozen=True)
class Trajectories:
    """The healthy and faulty vehicle paths of an injection, for a plot (paper Figs. 10, 12, 14).

    healthy, faulty : SimResult — the replays (``x``, ``y``, ``heading`` … shape (n,) [m, rad])
    title : str — the scenario's name and what the plot shows
    onset : (x, y) [m] of the vehicle when the first parameter fault begins, or None
    logged : the logged pose (x, y) [m] of the input, when it has one, else None
    """

    healthy: Any
    faulty: Any
    title: str
    onset: tuple[float, float] | None
    logged: tuple[np.ndarray, np.ndarray] | None


def trajectories(result: InjectionResult, params: ParameterSet) -> Trajectories:
    """The healthy and faulty vehicle paths of an injection (replayed when the injection itself did
    not need the plant: a sensor fault); a lift run has none (LogError)."""
    eff = result.effect
    if eff.lift:
        raise LogError("no trajectory: the log is a lift run (no vehicle motion)", result.log.provenance.path)
    if eff.healthy is None:
        eff = plant_effect(result.log, params, result.scenario, always_replay=True)
    onset = None
    starts = [f.start for f in result.scenario.parameter_faults]
    if starts:
        k = int(np.searchsorted(eff.time, min(starts)))
        if k < eff.time.shape[0]:
            onset = (float(eff.faulty.x[k]), float(eff.faulty.y[k]))
    logged = None
    if "x" in result.log.vehicle and "y" in result.log.vehicle:
        logged = (result.log.vehicle["x"], result.log.vehicle["y"])
    return Trajectories(eff.healthy, eff.faulty, f"{result.scenario.name}: trajectory what-if", onset, logged)

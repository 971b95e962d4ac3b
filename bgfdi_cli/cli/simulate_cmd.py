"""``bgfdi simulate``: synthetic logs from the traction model (calibration, road, scenarios)."""

from __future__ import annotations

import json
import logging
from typing import Any

import click

from bgfdi_cli import cancel
from bgfdi_cli.cli import ExitCode
from bgfdi_cli.cli._common import config_option, emit_json, file_record, json_option, params_option
from bgfdi_cli.cli._progress import steps

#: default durations [s] per drive
_DEFAULT_DURATION = {"lift": 60.0, "road": 80.0}


@click.command("simulate", short_help="Simulate the vehicle: a synthetic log and its ground truth.")
@click.option("--drive", type=click.Choice(["lift", "road"]), default="road", show_default=True,
              help="lift: wheels free (Fx = 0), per-wheel calibration excitation; road: speed "
                   "controller following --profile.")
@click.option("--duration", type=float, default=None,
              help="Simulated time [s] (default 60 for lift, 80 for road).")
@click.option("--rate", type=float, default=None,
              help="Sample (and control) rate [Hz] (default: sensors.rate of the configuration).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of the excitation and the sensor noise.")
@click.option("--profile", default="cruise", show_default=True,
              help="Road speed profile: cruise, calibration, urban, field (steered: bends, braking to a "
                   "standstill, reversing), or a CSV file with columns time,speed[,yaw_rate].")
@click.option("--controller", type=click.Choice(["common", "per-wheel"]), default="common",
              show_default=True, help="common: one voltage for all four motors; per-wheel: a PI per wheel.")
@click.option("-s", "--scenario", "scenario_path", type=click.Path(dir_okay=False), default=None,
              help="Fault scenario TOML (configs/scenarios/); parameter faults change the plant, "
                   "sensor faults the measurements.")
@click.option("--fault", "faults", multiple=True, metavar="SPEC",
              help="One-off fault, repeatable (added to --scenario): TARGET[:WHEEL][:PROFILE|KIND]"
                   "[:KEY=VALUE,...], e.g. 'R:rl:ramp:start=50,rate=0.0125,max=0.2'.")
@params_option
@config_option
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False), required=True,
              help="Log to write: .csv, .csv.gz, .csv.zst or .mcap; the ground truth goes beside "
                   "it as <stem>.truth.json.")
@json_option
@click.pass_context
def command(ctx: click.Context, drive: str, duration: float | None, rate: float | None, seed: int,
            profile: str, controller: str, scenario_path: str | None, faults: tuple[str, ...],
            params_path: str | None,
            config_path: str | None, output: str, as_json: bool) -> int:
    """Simulate the four traction chains and the vehicle, and write a log plus its ground truth.

    \b
    Examples:
      bgfdi simulate --drive lift --duration 60 --rate 500 -o lift.csv.gz
      bgfdi simulate --profile calibration --duration 120 -o road.mcap
      bgfdi simulate -s configs/scenarios/resistance-ramp-rl.toml -o r_ramp.csv.gz
      bgfdi simulate --fault Fx:fl:step:start=20,value=300 --duration 40 -o obstacle.mcap
      bgfdi simulate --drive lift --duration 30 -o lift.csv.gz --json
    """
    from bgfdi_cli._guards import refuse_overwrite, restore_on_failure
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import detect_format
    from bgfdi_cli.params import load_params
    from bgfdi_cli.simulation import (
        PROFILES,
        check_finite,
        measure,
        simulate,
        truth_document,
        vehicle_rate,
        write_simulated,
    )
    from bgfdi_cli.truth import truth_path

    detect_format(output)  # fail early on an unknown suffix
    refuse_overwrite([output, truth_path(output)],
                     [None if profile in PROFILES else profile, config_path, scenario_path, params_path])
    cfg = load_config(config_path)
    params = load_params(params_path, cfg)
    from bgfdi_cli.scenario import scenario_from_options

    scenario = scenario_from_options(scenario_path, faults)
    duration = _DEFAULT_DURATION[drive] if duration is None else duration
    rate = cfg.sensors.rate if rate is None else rate
    with steps("simulate", ["simulating the drive", "measuring", "writing the log"]) as step:
        step("simulating the drive")
        sim = simulate(params, drive, duration=duration, rate=rate, seed=seed, scenario=scenario,
                       profile=profile, controller=controller)
        cancel.checkpoint()
        check_finite(sim, scenario)
        step("measuring")
        log = measure(sim, cfg.sensors, seed, scenario=scenario)
        cancel.checkpoint()
        truth = truth_document(params, scenario, sim.time, drive=drive, seed=seed, rate=rate,
                               duration=duration, profile=profile, controller=controller,
                               config_name=cfg.name, sim=sim)
        truth["simulation"]["scenario_file"] = scenario_path
        truth["simulation"]["params_file"] = params_path
        step("writing the log")
        with restore_on_failure([output, truth_path(output)]):  # both or neither
            log_path, truth_file = write_simulated(log, output, truth,
                                                   vehicle_rate=vehicle_rate(cfg.sensors, scenario))
    logging.getLogger("bgfdi").info("simulation: %s", json.dumps(truth["simulation"], sort_keys=True))
    if as_json:
        emit_json(_result_doc(log_path, truth_file, truth, sim.n, params_path, scenario_path))
        return ExitCode.OK
    # the result, on stdout (as identify's): what was written
    faults = ", ".join(f"{f['name']} from {f['onset_s']:g} s" for f in truth["faults"]) or "none"
    click.echo(f"wrote {log_path} ({sim.n} samples, {duration:g} s, drive {drive}; "
               f"faults: {faults}) and {truth_file}")
    return ExitCode.OK


def _result_doc(log_path: Any, truth_file: Any, truth: dict[str, Any], n: int, params_path: str | None,
                scenario_path: str | None) -> dict[str, Any]:
    """``--json``: the files written (with their sha256), the samples and the faults simulated."""
    sim = truth["simulation"]
    return {
        "output": file_record(log_path), "truth": file_record(truth_file), "samples": n,
        "duration_s": sim["duration_s"], "rate_hz": sim["rate_hz"], "drive": sim["drive"],
        "profile": sim["profile"], "controller": sim["controller"], "seed": sim["seed"],
        "config": sim["config"], "params": params_path, "scenario": scenario_path,
        "faults": [{k: f.get(k) for k in ("name", "target", "wheel", "kind", "profile", "onset_s", "end_s",
                                          "in_log")} for f in truth["faults"]],
    }

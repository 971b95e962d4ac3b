"""``bgfdi inject LOG -s scenario.toml [-p params.toml] -o FAULTY_LOG`` — fault what-if (docs/design.md §6).

The faulty log keeps the input's format (CSV → same columns, MCAP → same topics and schemas plus a
``bgfdi.scenario`` metadata record); ``<stem>.truth.json`` beside it says which fault is active
when. ``--fault`` adds one-off faults (``TARGET[:WHEEL][:PROFILE|KIND][:KEY=VALUE,...]``, see
:func:`bgfdi_cli.scenario.parse_fault_option`); ``--diagnose OUT_DIR`` diagnoses the result at once
(exit 1 when it raises an alarm, unless ``--exit-zero``); ``--trajectory-plot FILE`` draws the
vehicle's path healthy and faulty.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Any

import click

from bgfdi_cli import cancel
from bgfdi_cli.cli._common import (
    config_option,
    file_record,
    json_option,
    json_text,
    output_option,
    params_option,
)
from bgfdi_cli.cli._exit import ExitCode
from bgfdi_cli.cli._progress import steps
from bgfdi_cli.errors import BgfdiError

_EPILOG = """\b
Fault specs (--fault) and scenario [[fault]] tables share one set of fields:
  TARGET  L R ke Je fe K Js fs rho (parameter, additive SI change), Fx (load force, N),
          voltage current motor_angle wheel_angle (per-wheel sensors), speed yaw_rate (vehicle)
  WHEEL   fl fr rl rr (not for speed, yaw_rate)
  PROFILE step (value) | ramp (rate [/s], optional max) | intermittent (value, period [s], duty)
  KIND    sensors only: bias (value) | drift (rate, max) | gain (gain) | stuck | noise (sigma) | dropout
  start [s] (required), end [s] (optional)
\b
Examples:
  bgfdi inject run.mcap -s configs/scenarios/resistance-ramp-rl.toml -o run-R.mcap
  bgfdi inject run.csv.gz --fault 'current:fr:bias:start=10,value=3' -o run-bias.csv.gz --diagnose out/
  bgfdi inject run.csv --fault 'rho:rl:step:start=50,value=-0.02' -o punct.csv --trajectory-plot traj.pdf
\b
MCAP: JSON and ROS 2 (CDR) topics are rewritten (a ROS 2 bag: --config with its [signals.mcap] map);
a changed CDR number is re-encoded in place in its own type, every other byte kept; with
[signals.mcap] time the faults apply at the header stamps.
"""

_FAULT_HELP = ("One-off fault, repeatable: TARGET[:WHEEL][:PROFILE|KIND][:KEY=VALUE,...], e.g. "
               "'R:rl:ramp:start=50,rate=0.0125,max=0.2' or 'current:fr:bias:start=10,value=3'.")


@click.command("inject", short_help="Inject a scenario's faults into a healthy log (co-simulation).", epilog=_EPILOG)
@click.argument("log", type=click.Path(dir_okay=False))
@click.option("-s", "--scenario", "scenario_path", type=click.Path(dir_okay=False), default=None,
              help="Scenario TOML ([[fault]] tables; configs/scenarios/*.toml).")
@click.option("--fault", "faults", multiple=True, metavar="SPEC", help=_FAULT_HELP)
@params_option
@config_option
@output_option("out_path", click.Path(dir_okay=False),
               "Faulty log to write, in the input's format (.csv/.csv.gz/.csv.zst or .mcap).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of injected sensor noise.")
@click.option("--diagnose", "diagnose_dir", type=click.Path(file_okay=False), default=None,
              help="Diagnose the faulty log into this folder (as `bgfdi diagnose`).")
@click.option("--no-report", is_flag=True, help="With --diagnose: do not write report.pdf.")
@click.option("--exit-zero", is_flag=True, help="With --diagnose: exit 0 even when an alarm is raised.")
@click.option("--trajectory-plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Draw the vehicle path healthy and faulty (paper Figs. 10, 12, 14): .pdf, .png or .svg.")
@json_option
@click.pass_context
def command(ctx: click.Context, log: str, scenario_path: str | None, faults: tuple[str, ...],
            params_path: str | None, config_path: str | None, out_path: str, seed: int,
            diagnose_dir: str | None, no_report: bool, exit_zero: bool, plot_path: str | None,
            as_json: bool) -> int:
    """Inject the faults of a scenario into LOG: co-simulation with real data.

    The log's voltages drive the model healthy and faulty; the difference is added to the logged
    current, encoder angles, speed, yaw rate and pose (encoders stay on their count grid). Sensor
    faults (bias, drift, gain, stuck, noise, dropout) change the logged signal directly. Writes
    the faulty log and its ground truth (<stem>.truth.json). Exit 0, or 1 when --diagnose raises
    an alarm; 2 on a usage or input error.
    """
    import logging

    if diagnose_dir is None and (no_report or exit_zero):
        opts = " and ".join(o for o, on in (("--no-report", no_report), ("--exit-zero", exit_zero)) if on)
        verb = "apply" if no_report and exit_zero else "applies"
        logging.getLogger("bgfdi").warning(f"{opts} only {verb} with --diagnose: ignored")

    from bgfdi_cli._guards import folder_lock, refuse_overwrite, restore_on_failure
    from bgfdi_cli.config import load_config
    from bgfdi_cli.injection import check_paths, inject_file
    from bgfdi_cli.params import load_params
    from bgfdi_cli.scenario import scenario_from_options
    from bgfdi_cli.truth import truth_path

    if plot_path is not None and Path(plot_path).suffix.lower() not in (".pdf", ".png", ".svg"):
        raise click.BadParameter("must end in .pdf, .png or .svg", param_hint="--trajectory-plot")
    check_paths(log, out_path)
    diag_files: list[Path] = []
    if diagnose_dir is not None:
        from bgfdi_cli.outputs import OUTPUT_FILES

        diag_files = [Path(diagnose_dir) / name for name in OUTPUT_FILES]
    refuse_overwrite([out_path, truth_path(out_path), plot_path, *diag_files],
                     [log, truth_path(log), scenario_path, params_path, config_path])
    scenario = scenario_from_options(scenario_path, faults)
    if scenario is None:
        raise click.UsageError("give a scenario (-s scenario.toml) or at least one --fault")
    if scenario.speed_source is not None:  # a logged drive keeps its own speed sensor
        from bgfdi_cli.errors import ScenarioError

        raise ScenarioError("[speed_source] describes a simulated drive's sensor (bgfdi simulate); "
                            "inject replays a logged one and cannot change it (its latency is the "
                            "parameter file's [speed_source] latency_s)", scenario.path)
    cfg = load_config(config_path)
    params = load_params(params_path, cfg)
    psrc = str(Path(params_path).name) if params_path else f"reference vehicle ({cfg.name})"
    # a later step that cannot write must fail before the faulty log is written
    if plot_path is not None:
        _check_writable(Path(plot_path).parent, "--trajectory-plot", Path(plot_path))
    if diagnose_dir is not None:
        _check_writable(Path(diagnose_dir), "--diagnose")
    with contextlib.ExitStack() as held:
        if diagnose_dir is not None:  # one writer per diagnosis folder, taken before anything is written
            held.enter_context(folder_lock(diagnose_dir))
        with restore_on_failure([Path(out_path), truth_path(out_path),
                                  *([Path(plot_path)] if plot_path is not None else [])]):
            names = ["injecting", *(["drawing the trajectories"] if plot_path is not None else []),
                     *(["diagnosing", "writing the diagnosis"] if diagnose_dir is not None else [])]
            with steps("inject", names) as step:
                step("injecting")
                res = inject_file(log, out_path, scenario, params, cfg, seed=seed, params_source=psrc)
                cancel.checkpoint()
                code, result = _after(res, params, cfg, log, scenario.name, plot_path, diagnose_dir, no_report,
                                      exit_zero, as_json, seed, step)
            click.echo(result)  # once every step has succeeded (a failed run reports no output), after the bar
    if code:
        ctx.exit(code)
    return code


def _check_writable(folder: Path, option: str, target: Path | None = None) -> None:
    """Raise a usage error naming ``option`` when nothing can be written into ``folder`` (or its
    nearest existing ancestor, which is where it would be created). Creates nothing."""
    if target is not None and target.is_dir():
        raise BgfdiError(f"{option}: is a folder, expected a file name", target)
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise BgfdiError(f"{option}: cannot create the folder: {probe} is not a folder", folder)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".bgfdi-probe-", dir=probe)
    except OSError as exc:
        raise BgfdiError(f"{option}: cannot write into {probe}: {exc.strerror or exc}; nothing written",
                         folder) from None
    os.close(fd)
    Path(tmp).unlink(missing_ok=True)


def _step(what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
    """Run one step after the injection; a BgfdiError says which step failed."""
    try:
        return fn(*args, **kwargs)
    except BgfdiError as exc:
        raise type(exc)(f"{what} failed: {exc.message} (the faulty log is not written)", exc.path) from None


def _after(res: Any, params: Any, cfg: Any, log: str, scenario_name: str, plot_path: str | None,
           diagnose_dir: str | None, no_report: bool, exit_zero: bool, as_json: bool = False,
           seed: int = 0, step: Any = None) -> tuple[int, str]:
    """Plot and diagnose an injection that has been written: (exit code, the result's text).
    ``step(name)``: the progress of :func:`bgfdi_cli.cli._progress.steps`."""
    step = step if step is not None else (lambda name: None)
    active = [f["name"] for f in res.truth_doc["faults"] if f["in_log"]]
    if not active or res.changed == 0:
        import logging

        logging.getLogger("bgfdi").warning(
            f"{log}: no fault of {scenario_name} changes the log ({res.changed} values changed; "
            + ("no fault is active inside the log's time span)" if not active else
               "the faults active in the log have no effect on its signals, e.g. a tire fault on a lift run)"))
    done = (f"{log}: {scenario_name} → {res.output} ({res.changed} values changed; "
            f"faults in the log: {', '.join(active) or 'none'}; truth {res.truth})")
    if plot_path is not None:
        from bgfdi_cli.injection import trajectories
        from bgfdi_cli.report import write_trajectory_plot

        def trajectory_plot(res: Any, params: Any, path: str) -> Path:
            tr = trajectories(res, params)
            return write_trajectory_plot(tr.healthy, tr.faulty, path, title=tr.title, onset=tr.onset,
                                         logged=tr.logged)

        step("drawing the trajectories")
        _step("--trajectory-plot", trajectory_plot, res, params, plot_path)
    doc = {"input": log, "scenario": scenario_name, "seed": seed, "output": file_record(res.output),
           "truth": file_record(res.truth), "trajectory_plot": file_record(plot_path), "changed": res.changed,
           "faults_in_log": active, "diagnosis": None,
           "faults": [{k: f.get(k) for k in ("name", "target", "wheel", "kind", "profile", "onset_s", "end_s",
                                             "in_log")} for f in res.truth_doc["faults"]]}
    if diagnose_dir is None:
        return ExitCode.OK, json_text(doc) if as_json else done
    from bgfdi_cli.diagnosis import diagnose
    from bgfdi_cli.logs import read_log
    from bgfdi_cli.outputs import write_outputs

    step("diagnosing")
    d = _step("--diagnose", lambda: diagnose(read_log(res.output, cfg), params, None, cfg,
                                             ground_truth=res.truth_doc))
    cancel.checkpoint()
    if no_report:
        writer = None
    else:
        from bgfdi_cli.report import write_report as writer
    step("writing the diagnosis")
    _step("--diagnose", write_outputs, d, diagnose_dir, report=writer)
    names = list(dict.fromkeys(c for a in d.alarms for c in a.candidates))  # most likely first
    code = ExitCode.ALARM if d.alarms and not exit_zero else ExitCode.OK
    if as_json:
        from bgfdi_cli.outputs import OUTPUT_FILES

        written = [Path(diagnose_dir) / n for n in OUTPUT_FILES if (Path(diagnose_dir) / n).is_file()]
        doc["diagnosis"] = {"out": diagnose_dir, "verdict": d.verdict, "alarms": len(d.alarms),
                            "first_alarm_s": min((a.start_s for a in d.alarms), default=None),
                            "residuals": sorted({f"{a.residual}_{a.wheel}" for a in d.alarms}),
                            "most_likely": list(d.most_likely), "candidates": names,
                            "files": [file_record(f) for f in written]}
        return code, json_text(doc)
    return code, (f"{done}\n{res.output}: {d.verdict}"
                  + (f" — {len(d.alarms)} alarm(s), most likely {' + '.join(d.most_likely) or '-'}, "
                     f"candidates {';'.join(names) or '-'}" if d.alarms else "")
                  + f" → {diagnose_dir}")

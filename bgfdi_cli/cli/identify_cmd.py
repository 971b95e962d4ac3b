"""``bgfdi identify LIFT_LOG... [--road ROAD_LOG...] -o params.toml`` (docs/design.md §5, §7)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import click

from bgfdi_cli import cancel
from bgfdi_cli.cli._common import (
    config_option,
    emit_json,
    in_background,
    stage,
    warn_deprecated,
)
from bgfdi_cli.cli._exit import ExitCode
from bgfdi_cli.cli._progress import steps
from bgfdi_cli.identification import warm_up

log = logging.getLogger("bgfdi")

#: largest --margin: a safety factor, not a scale (1e300 overflowed the bounds to inf)
MAX_MARGIN = 100.0


def _check_loadable(ps: Any, cfg: Any, logs: list[str]) -> None:
    """Refuse to write a parameter file that ``load_params`` would reject (same rules, docs/design.md §5):
    an identification error naming the logs and the parameter, instead of a file that every
    other command then refuses."""
    from bgfdi_cli.errors import IdentificationError, ParamsError
    from bgfdi_cli.params import params_to_doc, parse_params

    try:
        parse_params(params_to_doc(ps), cfg, "<identified>")
    except ParamsError as exc:
        raise IdentificationError(f"the identified parameters are not valid ({exc.message}); "
                                  "nothing written", ", ".join(logs)) from None


@click.command("identify", short_help="Identify each wheel's parameters and bounds from calibration runs.")
@click.argument("lift_logs", nargs=-1, required=True, type=click.Path(dir_okay=False),
                metavar="LIFT_LOG...")
@click.option("--road", "road_logs", multiple=True, type=click.Path(dir_okay=False),
              help="Healthy road calibration drive (repeatable): rolling radius per wheel, speed "
                   "uncertainty and the unstructured bounds of ARR3 with Fx ≠ 0.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Parameter file to write (TOML, atomically).")
@click.option("--json", "as_json", is_flag=True,
              help="Print the result (file, method, worst standard errors, time) as JSON on stdout.")
@click.option("--method", type=click.Choice(["ls", "rls", "gradient"]), default="ls", show_default=True,
              help="Estimator: batch least squares (most accurate), recursive least squares with "
                   "forgetting, or the paper's normalized gradient.")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), default=None,
              help="Also write a PDF: convergence of the estimates, the fits, the observer's estimates.")
@click.option("--filter", "filter_s", type=float, default=None,
              help="Gaussian filter σ of the regressions [s] (default: 0.005 s, ≥ 2.5 samples).")
@click.option("--filter-ms", type=float, default=None, hidden=True,
              callback=warn_deprecated("--filter-ms", "--filter (in seconds)"),
              help="Deprecated: --filter in milliseconds.")
@click.option("--windows", type=int, default=None,
              help="Windows per run for the structured bounds (default: one per 5 s, 2 to 8).")
@click.option("--margin", type=float, default=1.5, show_default=True,
              help="Safety factor on the unstructured bounds w̄, the radius bound and δv (1 to 100).")
@click.option("--persistence", type=float, default=None,
              help="Alarm persistence [s] the unstructured bounds are sized for: excursions shorter "
                   "than this on the calibration data do not widen w̄ (default: diagnose's, 0.2 s; "
                   "0: the plain maximum).")
@config_option
def command(lift_logs: tuple[str, ...], road_logs: tuple[str, ...], output: str, as_json: bool, method: str,
            report_path: str | None, filter_s: float | None, filter_ms: float | None, windows: int | None,
            margin: float, persistence: float | None, config_path: str | None) -> int:
    """Identify each wheel's traction chain from LIFT_LOG calibration runs (vehicle raised, wheels
    free, motors excited) and write the parameter file: nominal L, R, ke, Je, fe, K, Js, fs per
    wheel, relative structured bounds δ̄ (max − mean of the estimates over windows and runs,
    never below the configuration's floors) and unstructured bounds w̄1..w̄3 (super-twisting
    observer per ARR, with a margin). With --road, also the per-wheel rolling radius and the speed
    uncertainty δv. The file's created_utc comes from SOURCE_DATE_EPOCH when set (byte-identical
    output for identical inputs), otherwise from the clock.

    A run that does not excite some wheel (one motor per run) is left out for that wheel, with a
    warning. Exit 0 on success, 2 when a log is unreadable, is not a lift run (speed, a loaded
    wheel) or no run can identify a parameter (the message names the file, wheel, parameter and
    why).

    On success it prints the parameter file written, the method, the worst relative standard
    error and the time taken on stdout (``--json``: the same as a JSON document).

    \b
    Example:
      bgfdi identify sample_logs/lift_calibration.csv.gz --road sample_logs/road_calibration.csv.gz \\
          -o params.toml --report identify.pdf -v
    """
    import math
    import time

    t_start = time.perf_counter()

    if report_path is not None and not report_path.lower().endswith(".pdf"):
        raise click.BadParameter("the report is a PDF: the file name must end in .pdf", param_hint="--report")

    from bgfdi_cli._guards import refuse_overwrite, restore_on_failure
    from bgfdi_cli.errors import BgfdiError
    from bgfdi_cli.params import write_params

    if filter_s is not None and filter_ms is not None:
        raise click.UsageError("give --filter (s) or its old spelling --filter-ms, not both")
    flt_name, flt = ("--filter-ms", filter_ms) if filter_ms is not None else ("--filter", filter_s)
    if flt is not None and not flt > 0:
        raise BgfdiError(f"{flt_name} must be > 0, got {flt}")
    if flt is not None and not math.isfinite(flt):
        raise BgfdiError(f"{flt_name} must be finite, got {flt}")
    sigma_s = filter_s if filter_ms is None else filter_ms * 1e-3
    if not 1.0 <= margin <= MAX_MARGIN:
        raise BgfdiError(f"--margin must be between 1 and {MAX_MARGIN:g}, got {margin}")
    if windows is not None and windows < 2:
        raise BgfdiError(f"--windows must be ≥ 2, got {windows}")
    if persistence is not None and not persistence >= 0:
        raise BgfdiError(f"--persistence must be ≥ 0 s, got {persistence}")
    refuse_overwrite([output, report_path], [*lift_logs, *road_logs, config_path])
    names = [f"reading {Path(p).name}" for p in (*lift_logs, *road_logs)]
    names += ["identifying", *(["writing the report"] if report_path is not None else []), "writing the parameters"]
    with steps("identify", names) as step:
        ps, res, worst, lifts, roads = _identify(step, lift_logs, road_logs, config_path, method, sigma_s,
                                                 windows, margin, persistence)
        with stage("writing outputs"), restore_on_failure([report_path, output]):  # both or neither
            if report_path is not None:
                step("writing the report")
                from bgfdi_cli.report import write_identify_report
                from bgfdi_cli.truth import read_ground_truth, truth_path

                # the ground truth beside the first lift log (written by simulate): its true parameters compared
                write_identify_report(res, report_path, truth=read_ground_truth(lift_logs[0]),
                                      truth_source=truth_path(lift_logs[0]).name)
            step("writing the parameters")
            write_params(ps, output)
    elapsed = time.perf_counter() - t_start
    log.info("%d lift run(s), %d road drive(s)", len(lifts), len(roads))
    if as_json:
        emit_json({"output": output, "report": report_path, "method": method,
                   "lift_runs": list(lift_logs), "road_drives": list(road_logs),
                   "worst_rel_se": None if worst["value"] is None else
                   {"value": worst["value"], "wheel": worst["wheel"], "parameter": worst["parameter"]},
                   "seconds": round(elapsed, 2)})
    else:
        worst_txt = ("no standard error" if worst["value"] is None else
                     f"worst relative standard error {100 * worst['value']:.2g} % "
                     f"({worst['parameter']}, wheel {worst['wheel']})")
        click.echo(f"wrote {output} (method {method}, {worst_txt}, {elapsed:.1f} s)"
                   + (f" and {report_path}" if report_path else ""))
    return ExitCode.OK


def _identify(step: Any, lift_logs: tuple[str, ...], road_logs: tuple[str, ...], config_path: str | None,
              method: str, sigma_s: float | None, windows: int | None, margin: float,
              persistence: float | None) -> tuple[Any, Any, dict[str, Any], list[Any], list[Any]]:
    """Read the logs and identify: (parameter set, result, worst standard error, lifts, roads)."""
    from bgfdi_cli.config import load_config
    from bgfdi_cli.identification import IdentifySettings, created_utc, identify, open_lift_run
    from bgfdi_cli.logs import read_log

    with stage("reading logs"), \
            in_background(warm_up, method, bool(road_logs)) as kernels_ready:  # numba's start-up while the logs are read
        cfg = load_config(config_path)
        lifts, roads = [], []
        for paths, into in ((lift_logs, lifts), (road_logs, roads)):
            for p in paths:
                step(f"reading {Path(p).name}")
                # a long lift run is read in blocks (open_lift_run), road drives whole
                into.append(open_lift_run(p, cfg, method) if into is lifts else read_log(p, cfg))
        kernels_ready()
    for lg in lifts + roads:
        log.debug("%s: %d samples, %s", lg.provenance.path, len(lg.time), lg.provenance.format)
    cancel.checkpoint()
    for lg in lifts + roads:
        for w in lg.provenance.warnings:
            log.warning("%s: %s", lg.provenance.path, w)
    settings = IdentifySettings(method=method, sigma_s=sigma_s,
                                windows=windows, margin=margin, persistence_s=persistence)
    step("identifying")
    with stage("identification"):
        res = identify(lifts, cfg, settings, roads)
    worst = _worst_rel_se(res)
    for wheel, name, value in worst["per_wheel"]:
        log.debug("wheel %s: worst relative standard error %.3g %% (%s)", wheel, 100 * value, name)
    for note in res.notes:
        log.warning("%s", note)
    ps = res.to_parameter_set(cfg, created_utc())
    _check_loadable(ps, cfg, [*lift_logs, *road_logs])
    cancel.checkpoint()
    return ps, res, worst, lifts, roads


def _worst_rel_se(res: Any) -> dict[str, Any]:
    """The largest finite relative standard error over wheels and parameters, and where it is."""
    import dataclasses
    import math

    best: dict[str, Any] = {"value": None, "wheel": None, "parameter": None, "per_wheel": []}
    for wheel, wr in sorted(res.wheels.items()):
        items = [(f.name, float(getattr(wr.rel_se, f.name))) for f in dataclasses.fields(wr.rel_se)]
        items = [(n, v) for n, v in items if math.isfinite(v)]
        if not items:
            continue
        name, value = max(items, key=lambda nv: nv[1])
        best["per_wheel"].append((wheel, name, value))
        if best["value"] is None or value > best["value"]:
            best.update(value=value, wheel=wheel, parameter=name)
    return best


"""``bgfdi diagnose LOG... [-p params.toml] -o OUT_DIR`` — residuals, alarms, isolation, report.

One log: outputs directly in OUT_DIR. Several logs: one sub-folder per log, named by the log's
stem (``run.csv.gz`` → ``run``; a repeated stem gets ``-2``, ``-3`` … in command-line order).
Every log is processed even when another fails; each failure is reported on its own stderr line.
The logs run here, on ``-j`` local processes or as tasks of a Dask cluster (``--dask``), through
the same per-log runner :func:`run_one` (:mod:`bgfdi_cli.fleet` orchestrates).

Exit code: 3 if any log hit an internal error or was lost with its workers, else 2 if any log could not be read or diagnosed
(input error), else 1 if any alarm was raised (0 with ``--exit-zero``), else 0.
"""

from __future__ import annotations

import contextlib
import json
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click

from bgfdi_cli import cancel, fleet
from bgfdi_cli._guards import folder_lock
from bgfdi_cli.cli import REPORT_URL, ExitCode, Settings
from bgfdi_cli.cli._common import config_option, in_background, output_option, params_option, stage
from bgfdi_cli.cli._progress import progress


@fleet.warm_once
def warm_up_residuals() -> None:
    """The residual engine's compiled kernels, loaded on a thread while the log is read (numba's
    start-up, ~0.6 s of CPU, overlaps pyarrow's GIL-free CSV reader); once per process."""
    from bgfdi_cli.residuals import warm_up

    warm_up()


@fleet.warm_once
def warm_up_report() -> None:
    """The report's imports (matplotlib's PDF backend, the pages), on a thread while the engine
    runs; once per process."""
    from bgfdi_cli.report import warm_up

    warm_up()


#: the names benchmarks/timeline_diagnose.py calls
_warm_up_engine, _warm_up_report = warm_up_residuals, warm_up_report


def _out_dirs(logs: tuple[str, ...], out_dir: str) -> list[Path]:
    from bgfdi_cli.truth import log_stem

    if len(logs) == 1:
        return [Path(out_dir)]
    taken: set[str] = set()
    dirs = []
    for p in logs:
        stem = log_stem(p)
        name, k = stem, 1
        while name in taken:  # a repeated stem gets -2, -3 …, never a name another log has
            k += 1
            name = f"{stem}-{k}"
        taken.add(name)
        dirs.append(Path(out_dir) / name)
    return dirs


def _overwrites_input(log_path: str, out: str) -> str | None:
    """The output file of ``out`` that is the log itself (a log named ``alarms.csv`` diagnosed
    into its own folder), else None."""
    from bgfdi_cli.outputs import OUTPUT_FILES

    src = Path(log_path)
    for name in OUTPUT_FILES:
        dst = Path(out) / name
        try:
            if dst.exists() and src.exists() and dst.samefile(src):
                return str(dst)
        except OSError:
            continue
    return None


def run_one(log_path: str, out: str, params_path: str | None, config_path: str | None,
            settings: Any, report: bool, fresh: bool, html: bool = False) -> dict[str, Any]:
    """Read, diagnose and write one log into ``out`` (``fresh``: the folder did not exist before
    the command). Errors are returned in the result; only an interrupt is raised (a log queued
    after one is skipped at once)."""
    cancel.checkpoint()
    res: dict[str, Any] = {"log": log_path, "out": out, "verdict": None, "error": None, "internal": False}
    clash = _overwrites_input(log_path, out)
    if clash is not None:
        res["error"] = f"{log_path}: the output {clash} would overwrite this log; choose another -o folder"
        return res
    try:
        return _run_one(res, log_path, out, params_path, config_path, settings, report, html)
    finally:
        if fresh:  # a folder this run made and left empty (a failure, an interrupt)
            with contextlib.suppress(OSError):
                Path(out).rmdir()
            if not any(Path(out).glob("[!.]*")):
                res["out"] = None  # nothing was written (--json says so)


def _run_one(res: dict[str, Any], log_path: str, out: str, params_path: str | None, config_path: str | None,
             settings: Any, report: bool, html: bool = False) -> dict[str, Any]:
    """run_one's body: fills ``res`` (the error, or the verdict and alarms) and returns it."""
    from bgfdi_cli.config import load_config
    from bgfdi_cli.errors import BgfdiError, find_in_chain
    from bgfdi_cli.logs import open_log
    from bgfdi_cli.params import load_params
    from bgfdi_cli.truth import read_truth

    try:
        with in_background(warm_up_residuals) as engine_ready:
            cfg = load_config(config_path)
            params = load_params(params_path, cfg)
            log = open_log(log_path, cfg)  # in blocks when long (bounded memory)
            res["warnings"] = [f"{log_path}: {w}" for w in log.provenance.warnings]
            if params.origin.get("source") == "reference":
                res["warnings"].insert(0, f"{log_path}: no parameter file (-p): diagnosed with the nominal "
                                          f"values of configuration {cfg.name}, with which a vehicle that "
                                          "differs can read healthy; identify it first (bgfdi identify) "
                                          "and pass -p")
            engine_ready()
        cancel.checkpoint()
        from bgfdi_cli.diagnosis import diagnose
        from bgfdi_cli.outputs import write_outputs

        # the report's imports while the engine's compiled passes run (GIL-free)
        with in_background(warm_up_report if report else _nothing) as report_ready:
            d = diagnose(log, params, settings, cfg, ground_truth=read_truth(log_path))
            report_ready()
        over = sorted({m[0] for m in d.mask_intervals if m[3].startswith("non-finite")})
        if over:
            res["warnings"].append(f"{log_path}: {', '.join(over)} not judged where a signal overflows "
                                   "(non-finite residual or threshold; masked, see summary.json)")
        cancel.checkpoint()
        write_outputs(d, out, report=_report_writer() if report else None, html=_html_writer() if html else None)
    except BgfdiError as exc:
        res["error"] = str(exc)
        return res
    except OSError as exc:  # the file system refused (not a directory, permissions, disk full)
        res["error"] = f"{exc.filename or out}: cannot write the outputs: {exc.strerror or exc}"
        return res
    except Exception as exc:  # a bug: keep going with the other logs, report it
        cause = find_in_chain(exc, lambda e: isinstance(e, KeyboardInterrupt))
        if cause is not None:  # an interrupt a library caught and raised its own error for
            raise cause from None
        res["error"] = f"{type(exc).__name__}: {exc}"
        res["internal"] = True
        res["traceback"] = traceback.format_exc()
        return res
    res.update({
        "verdict": d.verdict,
        "alarms": len(d.alarms),
        "first_alarm_s": min((a.start_s for a in d.alarms), default=None),
        "residuals": sorted({f"{a.residual}_{a.wheel}" for a in d.alarms}),
        "most_likely": list(d.most_likely),
        "candidates": list(dict.fromkeys(c for a in d.alarms for c in a.candidates)),  # most likely first
        "unavailable": [u.residual for u in d.unavailable],
    })
    return res


def _warm_all() -> None:
    """The engine's kernels (on a thread) and the report's imports, before a pool is forked."""
    with in_background(warm_up_residuals) as engine_ready:
        warm_up_report()
        engine_ready()


def _nothing() -> None:
    """No warm-up (``--no-report``)."""


def _report_writer() -> Any:
    """The report writer the output folder calls (imported when it is needed, so that a run with
    ``--no-report`` never loads matplotlib)."""
    from bgfdi_cli.report import write_report

    return write_report


def _html_writer() -> Any:
    """The HTML report writer (``--html``; plotly is imported only then)."""
    from bgfdi_cli.report.html import write_html_report

    return write_html_report


def _track(items: Sequence[Any], length: int) -> Any:
    return progress(items, "diagnose", length=length)


def _run_logs(args: list[tuple[Any, ...]], jobs: int, address: str | None, out_dir: str) -> list[dict[str, Any]]:
    """:func:`run_one` for each argument tuple, results in command-line order: here (``-j 1``), on
    ``jobs`` local processes, or as tasks of the Dask scheduler at ``address``.

    The Dask workers get absolute paths (a relative one is taken from this process's folder, which
    they must see at the same path); the lines, the JSON and the messages name the files as given.
    A log whose workers all died is an internal error of its own (``lost``). Once every job has
    ended, the staging folders of workers killed mid-log are removed, and so is an output folder
    this run created and left empty."""
    if address is None and (jobs <= 1 or len(args) <= 1):
        return [run_one(*a) for a in _track(args, len(args))]
    absolute = args if address is None else [_absolute(a) for a in args]
    if address is None:
        done = fleet.run_local(run_one, args, jobs, _track, warm=_warm_all if args[0][5] else warm_up_residuals)
    else:
        done = fleet.run_dask(run_one, absolute, address, _track)
    results = []
    for a, b, res in zip(args, absolute, done, strict=True):
        if isinstance(res, fleet.Lost):
            res = {"log": b[0], "out": None, "verdict": None, "error": f"{b[0]}: {res.reason}",
                   "internal": True, "lost": True}
        res = _as_given(res, a, b)
        if not fleet.sweep(b[1], fresh=a[6], held=Path(a[1]) == Path(out_dir)):
            res["out"] = None
        results.append(res)
    return results


def _absolute(a: tuple[Any, ...]) -> tuple[Any, ...]:
    """``run_one``'s arguments with the log, output, parameter and configuration paths absolute
    (an absolute path is kept as written)."""
    def full(p: str | None) -> str | None:
        return p if p is None or Path(p).is_absolute() else str(Path.cwd() / p)

    return (full(a[0]), full(a[1]), full(a[2]), full(a[3]), *a[4:])


def _as_given(res: dict[str, Any], given: tuple[Any, ...], absolute: tuple[Any, ...]) -> dict[str, Any]:
    """A worker's result naming the files as the command line gave them."""
    pairs = sorted({(b, a) for a, b in zip(given[:4], absolute[:4], strict=True) if a is not None and a != b},
                   key=lambda ba: -len(ba[0]))

    def back(text: str) -> str:
        for b, a in pairs:
            text = text.replace(b, a)
        return text

    res = dict(res, log=given[0], out=None if res.get("out") is None else given[1])
    if res.get("error") is not None:
        res["error"] = back(res["error"])
    if "warnings" in res:
        res["warnings"] = [back(w) for w in res["warnings"]]
    return res


def _dask_address(ctx: click.Context, address: str | None) -> str | None:
    """The scheduler to use, or None (local): an explicit ``-j`` beats ``BGFDI_DASK``, and
    ``--dask`` with ``-j`` is a usage error."""
    from click.core import ParameterSource

    if not address:
        return None
    if ctx.get_parameter_source("jobs") is not ParameterSource.COMMANDLINE:
        return address
    if ctx.get_parameter_source("dask_address") is ParameterSource.ENVIRONMENT:
        return None
    raise click.UsageError("--dask and -j/--jobs exclude each other (the cluster's workers are the jobs)", ctx)


def _line(res: dict[str, Any]) -> str:
    if res["verdict"] == "healthy":
        return f"{res['log']}: healthy → {res['out']}"
    cands = ";".join(res["candidates"]) or "-"
    likely = " + ".join(res["most_likely"]) or "-"
    return (f"{res['log']}: fault — first alarm at {res['first_alarm_s']:.3f} s, "
            f"{' '.join(res['residuals'])} (most likely {likely}; candidates {cands}) → {res['out']}")


@click.command("diagnose", short_help="Diagnose logs: residual envelopes, alarms, fault candidates.")
@click.argument("logs", nargs=-1, required=True, type=click.Path())
@params_option
@config_option
@output_option("out_dir", click.Path(file_okay=False),
               "Output folder (one sub-folder per log when several are given).")
@click.option("--persistence", type=click.FloatRange(min=0.0), default=0.2, show_default=True,
              help="Seconds outside the envelope before an alarm is raised.")
@click.option("--hold", type=click.FloatRange(min=0.0), default=1.0, show_default=True,
              help="Seconds back inside before an alarm clears.")
@click.option("--differentiator", type=click.Choice(["gaussian", "savgol", "super-twisting"]),
              default="gaussian", show_default=True,
              help="Derivative filter shared by every term of a residual.")
@click.option("--filter", "filter_s", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Differentiator time scale σ in seconds (default: from the sample rate and "
                   "encoder resolution, 5 ms at 1 kHz).")
@click.option("--no-report", is_flag=True, help="Do not write report.pdf.")
@click.option("--html", "html", is_flag=True,
              help="Also write report.html: a zoomable, self-contained HTML report (works offline).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Logs diagnosed in parallel (processes); on Ctrl-C the queued logs are skipped.")
@click.option("--dask", "dask_address", envvar="BGFDI_DASK", default=None, metavar="ADDRESS",
              help="Diagnose on a Dask cluster: one task per log, sent to the scheduler at ADDRESS "
                   "(tcp://host:8786, or its scheduler file); default $BGFDI_DASK. The workers "
                   "read the logs and write the outputs themselves: they must see these paths.")
@click.option("--exit-zero", is_flag=True, help="Exit 0 even when an alarm is raised.")
@click.option("--json", "as_json", is_flag=True, help="Print the per-log results as JSON on stdout.")
@click.pass_context
def command(ctx: click.Context, logs: tuple[str, ...], params_path: str | None, config_path: str | None,
            out_dir: str, persistence: float, hold: float, differentiator: str, filter_s: float | None,
            no_report: bool, jobs: int, dask_address: str | None, exit_zero: bool, as_json: bool,
            html: bool = False) -> int:
    """Diagnose LOG... : residuals r1–r3 per wheel inside adaptive thresholds, alarms, candidates.

    Writes alarms.csv, alarms.parquet, residuals.parquet, summary.json and report.pdf per log.
    One command at a time writes into OUT_DIR: a second one is refused while the first runs.
    Exit 0 no alarm, 1 alarm raised, 2 input error, 3 internal error, 130/143 interrupted.

    \b
    Example:
      bgfdi diagnose sample_logs/puncture_rl.mcap -p params.toml -o out/puncture
      bgfdi diagnose sample_logs/*.mcap -p params.toml -o out/fleet -j 2 --json
    """
    from bgfdi_cli.config import load_config
    from bgfdi_cli.diagnosis import DiagnoseSettings
    from bgfdi_cli.params import load_params

    cfg = load_config(config_path)  # validate once: a bad config or parameter file is exit 2 at once
    from bgfdi_cli.logs import expand_inputs

    logs = expand_inputs(logs)  # folders and glob patterns: their logs, sorted
    load_params(params_path, cfg)
    settings = DiagnoseSettings(persistence_s=persistence, hold_s=hold, differentiator=differentiator,
                                filter_s=filter_s)
    outs = _out_dirs(logs, out_dir)
    args = [(lp, str(o), params_path, config_path, settings, not no_report, not o.exists(), html)
            for lp, o in zip(logs, outs, strict=True)]
    address = _dask_address(ctx, dask_address)
    with folder_lock(out_dir), stage(f"diagnosing {len(logs)} log(s)"):  # one writer per output folder
        results = _run_logs(args, jobs, address, out_dir)
        if len(logs) > 1:  # the fleet summary: one row per log (outputs/_fleet.py)
            from bgfdi_cli.outputs import write_fleet

            write_fleet(out_dir, results)
    settings_obj = ctx.find_object(Settings) or Settings()
    for res in results:
        for warning in res.get("warnings", ()):
            if settings_obj.verbosity >= 0:
                click.echo(f"bgfdi: warning: {warning}", err=True)
        if res["error"] is not None:
            if res["internal"] and not res.get("lost"):
                if settings_obj.debug and res.get("traceback"):
                    click.echo(res["traceback"], err=True, nl=False)
                click.echo(f"bgfdi: internal error: {res['log']}: {res['error']} — this is a bug; please "
                           f"report it to {REPORT_URL} with the command line", err=True)
            else:
                click.echo(f"bgfdi: error: {res['error']}", err=True)
        elif not as_json:
            click.echo(_line(res))
    if as_json:
        click.echo(json.dumps([{k: v for k, v in r.items() if k not in ("traceback", "lost")} for r in results],
                              indent=2, sort_keys=True))
    if any(r["internal"] for r in results):
        code = ExitCode.INTERNAL
    elif any(r["error"] is not None for r in results):
        code = ExitCode.INPUT
    elif any(r["verdict"] == "fault" for r in results) and not exit_zero:
        code = ExitCode.ALARM
    else:
        code = ExitCode.OK
    if code:
        ctx.exit(code)
    return ExitCode.OK

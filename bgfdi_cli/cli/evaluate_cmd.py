"""``bgfdi evaluate HEALTHY_LOG... [-p params.toml] -o OUT_DIR`` — detection and isolation campaigns.

Each fault of the catalogue (default: every column of the fault signature matrix; ``--catalogue``
a TOML) is injected in memory at each onset into each healthy log, diagnosed and scored; the
healthy logs themselves are the false-alarm cases. ``--truth LOG...`` scores logs that carry a
ground truth instead. Writes cases.csv, cases.parquet, metrics.json, junit.xml and report.pdf,
all or none. Exit 0 when every ``--require`` gate holds, 1 when one fails (named on stderr), 2 on
bad input.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from bgfdi_cli import __version__
from bgfdi_cli._guards import folder_lock, refuse_overwrite
from bgfdi_cli.cli import ExitCode, Settings
from bgfdi_cli.cli._common import (
    config_option,
    emit_json,
    file_record,
    json_option,
    output_option,
    params_option,
)
from bgfdi_cli.cli._progress import Progress


def _report_writer(rows: list[dict[str, Any]], doc: dict[str, Any]) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        from bgfdi_cli.report import write_evaluate_report

        write_evaluate_report(path, rows, doc)

    return write


def _html_writer(rows: list[dict[str, Any]], doc: dict[str, Any]) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        from bgfdi_cli.report.html import write_campaign_html

        write_campaign_html(path, rows, doc)

    return write


@click.command("evaluate", short_help="Score the diagnosis on healthy logs with injected faults.")
@click.argument("logs", nargs=-1, required=True, type=click.Path(dir_okay=False), metavar="HEALTHY_LOG...")
@params_option
@config_option
@output_option("out_dir", click.Path(file_okay=False), "Output folder.")
@click.option("--catalogue", "catalogue_path", type=click.Path(dir_okay=False), default=None,
              help="Fault catalogue TOML (scenario faults with magnitudes and onsets lists; default: every "
                   "FSM column at the documented magnitudes).")
@click.option("--truth", is_flag=True, help="Score LOGs against their <stem>.truth.json, injecting nothing.")
@click.option("--sweep", is_flag=True, help="Per fault class, the smallest magnitude detected in every case "
                                            "(bisection).")
@click.option("--sweep-steps", type=click.IntRange(min=1, max=20), default=6, show_default=True,
              help="Bisection steps of --sweep (resolution: largest magnitude / 2^steps).")
@click.option("--require", "gates", multiple=True, metavar="EXPR",
              help="CI gate over metrics.json names, e.g. 'tdr>=0.95', 'false_alarms==0', "
                   "'R_rl.delay_p90_s<=5' (repeatable); exit 1 when one fails.")
@click.option("--persistence", type=click.FloatRange(min=0.0), default=0.2, show_default=True,
              help="Seconds outside the envelope before an alarm is raised.")
@click.option("--hold", type=click.FloatRange(min=0.0), default=1.0, show_default=True,
              help="Seconds back inside before an alarm clears.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes for the cases.")
@click.option("--dask", "dask_address", envvar="BGFDI_DASK", default=None, metavar="ADDRESS",
              help="Run the cases on a Dask cluster: one task per fault class and log, sent to the "
                   "scheduler at ADDRESS (tcp://host:8786, or its scheduler file); default $BGFDI_DASK. "
                   "The workers read the logs themselves: they must see these paths.")
@click.option("--no-report", is_flag=True, help="Do not write report.pdf.")
@click.option("--html", "html", is_flag=True,
              help="Also write report.html: the campaign in one self-contained page (works offline): "
                   "detection against magnitude, delays per class, the confusion table, the worst cases.")
@json_option
@click.pass_context
def command(ctx: click.Context, logs: tuple[str, ...], params_path: str | None, config_path: str | None,
            out_dir: str, catalogue_path: str | None, truth: bool, sweep: bool, sweep_steps: int,
            gates: tuple[str, ...], persistence: float, hold: float, jobs: int, dask_address: str | None,
            no_report: bool, as_json: bool, html: bool = False) -> int:
    """Evaluate the diagnosis on HEALTHY_LOG... : inject each catalogue fault at several onsets,
    diagnose, score; metrics, JUnit XML, report and CI gates.

    Writes cases.csv, cases.parquet, metrics.json, junit.xml and report.pdf (and with --html
    report.html) into OUT_DIR.
    Exit 0 every gate holds, 1 a gate failed, 2 input error, 3 internal error (also: cases lost
    with their Dask workers).

    \b
    Example:
      bgfdi evaluate sample_logs/normal.mcap -p params.toml -o out/eval
      bgfdi evaluate --truth sample_logs/puncture_rl.mcap -o out/eval-truth --require 'tdr>=1' --json
    """
    from bgfdi_cli.cli.diagnose_cmd import _dask_address
    from bgfdi_cli.config import load_config
    from bgfdi_cli.diagnosis import DiagnoseSettings
    from bgfdi_cli.evaluation import (
        METRIC_NAMES,
        CasesLost,
        RunSpec,
        campaign_cases,
        campaign_metrics,
        check_gates,
        default_catalogue,
        load_catalogue,
        make_runner,
        parse_gate,
        run_cases,
        run_truth,
    )
    from bgfdi_cli.evaluation import sweep as run_sweep
    from bgfdi_cli.outputs import CAMPAIGN_FILES, case_rows, write_campaign
    from bgfdi_cli.params import load_params
    from bgfdi_cli.truth import truth_path

    if truth and (catalogue_path is not None or sweep):
        raise click.UsageError("--truth scores the logs as they are: --catalogue and --sweep do not apply")
    address = _dask_address(ctx, dask_address)
    parsed = tuple(parse_gate(g, METRIC_NAMES) for g in gates)
    cfg = load_config(config_path)
    params = load_params(params_path, cfg)
    inputs = [*logs, *(truth_path(p) for p in logs), params_path, config_path, catalogue_path]
    refuse_overwrite([Path(out_dir) / f for f in CAMPAIGN_FILES], inputs)
    settings = DiagnoseSettings(persistence_s=persistence, hold_s=hold)
    catalogue = None if truth else (load_catalogue(catalogue_path) if catalogue_path is not None
                                    else default_catalogue(params))
    obj = ctx.find_object(Settings) or Settings()
    progress = Progress("evaluate", "cases", settings=obj)
    sweeps: list[Any] = []
    with folder_lock(out_dir):
        try:
            if truth:
                spec = RunSpec(tuple(logs), params_path, config_path, settings, None)
                results, hashes = run_truth(logs, params, cfg, settings, progress, jobs, spec, dask=address)
            else:
                assert catalogue is not None
                spec = RunSpec(tuple(logs), params_path, config_path, settings, catalogue)
                runner = make_runner(spec)
                cases = campaign_cases(runner, catalogue)
                results = run_cases(runner, spec, cases, jobs, progress, dask=address)
                if sweep:
                    progress.restart("sweep")
                    sweeps = run_sweep(runner, spec, catalogue, sweep_steps, jobs, progress, dask=address)
                hashes = runner.hashes
        except CasesLost as exc:  # nothing written: the campaign is all or none
            progress.close()
            click.echo(f"bgfdi: error: {exc}; nothing written", err=True)
            ctx.exit(ExitCode.INTERNAL)
        finally:
            progress.close()
        order = [] if catalogue is None else [c.name for c in catalogue.classes]
        metrics = campaign_metrics(results, order)
        gate_results = check_gates(parsed, metrics)
        doc = {
            "metrics": metrics,
            "gates": [g.to_json() for g in gate_results],
            "settings": {"mode": "truth" if truth else "inject", "persistence_s": persistence, "hold_s": hold,
                         "params": params_path or "reference vehicle", "config": cfg.name,
                         "sweep_steps": sweep_steps if sweep else None},
            "catalogue": None if catalogue is None else catalogue.to_json(),
            "sweep": {s.fault_class: s.to_json() for s in sweeps} if sweep else None,
            "provenance": {"tool": {"name": "bgfdi", "version": __version__}, "params": dict(params.meta),
                           "logs": [{"path": p, "sha256": hashes.get(i)} for i, p in enumerate(logs)]},
        }
        rows = case_rows(results)
        write_campaign(out_dir, results, doc, order, report=None if no_report else _report_writer(rows, doc),
                       html=_html_writer(rows, doc) if html else None)
    o = metrics["overall"]
    failed = [g for g in gate_results if not g.passed]
    if as_json:
        emit_json({"out": out_dir, "mode": doc["settings"]["mode"], "logs": doc["provenance"]["logs"],
                   "files": [file_record(Path(out_dir) / f) for f in CAMPAIGN_FILES if (Path(out_dir) / f).is_file()],
                   "cases": o["cases"], "metrics": metrics, "gates": doc["gates"], "passed": not failed,
                   "sweep": doc["sweep"]})
    else:  # the result, on stdout whatever the verbosity (-q quiets stderr)
        click.echo(f"{len(logs)} log(s), {o['cases']} faulty case(s): TDR {_f(o['tdr'])}, delay median "
                   f"{_f(o['delay_median_s'])} s (p90 {_f(o['delay_p90_s'])} s), correct wheel "
                   f"{_f(o['correct_wheel_rate'])}, FIA {_f(o['fia'])}, false alarms {o['false_alarms']} → {out_dir}")
    for g in gate_results:
        if g.passed and not as_json:
            click.echo(f"gate held: {g.message}")
    for g in failed:
        click.echo(f"bgfdi: gate failed: {g.message}", err=True)
    if failed:
        ctx.exit(ExitCode.ALARM)
    return ExitCode.OK


def _f(v: Any) -> str:
    return "-" if v is None else f"{v:.3g}"

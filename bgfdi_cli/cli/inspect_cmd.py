"""``bgfdi inspect LOG...``: what the loader found in each log (``--json`` for scripts)."""

from __future__ import annotations

import json
import logging
import time

import click

from bgfdi_cli import cancel
from bgfdi_cli.cli._common import config_option
from bgfdi_cli.cli._exit import ExitCode

log = logging.getLogger("bgfdi")


@click.command("inspect")
@click.argument("logs", nargs=-1, required=True, type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document (sorted keys) on stdout.")
@config_option
@click.pass_context
def command(ctx: click.Context, logs: tuple[str, ...], as_json: bool, config_path: str | None) -> int:
    """Show what the loader finds in each LOG: format, duration, sample rate per source, signals
    present and missing, residuals that will be unavailable and why, gaps and masked intervals,
    and the alignment done.

    LOG is a .csv, .csv.gz, .csv.zst, .mcap, .parquet, MDF (.mf4, .mdf, .dat) or CAN (.blf, .asc,
    .trc) log, a folder (its logs) or a glob pattern. Every log is inspected even when another
    fails; each failure is one line on stderr (and an entry of ``errors`` with ``--json``).
    Exit 0 when every log loads, 2 otherwise.
    """
    from bgfdi_cli.config import load_config
    from bgfdi_cli.errors import BgfdiError
    from bgfdi_cli.logs import describe_log, format_description, read_log

    cfg = load_config(config_path)
    from bgfdi_cli.logs import expand_inputs

    logs = expand_inputs(logs)  # folders and glob patterns: their logs, sorted
    descriptions = []
    errors: list[dict[str, str]] = []
    for path in logs:
        cancel.checkpoint()
        t0 = time.perf_counter()
        try:
            loaded = read_log(path, cfg)
        except BgfdiError as exc:
            errors.append({"log": path, "error": str(exc)})
            continue
        log.info("%s: %d samples (%s) read in %.3f s", path, loaded.n, loaded.provenance.format,
                 time.perf_counter() - t0)
        for w in loaded.provenance.warnings:
            log.warning("%s: %s", path, w)
        descriptions.append(describe_log(loaded))
    if as_json:
        doc: dict[str, object] = {"logs": descriptions}
        if errors:
            doc["errors"] = errors
        click.echo(json.dumps(doc, sort_keys=True, indent=2, allow_nan=False))
    elif descriptions:
        click.echo("\n\n".join(format_description(d) for d in descriptions))
    for e in errors:
        click.echo(f"bgfdi: error: {e['error']}", err=True)
    if errors:
        ctx.exit(ExitCode.INPUT)
    return ExitCode.OK

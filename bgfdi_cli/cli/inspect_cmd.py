"""``bgfdi inspect LOG...``: what the loader found in each log (``--json`` for scripts)."""

from __future__ import annotations

import json
import logging
import time

import click

from bgfdi_cli.cli._common import config_option

log = logging.getLogger("bgfdi")


@click.command("inspect")
@click.argument("logs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document (sorted keys) on stdout.")
@config_option
def command(logs: tuple[str, ...], as_json: bool, config_path: str | None) -> int:
    """Show what the loader finds in each LOG: format, duration, sample rate per source, signals
    present and missing, residuals that will be unavailable and why, gaps and masked intervals,
    and the alignment done.

    LOG is a .csv, .csv.gz, .csv.zst or .mcap file. Exit 0 when every log loads, 2 otherwise.
    """
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import describe_log, read_log
    from bgfdi_cli.logs._describe import format_description

    cfg = load_config(config_path)
    descriptions = []
    for path in logs:  # load all first: a bad log leaves no partial output on stdout
        t0 = time.perf_counter()
        loaded = read_log(path, cfg)
        log.info("%s: %d samples (%s) read in %.3f s", path, loaded.n, loaded.provenance.format,
                 time.perf_counter() - t0)
        for w in loaded.provenance.warnings:
            log.warning("%s: %s", path, w)
        descriptions.append(describe_log(loaded))
    if as_json:
        click.echo(json.dumps({"logs": descriptions}, sort_keys=True, indent=2, allow_nan=False))
    else:
        click.echo("\n\n".join(format_description(d) for d in descriptions))
    return 0

"""``bgfdi inspect LOG...``: what the loader found in each log (``--json`` for scripts)."""

from __future__ import annotations

import json
import logging
import time
from typing import TYPE_CHECKING, Any

import click

from bgfdi_cli import cancel
from bgfdi_cli.cli._common import config_option
from bgfdi_cli.cli._exit import ExitCode

if TYPE_CHECKING:
    from bgfdi_cli.config import VehicleConfig

log = logging.getLogger("bgfdi")


def _contents(path: str, cfg: VehicleConfig, *, always: bool = False) -> dict[str, Any]:
    """What the log holds and which canonical signals the map finds there — when ``always``, or
    when the map does not find the time or a required signal ({} otherwise, and when the file
    cannot be listed either)."""
    from bgfdi_cli.config import CANONICAL_SIGNALS
    from bgfdi_cli.errors import BgfdiError
    from bgfdi_cli.logs import (
        REQUIRED_SIGNALS,
        contents_json,
        default_csv_map,
        default_mcap_map,
        describe_file,
        format_contents,
        map_coverage,
    )

    try:
        can_map = cfg.signals.can
        contents = describe_file(path, dbc=can_map.dbc if can_map is not None else None)
    except BgfdiError:
        return {}
    if contents.section == "mcap":
        section_map: dict[str, Any] = {**default_mcap_map(), **cfg.signals.mcap}
    elif contents.section == "csv":
        section_map = {**default_csv_map(), **cfg.signals.csv}
    elif contents.section == "mdf":  # a canonical signal left out is looked up under its own name
        section_map = {**{s: s for s in CANONICAL_SIGNALS},
                       **{s: ch.channel for s, ch in cfg.signals.mdf.items()}}
    elif contents.section == "can":
        section_map = {**{s: s for s in CANONICAL_SIGNALS},  # unmapped: not found (no default names)
                       **{s: (e.message, e.signal) for s, e in (can_map.signals.items() if can_map else ())}}
    else:  # a format whose map section the configuration does not have (yet)
        section_map = dict(getattr(cfg.signals, contents.section, {}) or {})
    coverage = map_coverage(contents, section_map)
    needed = {"time", *REQUIRED_SIGNALS}
    if not always and not any(s.split(" ", 1)[0] in needed for s in coverage["not_found"]):
        return {}
    return {"contents": contents_json(contents), "map": coverage,
            "text": format_contents(contents, coverage)}


@click.command("inspect", short_help="Show what the loader finds in each log: format, signals, gaps.")
@click.argument("logs", nargs=-1, required=True, type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document (sorted keys) on stdout.")
@click.option("--contents", "show_contents", is_flag=True,
              help="Also list what each log holds and which canonical signals the map finds there.")
@config_option
@click.pass_context
def command(ctx: click.Context, logs: tuple[str, ...], as_json: bool, show_contents: bool,
            config_path: str | None) -> int:
    """Show what the loader finds in each LOG: format, duration, sample rate per source, signals
    present and missing, residuals that will be unavailable and why, gaps and masked intervals,
    and the alignment done.

    LOG is a .csv, .csv.gz, .csv.zst, .mcap, .parquet, MDF (.mf4, .mdf, .dat) or CAN (.blf, .asc,
    .trc) log, a folder (its logs) or a glob pattern. Every log is inspected even when another
    fails; each failure is one line on stderr (and an entry of 'errors' with --json).
    When the signal map does not fit a log, what the log holds is listed instead (its columns;
    its topics with schema, message count and fields) with the canonical signals the map found
    and those it did not ('contents' and 'map' of the error with --json); --contents lists them
    for every log. Exit 0 when every log loads, 2 otherwise.

    \b
    Example:
      bgfdi inspect sample_logs/field_drive.mcap
      bgfdi inspect sample_logs/*.csv.gz --json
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
            errors.append({"log": path, "error": str(exc), **_contents(path, cfg, always=show_contents)})
            continue
        log.info("%s: %d samples (%s) read in %.3f s", path, loaded.n, loaded.provenance.format,
                 time.perf_counter() - t0)
        for w in loaded.provenance.warnings:
            log.warning("%s: %s", path, w)
        descriptions.append({**describe_log(loaded), **(_contents(path, cfg, always=True) if show_contents
                                                          else {})})
    if as_json:
        doc: dict[str, object] = {"logs": [{k: v for k, v in d.items() if k != "text"} for d in descriptions]}
        if errors:
            doc["errors"] = [{k: v for k, v in e.items() if k != "text"} for e in errors]
        click.echo(json.dumps(doc, sort_keys=True, indent=2, allow_nan=False))
    else:
        texts = [format_description(d) + ("\n" + d["text"] if "text" in d else "") for d in descriptions]
        texts += [e["text"] for e in errors if "text" in e]
        if texts:
            click.echo("\n\n".join(texts))
    for e in errors:
        click.echo(f"bgfdi: error: {e['error']}", err=True)
    if errors:
        ctx.exit(ExitCode.INPUT)
    return ExitCode.OK

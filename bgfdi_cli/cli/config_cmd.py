"""``bgfdi config show`` and ``bgfdi config init``: the resolved vehicle configuration, and a new one
drafted from a log."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import click

from bgfdi_cli.cli._common import config_option, emit_json, file_record, json_option

log = logging.getLogger("bgfdi")


@click.group("config", short_help="Show the resolved vehicle configuration, or draft one from a log.")
def command() -> None:
    """Vehicle configurations: show the resolved one, draft a new one from a log.

    A configuration may hold only what differs from another: ``extend = "builtin:robucar"`` (the
    reference vehicle) or ``extend = "other.toml"`` (relative to the file) at its top.

    \b
    Example:
      bgfdi config show
      bgfdi config init sample_logs/normal.mcap -o my_vehicle.toml
    """


@command.command("show")
@config_option
@click.option("--origins", "with_origins", is_flag=True,
              help="End each value's line with the file of the extend chain that gave it.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the resolved configuration as one JSON document instead of TOML: "
                   "name, chain (the extend chain, top first), config (the resolved tables) and, "
                   "with --origins, origins (key path → file).")
def show(config_path: str | None, with_origins: bool, as_json: bool) -> None:
    """Print the resolved configuration (every ``extend`` merged) as TOML on stdout.

    The text is deterministic, and ``--config`` reads it back to the same configuration.
    """
    if as_json:
        from bgfdi_cli._config_show import resolved

        chain, doc, _ = resolved(config_path)
        out: dict[str, Any] = {"name": doc["name"], "chain": chain, "config": doc}
        if with_origins:
            from bgfdi_cli._config_layers import layers, origins
            from bgfdi_cli._files import read_toml
            from bgfdi_cli.config import DEFAULT_CONFIG
            from bgfdi_cli.errors import ConfigError

            p = Path(config_path) if config_path is not None else DEFAULT_CONFIG
            layered = layers(read_toml(p, ConfigError), str(p), lambda q: read_toml(q, ConfigError))
            out["origins"] = {".".join(k): v for k, v in sorted(origins(layered).items())}
        emit_json(out)
        return
    from bgfdi_cli._config_show import show_text

    click.echo(show_text(config_path, with_origins=with_origins), nl=False)


def _reference_map(section: str) -> dict[str, Any]:
    from bgfdi_cli.config import load_config
    from bgfdi_cli.logs import default_csv_map, default_mcap_map

    ref = load_config().signals
    if section == "mcap":
        pairs = {**default_mcap_map(), **ref.mcap}
        return {k: {"topic": t, "field": f} for k, (t, f) in pairs.items()}
    if section in ("mdf", "can"):  # no reference channels or messages: every canonical name
        from bgfdi_cli.config import CANONICAL_SIGNALS

        return {s: s for s in CANONICAL_SIGNALS}
    return {**default_csv_map(), **ref.csv}


@command.command("init")
@click.argument("log_path", metavar="[LOG]", required=False, type=click.Path(dir_okay=False))
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False),
              help="The configuration file to write (e.g. my_vehicle.toml).")
@click.option("--name", default=None, help="The vehicle's name (default: the output file's stem).")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@click.option("--dbc", "dbc", default=None, type=click.Path(dir_okay=False),
              help="The DBC of a CAN log: its signal names are matched, and [signals.can] dbc names it.")
@json_option
def init(log_path: str | None, output: str, name: str | None, force: bool, dbc: str | None,
         as_json: bool) -> None:
    """Write a commented configuration to fill in: ``extend = "builtin:robucar"``, the physical
    values to replace (``[vehicle]``, ``[chain]``, ``[sensors]``), and a signal map drafted from
    LOG's column names (CSV, Parquet), topics and fields (MCAP), channel names (MDF) or the
    signal names of ``--dbc`` for the messages a CAN log holds.

    Names that match a canonical signal exactly, up to case and separators, or by an obvious
    alias (``U_FL``, ``MotorPos_FrontLeft``) are filled in; the others are comment lines to
    complete, followed by the log's names left unmapped. An existing file is kept unless
    ``--force``.
    """
    import tomllib

    from bgfdi_cli._atomic import atomic_open
    from bgfdi_cli._config_template import draft_map, template
    from bgfdi_cli.config import VEHICLE_SIGNALS, parse_config
    from bgfdi_cli.errors import BgfdiError
    from bgfdi_cli.logs import describe_file

    out = Path(output)
    if out.exists() and not force:
        raise BgfdiError("exists; give --force to overwrite it", out)
    if log_path is not None and out.exists() and out.resolve() == Path(log_path).resolve():
        raise BgfdiError("is the log itself; choose another output file", out)
    section = draft = None
    if log_path is not None:
        if dbc is not None and not Path(dbc).is_file():
            raise BgfdiError("no such DBC file", dbc)
        contents = describe_file(log_path, dbc=dbc)
        section = contents.section
        draft = draft_map(contents.candidates(), _reference_map(section), with_time=section == "csv")
        if section == "can" and dbc is None:
            raise BgfdiError("a CAN log's signals are named by its DBC: give it with --dbc FILE", log_path)
    head = ()
    if section == "can" and dbc is not None:  # relative to the configuration's folder when it can be
        d = Path(dbc).resolve()
        try:
            d = d.relative_to(out.resolve().parent)
        except ValueError:
            pass
        head = (f"dbc = {json.dumps(d.as_posix())}",)
    text = template(name if name is not None else out.stem, section, draft, log_path, head=head)
    parse_config(tomllib.loads(text), str(out))  # the template is a valid configuration as it is
    with atomic_open(out, "w", encoding="utf-8") as fh:
        fh.write(text)
    missing = [] if draft is None else [s for s in _reference_map(section) if s not in draft.filled]
    required = [s for s in missing if s not in VEHICLE_SIGNALS and s != "time"]
    if as_json:
        emit_json({"output": file_record(out), "log": log_path, "section": section,
                   "mapped": None if draft is None else dict(draft.filled),
                   "missing": missing, "missing_required": required})
        return
    if draft is None:
        click.echo(f"wrote {out}")
        return
    click.echo(f"wrote {out}: {len(draft.filled)} signals of {log_path} mapped")
    if required:  # what is left to do: a message, on stderr
        log.warning(f"{out}: complete the commented lines under [signals.{section}] ({len(required)} "
                    f"required signals not found: {', '.join(required)})")

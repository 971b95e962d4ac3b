"""Helpers shared by the command modules: progress bars, options, the loaded configuration."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

import click

from bgfdi_cli.cli import Settings

T = TypeVar("T")

#: ``--config`` option shared by every command that needs the vehicle configuration.
config_option = click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Vehicle configuration TOML (default: the reference vehicle, configs/robucar.toml).",
)

#: ``-p/--params`` option: a parameter file from ``bgfdi identify``.
params_option = click.option(
    "-p",
    "--params",
    "params_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Parameter file from `bgfdi identify` (default: the reference vehicle).",
)


def progress(items: Iterable[T], label: str, length: int | None = None) -> Iterator[T]:
    """Iterate with a progress bar on stderr when it is a terminal and not quieted."""
    ctx = click.get_current_context(silent=True)
    settings = ctx.find_object(Settings) if ctx is not None else None
    if settings is None or not settings.progress:
        yield from items
        return
    with click.progressbar(items, label=label, length=length, file=sys.stderr) as bar:
        yield from bar

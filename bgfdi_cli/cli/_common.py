"""Helpers shared by the command modules: background warm-ups, stages, options, JSON results
(progress bars: :mod:`._progress`)."""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from bgfdi_cli.cli import Settings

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


@contextlib.contextmanager
def in_background(fn: Callable[..., Any], *args: Any) -> Iterator[Callable[[], None]]:
    """Run ``fn(*args)`` on a thread while the block runs (a warm-up during a read).

    Yields ``wait``: it joins the thread and raises what ``fn`` raised, in the caller's thread.
    The block's end joins the thread too (without raising: an error of the block comes first),
    so no warm-up outlives its command (the interpreter must not shut down while numba loads).
    """
    errors: list[BaseException] = []

    def run() -> None:
        try:
            fn(*args)
        except BaseException as exc:  # handed to wait(), in the caller's thread
            errors.append(exc)

    thread = threading.Thread(target=run, name=f"bgfdi-warm-up-{getattr(fn, '__name__', 'fn')}", daemon=True)
    thread.start()

    def wait() -> None:
        thread.join()
        if errors:
            raise errors.pop()

    try:
        yield wait
    finally:
        thread.join()


def verbosity() -> int:
    """The current command's verbosity (-1 quiet, 0 normal, 1 ``-v``, 2 ``-vv``)."""
    ctx = click.get_current_context(silent=True)
    settings = ctx.find_object(Settings) if ctx is not None else None
    return 0 if settings is None else settings.verbosity


@contextlib.contextmanager
def stage(name: str) -> Iterator[None]:
    """One stage of a command: ``-v`` says when it starts and how long it took, on stderr."""
    log = logging.getLogger("bgfdi")
    log.info("%s …", name)
    t0 = time.perf_counter()
    yield
    log.info("%s: %.2f s", name, time.perf_counter() - t0)


def warn_deprecated(old: str, new: str) -> Callable[[click.Context, click.Parameter, Any], Any]:
    """A callback for a hidden alias: a deprecation note on stderr when ``old`` is used."""

    def callback(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        if value not in (None, (), False) and not ctx.resilient_parsing and verbosity() >= 0:
            click.echo(f"bgfdi: warning: {old} is deprecated, use {new}", err=True)
        return value

    return callback


def json_text(doc: Any) -> str:
    """A result document's text (sorted keys, stable)."""
    import json

    return json.dumps(doc, indent=2, sort_keys=True, allow_nan=False, default=str)


def emit_json(doc: Any) -> None:
    """A result document on stdout (sorted keys, stable)."""
    click.echo(json_text(doc))


def file_record(path: str | os.PathLike[str] | None) -> dict[str, Any] | None:
    """A written file as the ``--json`` documents name it: ``{"path", "sha256", "bytes"}`` (None
    for no file)."""
    if path is None:
        return None
    from bgfdi_cli._atomic import sha256_file

    return {"path": str(path), "sha256": sha256_file(path), "bytes": Path(path).stat().st_size}


#: ``--json`` option of the commands that write files: one result document on stdout
json_option = click.option("--json", "as_json", is_flag=True,
                           help="Print the result as one JSON document on stdout (files written with "
                                "their sha256, counts, verdicts) instead of the result line.")


def output_option(dest: str, path_type: click.Path, help: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``-o/--output`` (required), with the old spelling ``--out`` kept as a hidden alias that warns."""

    def require(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        if value is None and ctx.params.get(dest) is None and not ctx.resilient_parsing:
            raise click.MissingParameter(ctx=ctx, param=param)
        return value

    warn = warn_deprecated("--out", "-o/--output")

    def alias(ctx: click.Context, param: click.Parameter, value: Any) -> None:
        if value is not None:
            warn(ctx, param, value)
            ctx.params[dest] = value

    def decorate(f: Callable[..., Any]) -> Callable[..., Any]:
        f = click.option("-o", "--output", dest, type=path_type, callback=require,
                         help=f"{help}  [required]")(f)
        return click.option("--out", f"{dest}_old_spelling", type=path_type, hidden=True, is_eager=True,
                            expose_value=False, callback=alias)(f)

    return decorate

"""The ``bgfdi`` command frame: a click group, global options and the error contract (DESIGN §7).

Commands live one per module in this package and are loaded lazily (so ``bgfdi --help`` does not
pay for numba). Errors are mapped deliberately:

* :class:`~bgfdi_cli.errors.BgfdiError`, click usage errors and file-system refusals (``OSError``:
  not a directory, permission denied, disk full) → exit 2, one line on stderr;
* anything unexpected → exit 3, a short message (traceback only with ``--debug``).
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import sys
import traceback
from dataclasses import dataclass
from typing import Any

import click

from bgfdi_cli import __version__
from bgfdi_cli.errors import BgfdiError

#: command name → module in this package (each module defines a click command named ``command``).
COMMANDS: dict[str, str] = {
    "inspect": "inspect_cmd",
    "simulate": "simulate_cmd",
    "identify": "identify_cmd",
    "diagnose": "diagnose_cmd",
    "inject": "inject_cmd",
    "fsm": "fsm_cmd",
}

REPORT_URL = "the bgfdi issue tracker"


@dataclass
class Settings:
    """Global options, available to commands as ``ctx.obj``."""

    verbosity: int = 0  # -1 quiet, 0 normal, 1+ verbose
    debug: bool = False

    @property
    def progress(self) -> bool:
        """Show progress bars: only on an interactive stderr and not when quiet."""
        return self.verbosity >= 0 and sys.stderr.isatty()


class BgfdiGroup(click.Group):
    """A lazy click group that maps errors to bgfdi's exit codes."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(
            n for n, m in COMMANDS.items() if importlib.util.find_spec(f"{__name__}.{m}") is not None
        )

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        mod = COMMANDS.get(cmd_name)
        if mod is None or importlib.util.find_spec(f"{__name__}.{mod}") is None:
            return None
        return importlib.import_module(f"{__name__}.{mod}").command

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except BgfdiError as exc:
            click.echo(f"bgfdi: error: {exc}", err=True)
            ctx.exit(2)
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except OSError as exc:  # the file system refused: not a directory, permission, disk full
            where = exc.filename if exc.filename is not None else "output"
            click.echo(f"bgfdi: error: {where}: {exc.strerror or exc}", err=True)
            ctx.exit(2)
        except KeyboardInterrupt:
            click.echo("bgfdi: interrupted", err=True)
            ctx.exit(130)
        except Exception as exc:  # a bug: say so, and where to report it
            settings = ctx.obj if isinstance(ctx.obj, Settings) else Settings()
            if settings.debug:
                traceback.print_exc(file=sys.stderr)
            click.echo(
                f"bgfdi: internal error: {type(exc).__name__}: {exc} — this is a bug in bgfdi "
                f"{__version__}; please report it to {REPORT_URL} with the command line"
                + ("" if settings.debug else " and the output of the same command with --debug"),
                err=True,
            )
            ctx.exit(3)

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.Abort:
            click.echo("bgfdi: aborted", err=True)
            sys.exit(130)
        except click.exceptions.ClickException as exc:  # usage errors, bad files: exit 2, not 1
            exc.show()
            sys.exit(2)
        code = rv if isinstance(rv, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"bgfdi: {record.levelname.lower()}: {record.getMessage()}"


@click.group(cls=BgfdiGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="bgfdi")
@click.option("-q", "--quiet", is_flag=True, help="Only errors on stderr.")
@click.option("-v", "--verbose", count=True, help="More detail on stderr (repeat for more).")
@click.option("--debug", is_flag=True, help="Show tracebacks of internal errors.")
@click.pass_context
def main(ctx: click.Context, quiet: bool, verbose: int, debug: bool) -> None:
    """bgfdi — robust fault detection and isolation for a four-wheel electric traction system.

    Bond-graph ARR residuals with adaptive thresholds (Djeziri, Merzouki, Ould Bouamama, IEEE TVT
    2009). Exit codes: 0 no alarm, 1 alarm raised, 2 usage or input error, 3 internal error.
    """
    settings = Settings(verbosity=-1 if quiet else verbose, debug=debug)
    ctx.obj = settings
    from bgfdi_cli._memory import arrow_system_pool, no_hugepage_advice, single_thread_blas

    single_thread_blas()  # OpenBLAS's idle threads spin at start-up (bgfdi_cli/_memory.py)
    arrow_system_pool()  # pyarrow's mimalloc makes the first big read 3-6x slower (bgfdi_cli/_memory.py)
    no_hugepage_advice()  # first touches of big arrays stall in THP compaction (bgfdi_cli/_memory.py)
    level = logging.ERROR if quiet else (logging.DEBUG if verbose > 1 else
                                         logging.INFO if verbose == 1 else logging.WARNING)
    logger = logging.getLogger("bgfdi")
    logger.handlers.clear()
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False

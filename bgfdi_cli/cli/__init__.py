"""The ``bgfdi`` command frame: a click group, global options and the error contract (docs/design.md §7).

Commands live one per module in this package and are loaded lazily (so ``bgfdi --help`` does not
pay for numba). Errors are mapped deliberately (:class:`ExitCode`):

* :class:`~bgfdi_cli.errors.BgfdiError`, click usage errors and file-system refusals (``OSError``:
  not a directory, permission denied, disk full) → exit 2, one line on stderr;
* anything unexpected → exit 3, a short message (traceback only with ``--debug``);
* SIGINT and SIGTERM are recorded for the command's length (:mod:`bgfdi_cli.cancel`): the command
  stops at its next safe point, its temporary files are removed, exit 130 or 143; the same signal
  again ends it at once.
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

from bgfdi_cli import __version__, cancel
from bgfdi_cli.cli._exit import ExitCode
from bgfdi_cli.cli._messages import (
    help_hint,
    interrupt_code,
    oserror_place,
    report_interrupt,
    safe_streams,
    say,
    undecodable_name,
)
from bgfdi_cli.errors import BgfdiError

#: command name → module in this package (each module defines a click command named ``command``).
COMMANDS: dict[str, str] = {
    "inspect": "inspect_cmd",
    "simulate": "simulate_cmd",
    "identify": "identify_cmd",
    "diagnose": "diagnose_cmd",
    "inject": "inject_cmd",
    "fsm": "fsm_cmd",
    "config": "config_cmd",
    "evaluate": "evaluate_cmd",
}

REPORT_URL = "the bgfdi issue tracker"

__all__ = ["COMMANDS", "REPORT_URL", "BgfdiGroup", "ExitCode", "Settings", "main"]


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
        return _with_global_options(importlib.import_module(f"{__name__}.{mod}").command)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except BgfdiError as exc:
            say(f"bgfdi: error: {exc}")
            ctx.exit(ExitCode.INPUT)
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except OSError as exc:  # the file system refused: not a directory, permission, disk full
            say(f"bgfdi: error: {oserror_place(exc)}: {exc.strerror or exc}")
            ctx.exit(ExitCode.INPUT)
        except KeyboardInterrupt as exc:  # and Terminated (SIGTERM), raised by cancel.checkpoint()
            code = interrupt_code(exc) or ExitCode.INTERRUPTED
            report_interrupt(code)
            ctx.exit(code)
        except Exception as exc:
            code = interrupt_code(exc)
            if code is not None:  # an interrupt a library caught and raised its own error for
                report_interrupt(code)
                ctx.exit(code)
            name = undecodable_name(exc)
            if name is not None:  # a file name with bytes that are not UTF-8 (pyarrow refuses it)
                say(f"bgfdi: error: {name}: file names that are not valid UTF-8 are not supported")
                ctx.exit(ExitCode.INPUT)
            # a bug: say so, and where to report it
            settings = ctx.obj if isinstance(ctx.obj, Settings) else Settings()
            if settings.debug:
                traceback.print_exc(file=sys.stderr)
            say(
                f"bgfdi: internal error: {type(exc).__name__}: {exc} — this is a bug in bgfdi "
                f"{__version__}; please report it to {REPORT_URL} with the command line"
                + ("" if settings.debug else " and the output of the same command with --debug"),
            )
            ctx.exit(ExitCode.INTERNAL)

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        safe_streams()
        with cancel.handling_signals(on_abort=lambda signum: report_interrupt(ExitCode.for_signal(signum))):
            code = self._run(args, prog_name, complete_var, **extra)
            signum = cancel.requested()
        if signum is not None and code not in (ExitCode.INTERRUPTED, ExitCode.TERMINATED):
            code = ExitCode.for_signal(signum)  # the command ended before its next checkpoint
            report_interrupt(code)
        if standalone_mode:
            sys.exit(int(code))
        return code

    def _run(self, args: Any, prog_name: str | None, complete_var: str | None, **extra: Any) -> int:
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.Abort as exc:
            code = interrupt_code(exc)
            if code is None:
                say("bgfdi: aborted")
                return ExitCode.INTERRUPTED
            report_interrupt(code)
            return code
        except KeyboardInterrupt as exc:  # while parsing, outside any command
            code = interrupt_code(exc) or ExitCode.INTERRUPTED
            report_interrupt(code)
            return code
        except click.exceptions.NoArgsIsHelpError as exc:  # `bgfdi` alone: the help
            exc.show()
            return ExitCode.INPUT
        except click.exceptions.UsageError as exc:  # usage errors: one line, exit 2
            message = " ".join(exc.format_message().split())
            say(f"bgfdi: error: {message} (see '{help_hint(exc.ctx)}')")
            return ExitCode.INPUT
        except click.exceptions.ClickException as exc:  # bad files: exit 2, not click's 1
            say(f"bgfdi: error: {' '.join(exc.format_message().split())}")
            return ExitCode.INPUT
        return rv if isinstance(rv, int) else ExitCode.OK


def _set_global(ctx: click.Context, param: click.Parameter, value: Any) -> None:
    """A global option given after the subcommand: it adds to (or sets) the group's settings."""
    if not value or ctx.resilient_parsing:
        return
    settings = ctx.find_object(Settings)
    if settings is None:
        return
    if param.name == "quiet":
        settings.verbosity = -1
    elif param.name == "verbose":
        settings.verbosity = max(settings.verbosity, 0) + int(value)
    elif param.name == "debug":
        settings.debug = True
    _configure_logging(settings.verbosity)


def _with_global_options(cmd: click.Command) -> click.Command:
    """``-q``, ``-v`` and ``--debug`` accepted after the subcommand too (``bgfdi identify … -v``)."""
    if getattr(cmd, "_bgfdi_globals", False):
        return cmd
    if isinstance(cmd, click.Group):  # `bgfdi config init … -q`: on each subcommand
        for sub in cmd.commands.values():
            _with_global_options(sub)
        cmd._bgfdi_globals = True  # type: ignore[attr-defined]
        return cmd
    cmd.params.extend([
        click.Option(["-q", "--quiet"], is_flag=True, expose_value=False, callback=_set_global,
                     help="Only errors on stderr; results still go to stdout (also before the command)."),
        click.Option(["-v", "--verbose"], count=True, expose_value=False, callback=_set_global,
                     help="-v: progress and timings per stage on stderr; -vv: per-stage detail."),
        click.Option(["--debug"], is_flag=True, expose_value=False, callback=_set_global,
                     help="Show tracebacks of internal errors."),
    ])
    cmd._bgfdi_globals = True  # type: ignore[attr-defined]
    return cmd


def _configure_logging(verbosity: int) -> None:
    level = logging.ERROR if verbosity < 0 else (logging.DEBUG if verbosity > 1 else
                                                 logging.INFO if verbosity == 1 else logging.WARNING)
    logger = logging.getLogger("bgfdi")
    logger.handlers.clear()
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"bgfdi: {record.levelname.lower()}: {record.getMessage()}"


@click.group(cls=BgfdiGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="bgfdi")
@click.option("-q", "--quiet", is_flag=True, help="Only errors on stderr; results still go to stdout.")
@click.option("-v", "--verbose", count=True,
              help="-v: progress and timings per stage on stderr; -vv: per-stage detail.")
@click.option("--debug", is_flag=True, help="Show tracebacks of internal errors.")
@click.pass_context
def main(ctx: click.Context, quiet: bool, verbose: int, debug: bool) -> None:
    """bgfdi — robust fault detection and isolation for a four-wheel electric traction system.

    Bond-graph ARR residuals with adaptive thresholds (Djeziri, Merzouki, Ould Bouamama, IEEE TVT
    2009). Exit codes: 0 no alarm, 1 alarm raised, 2 usage or input error, 3 internal error,
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM).

    Ctrl-C or SIGTERM stops a command at its next safe point and removes its partial files (earlier
    outputs are kept); the same signal again while it stops ends it at once.
    """
    settings = Settings(verbosity=-1 if quiet else verbose, debug=debug)
    ctx.obj = settings
    from bgfdi_cli._memory import arrow_system_pool, no_hugepage_advice, single_thread_blas

    single_thread_blas()  # OpenBLAS's idle threads spin at start-up (bgfdi_cli/_memory.py)
    arrow_system_pool()  # pyarrow's mimalloc makes the first big read 3-6x slower (bgfdi_cli/_memory.py)
    no_hugepage_advice()  # first touches of big arrays stall in THP compaction (bgfdi_cli/_memory.py)
    _configure_logging(settings.verbosity)

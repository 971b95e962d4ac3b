"""The ``bgfdi`` command frame: a click group, global options and the error contract (DESIGN §7).

Commands live one per module in this package and are loaded lazily (so ``bgfdi --help`` does not
pay for numba). Errors are mapped deliberately:

* :class:`~bgfdi_cli.errors.BgfdiError`, click usage errors and file-system refusals (``OSError``:
  not a directory, permission denied, disk full) → exit 2, one line on stderr;
* anything unexpected → exit 3, a short message (traceback only with ``--debug``).
"""

from __future__ import annotations

import _thread
import contextlib
import importlib
import importlib.util
import io
import logging
import os
import signal
import sys
import threading
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import click

from bgfdi_cli import __version__
from bgfdi_cli.errors import BgfdiError, Terminated, find_in_chain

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


def _say(message: str) -> None:
    """One message on stderr, whatever it contains: file names that are not valid in the locale's
    encoding (undecodable bytes kept as surrogates by Python) are shown backslash-escaped instead
    of failing the report itself (A4)."""
    stream = sys.stderr
    enc = getattr(stream, "encoding", None) or "utf-8"
    try:
        safe = message.encode(enc, "backslashreplace").decode(enc, "replace")
    except LookupError:
        safe = message.encode("ascii", "backslashreplace").decode("ascii")
    click.echo(safe, err=True)


def _interrupt_code(exc: BaseException | None) -> int | None:
    """130 (SIGINT) or 143 (SIGTERM) when ``exc`` is, or was caused by, an interrupt; else None.

    numba reports an interrupt raised while its compiled code called back into Python as
    ``SystemError(... returned a result with an exception set)``: the interrupt is its
    ``__context__`` or ``__cause__``."""
    found = find_in_chain(exc, lambda e: isinstance(e, KeyboardInterrupt))
    if found is None:
        return None
    if isinstance(found, Terminated):
        return 143
    return 130


def _report_interrupt(code: int) -> None:
    _say("bgfdi: terminated" if code == 143 else "bgfdi: interrupted")


#: files of the packages whose Python code numba's compiled code calls back into (unpickling of
#: constants and exceptions, typing of arguments): an exception raised there by a signal handler
#: is not checked by the native caller and crashes the process (SIGSEGV) or turns into a
#: ``SystemError``; the interrupt is delivered again a moment later instead.
_NATIVE_CALLBACK_PACKAGES = tuple(f"{os.sep}{p}{os.sep}" for p in ("numba", "llvmlite", "cloudpickle"))


def _in_native_callback(frame: FrameType | None) -> bool:
    while frame is not None:
        name = frame.f_code.co_filename
        if any(p in name for p in _NATIVE_CALLBACK_PACKAGES):
            return True
        if not name.endswith(("copyreg.py", "pickle.py")):
            return False
        frame = frame.f_back
    return False


class _Signals:
    """SIGINT and SIGTERM raise in the main thread (KeyboardInterrupt, :class:`Terminated`), so
    the ``except``/``finally`` blocks of the writers remove their temporary files, and the frame
    exits 130 or 143 (A3, A13). Installed for the duration of one command, in the main thread."""

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.previous: dict[int, Any] = {}
        self.pending: int | None = None  # a deferred signal not delivered yet
        self.lock = threading.Lock()

    def __enter__(self) -> _Signals:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self.previous[signum] = signal.signal(signum, self.handler)
        return self

    def __exit__(self, *exc: object) -> None:
        with self.lock:
            for signum, handler in self.previous.items():
                signal.signal(signum, handler)
            self.previous.clear()

    def _redeliver(self, signum: int) -> None:
        with self.lock:
            if self.previous:  # still installed
                _thread.interrupt_main(signum)

    def handler(self, signum: int, frame: FrameType | None) -> None:
        if os.getpid() != self.pid:  # a forked worker process: behave as before the frame
            if signum == signal.SIGTERM:
                signal.signal(signum, signal.SIG_DFL)
                os.kill(os.getpid(), signum)
                return
            raise KeyboardInterrupt
        if _in_native_callback(frame):  # not here: once the compiled code has returned
            self.pending = signum
            timer = threading.Timer(0.005, self._redeliver, (signum,))
            timer.daemon = True
            timer.start()
            return
        self.pending = None
        if signum == signal.SIGTERM:
            raise Terminated
        raise KeyboardInterrupt


def _undecodable_name(exc: BaseException) -> str | None:
    """The file name of a ``UnicodeEncodeError`` on undecodable bytes (kept by Python as
    surrogates) in ``exc`` or its chain: libraries that encode file names strictly as UTF-8
    (pyarrow) fail so on a name the command line accepted."""
    cur = find_in_chain(exc, lambda e: isinstance(e, UnicodeEncodeError) and "surrogates" in e.reason
                        and isinstance(e.object, str))
    if not isinstance(cur, UnicodeEncodeError):
        return None
    obj = str(cur.object)
    return obj if len(obj) <= 4096 and "\n" not in obj else "a file name"


def _safe_streams() -> None:
    """stdout/stderr never fail on a file name with undecodable bytes: where the stream would
    refuse it (``errors="strict"``), it is shown backslash-escaped (A4)."""
    for stream in (sys.stdout, sys.stderr):
        if isinstance(stream, io.TextIOWrapper) and stream.errors == "strict":
            with contextlib.suppress(Exception):
                stream.reconfigure(errors="backslashreplace")


def _help_hint(ctx: click.Context | None) -> str:
    names = []
    while ctx is not None and ctx.parent is not None:
        names.append(ctx.info_name or "")
        ctx = ctx.parent
    return " ".join(["bgfdi", *reversed(names), "--help"])


def _oserror_place(exc: OSError) -> str:
    """The file an ``OSError`` is about, as the user knows it: a temporary name of bgfdi's own
    (``.bgfdi-XXXXXXXX``, in the destination folder) is replaced by its folder."""
    if exc.filename is None:
        return "output"
    name = os.fsdecode(exc.filename) if isinstance(exc.filename, bytes) else str(exc.filename)
    parts = Path(name).parts
    for i, part in enumerate(parts):
        if part.startswith(".bgfdi-"):
            return str(Path(*parts[:i])) if i else "."
    return name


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
            _say(f"bgfdi: error: {exc}")
            ctx.exit(2)
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except OSError as exc:  # the file system refused: not a directory, permission, disk full
            _say(f"bgfdi: error: {_oserror_place(exc)}: {exc.strerror or exc}")
            ctx.exit(2)
        except KeyboardInterrupt as exc:  # and Terminated (SIGTERM)
            code = _interrupt_code(exc) or 130
            _report_interrupt(code)
            ctx.exit(code)
        except Exception as exc:
            code = _interrupt_code(exc)
            if code is not None:  # an interrupt wrapped by numba (SystemError)
                _report_interrupt(code)
                ctx.exit(code)
            name = _undecodable_name(exc)
            if name is not None:  # a file name with bytes that are not UTF-8 (pyarrow refuses it)
                _say(f"bgfdi: error: {name}: file names that are not valid UTF-8 are not supported")
                ctx.exit(2)
            # a bug: say so, and where to report it
            settings = ctx.obj if isinstance(ctx.obj, Settings) else Settings()
            if settings.debug:
                traceback.print_exc(file=sys.stderr)
            _say(
                f"bgfdi: internal error: {type(exc).__name__}: {exc} — this is a bug in bgfdi "
                f"{__version__}; please report it to {REPORT_URL} with the command line"
                + ("" if settings.debug else " and the output of the same command with --debug"),
            )
            ctx.exit(3)

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        _safe_streams()
        with _Signals() as signals:
            code = self._run(args, prog_name, complete_var, **extra)
        if signals.pending is not None and code not in (130, 143):  # the command ended first
            code = 143 if signals.pending == signal.SIGTERM else 130
            _report_interrupt(code)
        if standalone_mode:
            sys.exit(code)
        return code

    def _run(self, args: Any, prog_name: str | None, complete_var: str | None, **extra: Any) -> int:
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.Abort as exc:
            code = _interrupt_code(exc)
            if code is None:
                _say("bgfdi: aborted")
                return 130
            _report_interrupt(code)
            return code
        except KeyboardInterrupt as exc:  # while parsing, outside any command
            code = _interrupt_code(exc) or 130
            _report_interrupt(code)
            return code
        except click.exceptions.NoArgsIsHelpError as exc:  # `bgfdi` alone: the help
            exc.show()
            return 2
        except click.exceptions.UsageError as exc:  # usage errors: ONE line, exit 2 (A15)
            message = " ".join(exc.format_message().split())
            _say(f"bgfdi: error: {message} (see '{_help_hint(exc.ctx)}')")
            return 2
        except click.exceptions.ClickException as exc:  # bad files: exit 2, not 1
            _say(f"bgfdi: error: {' '.join(exc.format_message().split())}")
            return 2
        return rv if isinstance(rv, int) else 0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        """The console script and ``python -m bgfdi_cli``: as :meth:`main`, but an interrupted
        command leaves with ``os._exit`` once its cleanup has run and its message is flushed, so
        the interpreter does not finalize while native threads (numba kernels, pyarrow pools,
        warm-up threads) may still run — that crashed with SIGSEGV (A3)."""
        try:
            return self.main(*args, **kwargs)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if code in (130, 143):
                for stream in (sys.stdout, sys.stderr):
                    with contextlib.suppress(Exception):
                        stream.flush()
                os._exit(code)
            raise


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

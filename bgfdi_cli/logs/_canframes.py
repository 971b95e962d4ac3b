"""The frames of a CAN log read with python-can, with what the file says about its own end
(docs/design.md §1.8).

python-can's readers stop quietly where the data stops, so a log cut short (a logger that lost
power, a copy that did not finish) would read as a shorter drive. :class:`CanFrames` checks each
format's own statement of completeness and says what is missing:

- **BLF**: the file header holds the file size and the object count, written when the writer
  closes the file (python-can's ``BLFWriter.stop``, Vector's loggers alike; python-can's
  ``BLFReader`` exposes them as ``file_size`` and ``object_count``). A file smaller than its
  header says is cut short: the complete objects before the cut are read, and a damaged object
  at the cut ends the reading instead of failing it. A header that was never completed (its
  size differs from the file's) is said too.
- **ASC**: a log ends with ``End TriggerBlock`` (python-can's ``ASCWriter.stop``, Vector's ASC).
  Without it, the frames before the cut are read, with a warning.
- **ASC and TRC**: a last line without a line end was cut within the line; its data bytes may be
  cut too (``0A`` read as ``0``), so it is dropped, with a warning.
- **Library log records** (python-can's ``TRCReader: Failed to parse message '…'``, asammdf's
  complaints inside an MF4) are collected while reading, not printed: python-can's warnings
  become bgfdi warnings (:attr:`CanFrames.said`); asammdf's are silenced, bgfdi reporting the
  damage itself.

A failure of the reader is a one-line :class:`~bgfdi_cli.errors.LogError` naming the file; a
half-built asammdf object left by a damaged MF4 is collected before the error is raised, so that
its ``__del__`` does not print a traceback at exit.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._mdf import _quiet
from bgfdi_cli.logs._text import one_line

_END_TRIGGER = re.compile(r"end\s+triggerblock\b", re.IGNORECASE)


class _Recorder(logging.Handler):
    """Keeps the text of every record at WARNING or above, in order."""

    def __init__(self, out: list[str]) -> None:
        super().__init__(logging.WARNING)
        self.out = out

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.out.append(" ".join(record.getMessage().split()))
        except Exception:  # noqa: BLE001 - a malformed record is not worth failing a read
            self.out.append(str(record.msg))


@contextlib.contextmanager
def _recorded(out: list[str]) -> Iterator[None]:
    """python-can's log records go to ``out`` while the block runs. With a handler of its own in
    the hierarchy, logging no longer prints them on stderr through its last-resort handler (the
    CLI configures no root handler); an application's own handlers still see them."""
    log = logging.getLogger("can")
    handler = _Recorder(out)
    log.addHandler(handler)
    try:
        yield
    finally:
        log.removeHandler(handler)


class _Lines:
    """The complete lines of a text log, for python-can's text readers (which iterate their
    file): a last line without a line end is held back (:attr:`cut`), and the last non-blank
    line is kept (:attr:`last`)."""

    def __init__(self, path: str) -> None:
        self._file = open(path, encoding="latin-1", newline="")  # noqa: SIM115 - closed by stop()
        self.number = 0
        self.last = ""
        self.cut: tuple[int, str] | None = None

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> str:
        line = self._file.readline()
        if not line:
            raise StopIteration
        self.number += 1
        text = line.strip()
        if text:
            self.last = text
        if not line.endswith(("\n", "\r")) and text and not _END_TRIGGER.match(text):
            self.cut = (self.number, text)
            raise StopIteration
        return line

    def close(self) -> None:
        self._file.close()

    @property
    def closed(self) -> bool:
        return self._file.closed


def _open_reader(path: str, fmt: str) -> tuple[Any, _Lines | None]:
    """python-can's reader of ``path`` (its text readers fed through :class:`_Lines`), or a
    LogError. A damaged MF4 leaves a half-built asammdf object whose ``__del__`` fails: it is
    collected here, its complaint silenced."""
    import can

    lines = None
    msg = ""
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _u: None
    try:
        try:
            if fmt in ("asc", "trc"):
                lines = _Lines(path)
                reader = (can.ASCReader if fmt == "asc" else can.TRCReader)(lines)
            else:
                reader = can.LogReader(path)
            return reader, lines
        except Exception as exc:  # noqa: BLE001 - python-can's readers raise many kinds
            msg = one_line(exc)
        if lines is not None:
            lines.close()
        gc.collect()  # the exception and its frames are gone: the half-built objects go now
    finally:
        sys.unraisablehook = hook
    raise LogError(f"cannot read CAN log: {msg}", path)


class CanFrames:
    """The data frames of a CAN log, in file order (python-can's reader; error and remote frames
    left out), with what the file says about its end.

    Iterate once; then :attr:`cut` says what is missing when the file stops early (``"BLF log
    cut short: …"``; ``None`` for a complete file), :attr:`said` holds python-can's own warnings, :attr:`objects` the number
    of messages python-can read (data, error and remote frames). The reader is stopped however
    the iteration ends.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        self.format = self.path.rsplit(".", 1)[-1].lower()
        self.cut: str | None = None
        self.said: list[str] = []
        self.objects = 0

    def __iter__(self) -> Iterator[Any]:
        path = self.path
        try:
            size = Path(path).stat().st_size
        except OSError as exc:
            raise LogError(f"cannot read CAN log: {one_line(exc)}", path) from None
        if size == 0:
            raise LogError("the CAN log is empty (0 bytes)", path)
        with _recorded(self.said), _quiet():
            reader, lines = _open_reader(path, self.format)
            stated = _blf_stated(reader, size)
            failure = ""
            try:
                for msg in reader:
                    self.objects += 1
                    if not (msg.is_error_frame or msg.is_remote_frame):
                        yield msg
            except Exception as exc:  # noqa: BLE001 - python-can's readers raise many kinds
                failure = one_line(exc)
            finally:
                stop = getattr(reader, "stop", None)
                if stop is not None:
                    with contextlib.suppress(Exception):
                        stop()
            if stated is not None:  # a BLF whose header does not match the file
                self.cut = stated + (f"; reading stopped at the cut ({failure})" if failure else "")
            elif failure:
                raise LogError(f"cannot read CAN log: {failure}", path)
            elif lines is not None:
                self.cut = _text_cut(self.format, lines)

    def warnings(self, last_s: float | None) -> list[str]:
        """bgfdi's warnings about this read: the cut (with ``last_s``, the time of the last
        frame kept, when known) and python-can's own warnings, repeats counted."""
        out = []
        if self.cut is not None:
            out.append(f"{self.cut}; read {self.objects} frames"
                       + (f", the last at t = {last_s:.6f} s" if last_s is not None else ""))
        counts: dict[str, int] = {}
        for s in self.said:
            counts[s] = counts.get(s, 0) + 1
        for s, n in counts.items():
            out.append(f"python-can: {s}" + (f" ({n} times)" if n > 1 else ""))
        return out


def _blf_stated(reader: Any, size: int) -> str | None:
    """What is wrong when a BLF's header states another file size than the file's, or None."""
    import can

    if not isinstance(reader, can.BLFReader):
        return None
    stated, count = int(reader.file_size), int(reader.object_count)
    if stated == size:
        return None
    if stated > size:
        return (f"BLF log cut short: its header states {stated} bytes and {count} objects, the file has "
                f"{size} bytes ({stated - size} bytes missing)")
    return (f"BLF log not closed by its writer: its header states {stated} bytes and {count} objects, the "
            f"file has {size} bytes: the header was never completed, the log may end early")


def _text_cut(fmt: str, lines: _Lines) -> str | None:
    """What is missing at the end of an ASC or TRC log, or None."""
    parts = []
    if fmt == "asc" and not _END_TRIGGER.match(lines.last):
        parts.append("no 'End TriggerBlock' line at its end")
    if lines.cut is not None:
        n, text = lines.cut
        shown = text if len(text) <= 60 else text[:59] + "…"
        parts.append(f"the last line (line {n}, {shown!r}) has no line end: dropped")
    return f"{fmt.upper()} log cut short: " + "; ".join(parts) if parts else None

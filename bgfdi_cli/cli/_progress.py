"""Progress on stderr, one implementation for every command.

* stderr a terminal: click's own progress bar (label, bar, percentage, ETA, the current step);
* stderr not a terminal (a pipe, a file, CI): a plain line at most every :data:`LINE_EVERY_S`
  seconds, no control characters;
* ``-q``: nothing.

:class:`Progress` is called with (done, total); :func:`progress` iterates with it (the per-log
loops of diagnose and identify) and :func:`steps` marks the steps of a command made of a few
long computations (simulate, inject, identify), where there is nothing finer to count.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

import click

from bgfdi_cli import cancel
from bgfdi_cli.cli import Settings

T = TypeVar("T")

#: plain progress lines at most this often [s] (stderr not a terminal)
LINE_EVERY_S = 5.0


def _settings() -> Settings:
    ctx = click.get_current_context(silent=True)
    found = ctx.find_object(Settings) if ctx is not None else None
    return found if found is not None else Settings()


class Progress:
    """Progress of ``total`` things (``unit``: cases, logs, steps) on stderr.

    ``final``: the plain line at completion is always printed (a campaign says how many cases
    ran); otherwise only when an earlier line was (a run that lasted), so that a short command
    adds nothing to stderr."""

    def __init__(self, label: str, unit: str = "cases", *, settings: Settings | None = None,
                 final: bool = True) -> None:
        settings = settings if settings is not None else _settings()
        self.enabled = settings.verbosity >= 0
        self.tty = sys.stderr.isatty()
        self.label, self.unit, self.final = label, unit, final
        self.bar: Any = None
        self.shown = 0
        self.lines = 0
        self.t0 = self.last = time.monotonic()

    def __call__(self, done: int, total: int, item: str | None = None) -> None:
        if not self.enabled:
            return
        if self.tty:
            if self.bar is None or self.bar.length != total:
                self.close()
                self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr, show_eta=True,
                                             item_show_func=lambda s: s)
                self.bar.__enter__()
                self.shown = 0
            if done > self.shown:
                self.bar.update(done - self.shown, item)
            elif item is not None:  # a step starts: name it now (update() draws only on a step)
                self.bar.current_item = item
                self.bar.render_progress()
            self.shown = done
            return
        now = time.monotonic()
        if done < total and now - self.last < LINE_EVERY_S:
            return
        if done >= total and not (self.final or self.lines):
            return
        self.last = now
        self.lines += 1
        click.echo(f"bgfdi: {self.label}: {self._line(done, total, item, now - self.t0)}", err=True)

    def _line(self, done: int, total: int, item: str | None, el: float) -> str:
        if item is not None:
            return f"{item} ({done + 1}/{total} {self.unit}), {el:.0f} s"
        eta = f", about {el / done * (total - done):.0f} s left" if 0 < done < total else ""
        return f"{done}/{total} {self.unit} ({100 * done / max(total, 1):.0f} %), {el:.0f} s{eta}"

    def restart(self, label: str) -> None:
        """A new phase (evaluate's sweep): its own bar, its own clock."""
        self.close()
        self.label = label
        self.lines = 0
        self.t0 = self.last = time.monotonic()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def progress(items: Iterable[T], label: str, length: int | None = None, unit: str = "logs") -> Iterator[T]:
    """Iterate over ``items`` with :class:`Progress` (a count per item done).

    Before each item it stops at a requested cancellation (:func:`bgfdi_cli.cancel.checkpoint`):
    the commands' per-log loops go through here."""
    seq = items if length is not None else list(items)
    total = length if length is not None else len(seq)  # type: ignore[arg-type]
    bar = Progress(label, unit, final=False)
    try:
        bar(0, total)
        for k, item in enumerate(seq):
            cancel.checkpoint()
            yield item
            bar(k + 1, total)
    finally:
        bar.close()


@contextlib.contextmanager
def steps(label: str, names: Sequence[str]) -> Iterator[Callable[[str], None]]:
    """The steps of a command: yields ``step(name)``, called as each step starts (names as
    listed). The bar shows the step under way; plain lines name it when the command has run for
    a while; the bar ends full when the block ends without error."""
    bar = Progress(label, "steps", final=False)
    total = len(names)
    started = 0

    def step(name: str) -> None:
        nonlocal started
        cancel.checkpoint()
        bar(started, total, name)
        started += 1

    try:
        yield step
        if bar.bar is not None:
            bar(total, total, "done")
    finally:
        bar.close()

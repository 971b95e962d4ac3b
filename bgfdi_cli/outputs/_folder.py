"""The output folder of a diagnosis (docs/design.md §7): every file written, or none.

All files are first written into a staging folder inside ``out_dir`` and then renamed into
place together and synced to disk, so that a failure or an interrupt leaves no partial output
(the staging folder is removed, also by a second Ctrl-C: it is in the cancellation registry).
The report is not drawn here: the caller passes a writer for it (``bgfdi_cli.report.write_report``),
which this module calls with the staging path of ``report.pdf``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bgfdi_cli._atomic import commit, staging_folder
from bgfdi_cli.outputs._alarms import write_alarms_csv, write_alarms_parquet
from bgfdi_cli.outputs._residuals import write_residuals
from bgfdi_cli.outputs._summary import write_summary

if TYPE_CHECKING:
    from bgfdi_cli.diagnosis import Diagnosis

#: every file of an output folder, in the order they are renamed into place
OUTPUT_FILES: tuple[str, ...] = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json", "report.pdf")
REPORT_FILE = "report.pdf"
#: the HTML report, written only when its writer is given (renamed into place after OUTPUT_FILES)
HTML_FILE = "report.html"
_ALL_FILES = (*OUTPUT_FILES, HTML_FILE)

#: a writer of the report: (diagnosis, path of report.pdf) → None
ReportWriter = Callable[["Diagnosis", Path], None]


def write_outputs(d: Diagnosis, out_dir: str | os.PathLike[str], *,
                  report: ReportWriter | None = None, html: ReportWriter | None = None) -> list[Path]:
    """Write every output file of ``d`` into ``out_dir`` (created); return their paths.

    ``report`` writes ``report.pdf`` (e.g. ``bgfdi_cli.report.write_report``); None writes no
    report and removes a stale ``report.pdf`` from an earlier run; ``html`` likewise writes
    ``report.html`` (``bgfdi_cli.report.html.write_html_report``). Files are written into a
    staging folder inside ``out_dir`` and renamed into place together, synced to disk, only when
    all of them were written (:func:`bgfdi_cli._atomic.commit`); on any error or interrupt nothing
    new is left behind. An OSError names the output file (or the folder).
    """
    out = Path(out_dir)
    try:
        with staging_folder(out) as tmp:
            written = commit((tmp / f, out / f) for f in _write_all(d, tmp, report, html))
    except OSError as exc:  # the report's full disk included: atomic_path makes it ENOSPC
        name = Path(exc.filename).name if exc.filename else ""
        raise OSError(exc.errno, exc.strerror, str(out / name) if name in _ALL_FILES else str(out)) from None
    for name, writer in ((REPORT_FILE, report), (HTML_FILE, html)):
        if writer is None:
            with contextlib.suppress(FileNotFoundError):
                (out / name).unlink()
    return written


def _write_all(d: Diagnosis, tmp: Path, report: ReportWriter | None, html: ReportWriter | None = None) -> list[str]:
    """The files into the staging folder ``tmp``; their names, in :data:`OUTPUT_FILES` order."""
    def tables() -> None:
        write_alarms_parquet(d, tmp / "alarms.parquet")
        write_residuals(d, tmp / "residuals.parquet")

    def others() -> None:
        write_alarms_csv(d, tmp / "alarms.csv")
        write_summary(d, tmp / "summary.json")
        if report is not None:
            report(d, tmp / REPORT_FILE)
        if html is not None:
            html(d, tmp / HTML_FILE)

    # the parquet files on a thread while the report is drawn: pyarrow's writer (LZ4, zstd)
    # releases the GIL, matplotlib holds it; every file is written on its own, so the bytes
    # do not depend on the scheduling. A streamed diagnosis (its arrays memory maps of a long
    # log) writes them first instead: a row group and the report's arrays are not held together
    if isinstance(d.residuals, np.memmap):
        tables()
        others()
        return [f for f in _ALL_FILES if (tmp / f).exists()]
    with ThreadPoolExecutor(max_workers=1) as pool:
        parquet = pool.submit(tables)
        others()
        parquet.result()
    return [f for f in _ALL_FILES if (tmp / f).exists()]

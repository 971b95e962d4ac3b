"""The plotly.js bundles the HTML reports inline: two of plotly's partial bundles, pinned.

* ``"basic"`` (scatter, bar, pie; 1.2 MB), for the diagnosis report, which draws only scatter
  traces: the browser evaluates it in about half the main-thread time of the cartesian bundle
  (0.22 s against 0.47 s, measured in headless Chromium; docs/design.md, "HTML report");
* ``"cartesian"`` (bar, box, contour, heatmap, histogram, image, pie, scatter, scatterternary,
  violin; 1.5 MB), for the campaign report of ``evaluate --html``, which draws box traces.

Both against the 4.7 MB of the full bundle shipped with the ``plotly`` Python package. Each comes
from the npm registry's package :attr:`Bundle.package` at :data:`VERSION`, is kept in
``bgfdi_cli/data/plotly/`` with plotly's MIT licence (``scripts/fetch_plotly_bundle.py`` fetches
them with npm and checks them), and every page checks its sha256 against :attr:`Bundle.sha256`
before inlining it: the same bytes on every machine.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

VERSION = "4.1.1"
FOLDER = Path(__file__).resolve().parents[2] / "data" / "plotly"


@dataclass(frozen=True)
class Bundle:
    """One pinned bundle: its npm package, the file inside the package, where bgfdi keeps it."""

    package: str
    file_in_package: str
    path: Path
    sha256: str


BUNDLES = {
    "basic": Bundle("plotly.js-basic-dist-min", "package/plotly-basic.min.js", FOLDER / "plotly-basic.min.js",
                    "99784e3abfb07b142a15e521a439e6d9addceadb3f79553fd24c72774f0649ba"),
    "cartesian": Bundle("plotly.js-cartesian-dist-min", "package/plotly-cartesian.min.js",
                        FOLDER / "plotly-cartesian.min.js",
                        "79542150855a52c567260e3137095dbe2b744e6d702a5cabe67da246942fba7a"),
}


@functools.cache
def plotly_bundle(name: str = "cartesian") -> str:
    """The text of the pinned bundle ``name`` (a key of :data:`BUNDLES`), checked against its
    sha256 (a mismatch or a missing file is an installation fault: RuntimeError naming the file
    and ``scripts/fetch_plotly_bundle.py``)."""
    b = BUNDLES[name]
    try:
        data = b.path.read_bytes()
    except OSError as exc:
        raise RuntimeError(f"{b.path}: the plotly.js bundle of the HTML reports is missing ({exc.strerror}); "
                           "reinstall bgfdi or run scripts/fetch_plotly_bundle.py") from None
    digest = hashlib.sha256(data).hexdigest()
    if digest != b.sha256:
        raise RuntimeError(f"{b.path}: sha256 {digest}, expected {b.sha256} ({b.package} {VERSION}); "
                           "run scripts/fetch_plotly_bundle.py")
    return data.decode("utf-8")

"""The plotly.js bundle the HTML reports inline: plotly's partial "cartesian" bundle, pinned.

The reports draw only scatter and box traces, which plotly's cartesian bundle holds (bar, box,
contour, heatmap, histogram, image, pie, scatter, scatterternary, violin): 1.5 MB against the
4.7 MB of the full bundle shipped with the ``plotly`` Python package, so the browser parses about
a third as much script before the first figure. It comes from the npm registry's package
:data:`PACKAGE` at :data:`VERSION`, is kept in ``bgfdi_cli/data/plotly/`` with its MIT licence
(``scripts/fetch_plotly_bundle.py`` fetches it with npm and checks it), and every page checks its
sha256 against :data:`SHA256` before inlining it: the same bytes on every machine.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

PACKAGE = "plotly.js-cartesian-dist-min"
VERSION = "4.1.1"
#: the file inside the npm package, and where it is kept in bgfdi
FILE_IN_PACKAGE = "package/plotly-cartesian.min.js"
BUNDLE = Path(__file__).resolve().parents[2] / "data" / "plotly" / "plotly-cartesian.min.js"
SHA256 = "79542150855a52c567260e3137095dbe2b744e6d702a5cabe67da246942fba7a"


@functools.cache
def plotly_bundle() -> str:
    """The pinned bundle's text, checked against :data:`SHA256` (a mismatch or a missing file is
    an installation fault: RuntimeError naming the file and ``scripts/fetch_plotly_bundle.py``)."""
    try:
        data = BUNDLE.read_bytes()
    except OSError as exc:
        raise RuntimeError(f"{BUNDLE}: the plotly.js bundle of the HTML reports is missing ({exc.strerror}); "
                           "reinstall bgfdi or run scripts/fetch_plotly_bundle.py") from None
    digest = hashlib.sha256(data).hexdigest()
    if digest != SHA256:
        raise RuntimeError(f"{BUNDLE}: sha256 {digest}, expected {SHA256} ({PACKAGE} {VERSION}); "
                           "run scripts/fetch_plotly_bundle.py")
    return data.decode("utf-8")

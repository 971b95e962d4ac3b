"""Fetch the plotly.js bundle the HTML reports inline (``--check``: compare only).

Runs ``npm pack plotly.js-cartesian-dist-min@VERSION`` (the machine's npm and its registry) in a
temporary folder, takes ``plotly-cartesian.min.js`` and ``LICENSE`` out of the tarball, checks the
bundle's sha256 against the pin in ``bgfdi_cli/report/html/_bundle.py`` and writes both into
``bgfdi_cli/data/plotly/``. To move to another version: change VERSION and SHA256 there together,
run this, and look at the reports in a browser (tests/test_report_html.py, tests/test_evaluate_html.py).

    python scripts/fetch_plotly_bundle.py [--check]
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bgfdi_cli.report.html import _bundle  # noqa: E402


def fetch(work: Path) -> tuple[bytes, bytes]:
    """(bundle, licence) from the npm package."""
    cp = subprocess.run(["npm", "pack", f"{_bundle.PACKAGE}@{_bundle.VERSION}", "--silent"], cwd=work,
                        capture_output=True, text=True)
    if cp.returncode != 0:
        raise SystemExit(f"npm pack failed: {cp.stderr.strip()}")
    tgz = work / cp.stdout.strip().splitlines()[-1]
    with tarfile.open(tgz) as tar:
        files = {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}  # type: ignore[union-attr]
    return files[_bundle.FILE_IN_PACKAGE], files["package/LICENSE"]


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="bgfdi-plotly-") as tmp:
        bundle, licence = fetch(Path(tmp))
    digest = hashlib.sha256(bundle).hexdigest()
    if digest != _bundle.SHA256:
        print(f"{_bundle.PACKAGE} {_bundle.VERSION}: sha256 {digest}, pinned {_bundle.SHA256}", file=sys.stderr)
        return 1
    licence_path = _bundle.BUNDLE.with_name("LICENSE")
    if "--check" in argv:
        same = _bundle.BUNDLE.read_bytes() == bundle and licence_path.read_bytes() == licence
        print("the kept bundle is the registry's" if same else "the kept bundle differs", file=sys.stderr)
        return 0 if same else 1
    _bundle.BUNDLE.parent.mkdir(parents=True, exist_ok=True)
    _bundle.BUNDLE.write_bytes(bundle)
    licence_path.write_bytes(licence)
    print(f"wrote {_bundle.BUNDLE} ({len(bundle)} bytes, sha256 {digest}) and {licence_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

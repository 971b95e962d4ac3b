"""Fetch the plotly.js bundle the HTML reports inline (``--check``: compare only).

For each bundle of ``bgfdi_cli/report/html/_bundle.py`` (``plotly.js-basic-dist-min`` and
``plotly.js-cartesian-dist-min``) runs ``npm pack <package>@VERSION`` (the machine's npm and its
registry) in a temporary folder, takes the bundle and ``LICENSE`` out of the tarball, checks the
bundle's sha256 against its pin there and writes both into ``bgfdi_cli/data/plotly/``. To move to
another version: change VERSION and the sha256 pins there together,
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


def fetch(work: Path, b: _bundle.Bundle) -> tuple[bytes, bytes]:
    """(bundle, licence) from the npm package of ``b``."""
    cp = subprocess.run(["npm", "pack", f"{b.package}@{_bundle.VERSION}", "--silent"], cwd=work,
                        capture_output=True, text=True)
    if cp.returncode != 0:
        raise SystemExit(f"npm pack failed: {cp.stderr.strip()}")
    tgz = work / cp.stdout.strip().splitlines()[-1]
    with tarfile.open(tgz) as tar:
        files = {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}  # type: ignore[union-attr]
    return files[b.file_in_package], files["package/LICENSE"]


def main(argv: list[str]) -> int:
    status = 0
    for name, b in sorted(_bundle.BUNDLES.items()):
        with tempfile.TemporaryDirectory(prefix="bgfdi-plotly-") as tmp:
            bundle, licence = fetch(Path(tmp), b)
        digest = hashlib.sha256(bundle).hexdigest()
        if digest != b.sha256:
            print(f"{b.package} {_bundle.VERSION}: sha256 {digest}, pinned {b.sha256}", file=sys.stderr)
            status = 1
            continue
        licence_path = b.path.with_name("LICENSE")
        if "--check" in argv:
            same = b.path.read_bytes() == bundle and licence_path.read_bytes() == licence
            print(f"{name}: the kept bundle is the registry's" if same else f"{name}: the kept bundle differs",
                  file=sys.stderr)
            status = status or (0 if same else 1)
            continue
        b.path.parent.mkdir(parents=True, exist_ok=True)
        b.path.write_bytes(bundle)
        licence_path.write_bytes(licence)
        print(f"wrote {b.path} ({len(bundle)} bytes, sha256 {digest}) and {licence_path}")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The example budget of the property tests (``@pytest.mark.fuzz``): ``BGFDI_FUZZ_EXAMPLES``
examples per test when set (``make fuzz`` sets 2000), else a small default that keeps the suite fast."""

from __future__ import annotations

import os


def examples(default: int = 60) -> int:
    """Examples per property test: ``$BGFDI_FUZZ_EXAMPLES`` or ``default``."""
    raw = os.environ.get("BGFDI_FUZZ_EXAMPLES", "")
    return int(raw) if raw.strip().isdigit() and int(raw) > 0 else default

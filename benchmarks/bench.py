"""`make bench`: run every benchmarks/bench_*.py module's ``run()`` and print the ratios.

Each module defines ``run(workdir: pathlib.Path) -> list[tuple[str, float, str]]`` returning
(measurement, value, explanation). Speed is reported as ratios (e.g. diagnose time / time
pyarrow takes to read the same file), never asserted in tests.

``python benchmarks/bench.py fleet diagnose`` runs only ``bench_fleet.py`` and ``bench_diagnose.py``.
The first and last lines give the date, the machine's cores and its load average (the machine
may be shared: every module reports processor time beside wall time where it matters).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the modules share benchmarks/_timing.py


def _machine() -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return (f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: {os.cpu_count()} cores, "
            f"load average {load} (1, 5, 15 min)")


def main(names: list[str]) -> int:
    from bgfdi_cli._memory import arrow_system_pool, no_hugepage_advice, single_thread_blas

    single_thread_blas()
    arrow_system_pool()  # the process settings of the `bgfdi` command, before pyarrow is imported
    no_hugepage_advice()
    mods = sorted(p for p in HERE.glob("bench_*.py") if not names or p.stem.removeprefix("bench_") in names)
    if not mods:
        print(f"no benchmarks found{' named ' + ', '.join(names) if names else ''}", file=sys.stderr)
        return 1
    print(_machine(), flush=True)
    rows: list[tuple[str, float, str]] = []
    for path in mods:
        spec = importlib.util.spec_from_file_location(path.stem, path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        with tempfile.TemporaryDirectory(prefix="bgfdi-bench-") as tmp:
            for row in mod.run(Path(tmp)):
                rows.append(row)
                print(f"{row[0]:<55s} {row[1]:>10.3f}   {row[2]}", flush=True)
    print(_machine())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The process-wide settings the ``bgfdi`` command makes before numpy and pyarrow load
(``bgfdi_cli/_memory.py``): what a real command process ends up with, and that a user's own
choice is kept. Each case runs in a fresh interpreter (the settings only act before the imports)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

# A real command (inspect of a small CSV) runs, then the process reports what it was left with.
_PROBE = r"""
import json, os, sys
from bgfdi_cli.cli import main
code = main(["-q", "inspect", "--json", sys.argv[1]], standalone_mode=False)
import pyarrow as pa
print(json.dumps({"code": code, "blas": os.environ.get("OPENBLAS_NUM_THREADS"),
                  "pool": pa.default_memory_pool().backend_name}))
"""


def _probe(log: Path, env_extra: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS",
                         "ARROW_DEFAULT_MEMORY_POOL")}
    env.update(env_extra)
    cp = subprocess.run([sys.executable, "-c", _PROBE, str(log)], capture_output=True, text=True, env=env,
                        check=False, timeout=120)
    assert cp.returncode == 0, cp.stderr
    return json.loads(cp.stdout.strip().splitlines()[-1])


@pytest.fixture
def small_csv(tmp_path: Path) -> Path:
    from bgfdi_cli.config import CANONICAL_SIGNALS

    names = ["time"] + [s for s in CANONICAL_SIGNALS if s.rsplit("_", 1)[-1] in ("fl", "fr", "rl", "rr")]
    rows = [",".join(names)]
    for k in range(200):
        rows.append(",".join([f"{k * 1e-3:.3f}"] + ["0.5"] * (len(names) - 1)))
    p = tmp_path / "small.csv"
    p.write_text("\n".join(rows) + "\n")
    return p


def test_command_process_defaults(small_csv: Path) -> None:
    out = _probe(small_csv, {})
    assert out["code"] == 0
    assert out["blas"] == "1"  # OpenBLAS kept to one thread
    assert out["pool"] == "system"  # pyarrow on the C library's malloc


def test_user_choices_are_kept(small_csv: Path) -> None:
    out = _probe(small_csv, {"OPENBLAS_NUM_THREADS": "2", "ARROW_DEFAULT_MEMORY_POOL": "jemalloc"})
    assert out["blas"] == "2"
    assert out["pool"] in ("jemalloc", "system")  # system where pyarrow was built without jemalloc
    # OMP_NUM_THREADS set by the user: OpenBLAS follows it, bgfdi sets nothing of its own
    assert _probe(small_csv, {"OMP_NUM_THREADS": "2"})["blas"] is None
    assert _probe(small_csv, {"GOTO_NUM_THREADS": "2"})["blas"] is None


def test_no_effect_once_numpy_is_loaded() -> None:
    code = ("import os, numpy; from bgfdi_cli._memory import single_thread_blas; single_thread_blas(); "
            "print(os.environ.get('OPENBLAS_NUM_THREADS'))")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")}
    cp = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert cp.stdout.strip() == "None"

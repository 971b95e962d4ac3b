"""Identification benchmark: `bgfdi identify` on a 10-minute, 500 Hz lift log, as a ratio to the
time pyarrow takes to read the same CSV (issue 4: at most 5×), and the accuracy it reaches."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def run(workdir: Path) -> list[tuple[str, float, str]]:
    import pyarrow.csv as pacsv

    from bgfdi_cli import WHEELS
    from bgfdi_cli.config import CHAIN_KEYS, load_config
    from bgfdi_cli.identification import IdentifySettings, identify
    from bgfdi_cli.identification.synthetic import lift_run
    from bgfdi_cli.logs import read_log, write_log

    cfg = load_config()
    rng = np.random.default_rng(2024)
    true = {w: cfg.chain.from_array(cfg.chain.as_array() * (1 + rng.uniform(-0.1, 0.1, 8)))
            for w in WHEELS}
    path = workdir / "lift_10min_500Hz.csv"
    write_log(lift_run(cfg, true, duration=600.0, rate=500.0, seed=1), path)
    # warm up numba caches and the readers on a short run
    warm = workdir / "warm.csv"
    write_log(lift_run(cfg, true, duration=10.0, rate=500.0, seed=2), warm)
    identify([read_log(warm, cfg)], cfg)

    t0 = time.perf_counter()
    pacsv.read_csv(path)
    t_arrow = time.perf_counter() - t0
    t0 = time.perf_counter()
    log = read_log(path, cfg)
    t_read = time.perf_counter() - t0
    rows = [("identify: pyarrow CSV read [s]", t_arrow, "10 min, 500 Hz lift log")]
    for method in ("ls", "rls", "gradient"):
        t0 = time.perf_counter()
        res = identify([log], cfg, IdentifySettings(method=method))
        t_id = time.perf_counter() - t0
        err = max(abs(getattr(res.wheels[w].params, k) / getattr(true[w], k) - 1)
                  for w in WHEELS for k in ("L", "R", "ke", "Je", "K", "Js"))
        err_f = max(abs(getattr(res.wheels[w].params, k) / getattr(true[w], k) - 1)
                    for w in WHEELS for k in ("fe", "fs"))
        rows.append((f"identify {method}: (read_log + identify) / pyarrow read", (t_read + t_id) / t_arrow,
                     f"read_log {t_read:.2f} s + identify {t_id:.2f} s; target ≤ 5"))
        rows.append((f"identify {method}: worst rel. error L,R,ke,Je,K,Js [%]", 100 * err,
                     f"fe, fs worst {100 * err_f:.2f} %"))
    assert CHAIN_KEYS
    return rows

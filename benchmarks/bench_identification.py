"""Identification benchmark: `bgfdi identify` on a 10-minute, 500 Hz lift log, as a ratio to the
time pyarrow takes to read the same CSV (target: at most 5×), the accuracy it reaches, and what
the regressor choice buys against plain Savitzky–Golay differentiation.

The lift logs come from the package's own simulator (:mod:`bgfdi_cli.simulation`, the ``lift``
drive), each wheel's chain drawn ±10 % around the configured one (seeded).

Also, as the scale targets have it (fresh processes, processor time, best of 3):

* ``bgfdi identify`` of that 300,001-row log against a fresh process that reads it with pyarrow
  (target ≤ 2.5×), and the floor under it: a fresh process that imports the identification and
  loads its compiled kernels (numba's start-up, no log);
* ``bgfdi identify`` of a 3,000,001-row lift log (50 min at 1 kHz), identified in blocks: peak
  resident memory (target ≤ 1.5 GiB) and time."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _timing import pyarrow_read_time

# a command in a fresh interpreter: wall from before the imports, processor time of the process,
# peak memory from /proc (VmHWM: getrusage's ru_maxrss would report the forked parent)
_CHILD = r"""
import json, os, time
t0 = time.perf_counter()
{body}
cpu = sum(os.times()[:2])
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM:")][0].split()[1]
print(json.dumps({{"wall": time.perf_counter() - t0, "cpu": cpu, "rss_mib": int(hwm) / 1024}}))
"""
_IDENTIFY = "from bgfdi_cli.cli import main\nassert main({args!r}, standalone_mode=False) == 0"
_READ = ("os.environ.setdefault('ARROW_DEFAULT_MEMORY_POOL', 'system')\nimport pyarrow.csv\n"
         "pyarrow.csv.read_csv({log!r})")
# the fixed cost: the CLI's process settings, the identification's imports and kernels, no log
_KERNELS = ("from bgfdi_cli._memory import arrow_system_pool, no_hugepage_advice, single_thread_blas\n"
            "single_thread_blas(); arrow_system_pool(); no_hugepage_advice()\n"
            "from bgfdi_cli.identification import warm_up\nwarm_up('ls', road=False)")


def _fresh(body: str, repeat: int = 3) -> dict:
    """Best of ``repeat`` fresh processes by processor time (with that run's wall and memory)."""
    best: dict = {}
    for _ in range(repeat):
        cp = subprocess.run([sys.executable, "-c", _CHILD.format(body=body)], capture_output=True, text=True,
                            check=False)
        if cp.returncode != 0:
            raise RuntimeError(cp.stderr.strip()[-2000:])
        out = json.loads(cp.stdout.strip().splitlines()[-1])
        if not best or out["cpu"] < best["cpu"]:
            best = out
    return best


def _fresh_rows(log: Path, log_3m: Path, out: Path) -> list[tuple[str, float, str]]:
    """The scale targets' rows (module docstring)."""
    args = ["-q", "identify", str(log), "-o", str(out)]
    t_id, t_rd, t_k = _fresh(_IDENTIFY.format(args=args)), _fresh(_READ.format(log=str(log))), _fresh(_KERNELS)
    rows = [
        ("identify: 300k-row lift log, fresh process [s CPU]", t_id["cpu"],
         f"wall {t_id['wall']:.2f} s, peak {t_id['rss_mib']:.0f} MiB (best of 3 by processor time)"),
        ("identify: fresh process / fresh pyarrow read, CPU", t_id["cpu"] / t_rd["cpu"],
         f"pyarrow {t_rd['cpu']:.2f} s CPU, {t_rd['wall']:.2f} s wall; wall ratio "
         f"{t_id['wall'] / t_rd['wall']:.2f}; target ≤ 2.5"),
        ("identify: floor, imports + kernels, no log [s CPU]", t_k["cpu"],
         f"wall {t_k['wall']:.2f} s = {t_k['cpu'] / t_rd['cpu']:.2f} × the fresh read's CPU (numba's start-up)"),
    ]
    t_3m = _fresh(_IDENTIFY.format(args=["-q", "identify", str(log_3m), "-o", str(out)]), 1)
    rows.append(("identify: 3M-row lift log in blocks, peak memory [GiB]", t_3m["rss_mib"] / 1024,
                 f"{t_3m['cpu']:.1f} s CPU, {t_3m['wall']:.1f} s wall, one run; target ≤ 1.5"))
    return rows


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _savgol_ls(log, N: float, window: int) -> np.ndarray:
    """Θ of wheel fl by the same three regressions with Savitzky–Golay (cubic) smoothing and
    differentiation, as commonly done: smoothed signals and smoothed derivatives, not consistent."""
    from scipy.signal import savgol_filter

    dt = log.dt

    def sg(x, d):
        return savgol_filter(x, window, 3, deriv=d, delta=dt, axis=0)

    m = slice(window, -window)
    u, i, te, ts = log.voltage[:, 0], log.current[:, 0], log.motor_angle[:, 0], log.wheel_angle[:, 0]
    tw = sg(te, 0) - N * sg(ts, 0)
    A1 = np.stack([sg(i, 1), sg(i, 0), sg(te, 1)], axis=1)[m]
    L, R, ke = np.linalg.lstsq(A1, sg(u, 0)[m], rcond=None)[0]
    A2 = np.stack([sg(te, 2), sg(te, 1), tw, np.ones_like(tw)], axis=1)[m]
    r2 = np.linalg.lstsq(A2, sg(i, 0)[m], rcond=None)[0] * ke
    A3 = np.stack([sg(ts, 2), sg(ts, 1), np.ones_like(tw)], axis=1)[m]
    r3 = np.linalg.lstsq(A3, N * tw[m], rcond=None)[0] * r2[2]
    return np.array([L, R, ke, r2[0], r2[1], r2[2], r3[0], r3[1]])


def lift_log(cfg, true: dict, duration: float, rate: float, seed: int):
    """A measured lift run of the simulator (noise and encoder quantization of the configured
    sensors) of the chains ``true`` (wheel → ChainParams)."""
    import dataclasses

    from bgfdi_cli.params import ParameterSet
    from bgfdi_cli.simulation import measure, simulate

    ps = ParameterSet.from_config(cfg)
    for w, p in true.items():
        ps = ps.with_wheel(w, dataclasses.replace(ps.wheels[w], params=p))
    sim = simulate(ps, "lift", duration=duration, rate=rate, seed=seed)
    return measure(sim, cfg.sensors, seed=seed, lift=True)


def run(workdir: Path) -> list[tuple[str, float, str]]:

    from bgfdi_cli import WHEELS
    from bgfdi_cli._memory import no_hugepage_advice
    from bgfdi_cli.config import CHAIN_KEYS, load_config
    from bgfdi_cli.identification import IdentifySettings, identify
    from bgfdi_cli.logs import read_log, write_log
    from bgfdi_cli.residuals import evaluate

    no_hugepage_advice()  # as the `bgfdi` command does for its process
    cfg = load_config()
    rng = np.random.default_rng(2024)
    true = {w: cfg.chain.from_array(cfg.chain.as_array() * (1 + rng.uniform(-0.1, 0.1, 8)))
            for w in WHEELS}
    path = workdir / "lift_10min_500Hz.csv"
    write_log(lift_log(cfg, true, duration=600.0, rate=500.0, seed=1), path)
    # warm up numba caches and the readers on a short run
    warm = workdir / "warm.csv"
    write_log(lift_log(cfg, true, duration=10.0, rate=500.0, seed=2), warm)
    identify([read_log(warm, cfg)], cfg)

    t_arrow = pyarrow_read_time(path)
    t_read, log = _best(lambda: read_log(path, cfg), 2)
    rows = [("identify: pyarrow CSV read [s]", t_arrow, "10 min, 500 Hz lift log, steady state (best of 5 after 2)")]
    for method in ("ls", "rls", "gradient"):
        t_id, res = _best(lambda m=method: identify([log], cfg, IdentifySettings(method=m)), 3)
        err = max(abs(getattr(res.wheels[w].params, k) / getattr(true[w], k) - 1)
                  for w in WHEELS for k in ("L", "R", "ke", "Je", "K", "Js"))
        err_f = max(abs(getattr(res.wheels[w].params, k) / getattr(true[w], k) - 1)
                    for w in WHEELS for k in ("fe", "fs"))
        rows.append((f"identify {method}: (read_log + identify) / pyarrow read", (t_read + t_id) / t_arrow,
                     f"read_log {t_read:.2f} s + identify {t_id:.2f} s (best of 3); target ≤ 5"))
        if method == "ls":
            # the residual-engine pass identify makes to size w̄ (same log, identified parameters)
            ps = res.to_parameter_set(cfg, "bench")
            t_ev, _ = _best(lambda ps=ps: evaluate(log, ps, cfg), 3)
            rows.append(("identify ls: of which residual engine pass [s]", t_ev,
                         f"bgfdi_cli.residuals.evaluate on the same log, best of 3 "
                         f"({100 * t_ev / t_id:.0f} % of identify)"))
        rows.append((f"identify {method}: worst rel. error L,R,ke,Je,K,Js [%]", 100 * err,
                     f"fe, fs worst {100 * err_f:.2f} %"))
    # the scale targets: fresh processes on this log, and a 3M-row log in blocks
    long = workdir / "lift_50min_1kHz.csv"
    write_log(lift_log(cfg, true, duration=3000.0, rate=1000.0, seed=4), long)
    rows += _fresh_rows(path, long, workdir / "fresh.toml")
    long.unlink()
    # the regressor choice: plain Savitzky–Golay differentiation on a 1 kHz run, wheel fl
    short = lift_log(cfg, true, duration=30.0, rate=1000.0, seed=3)
    ref = true["fl"].as_array()
    for window in (11, 31, 51):
        e = _savgol_ls(short, cfg.vehicle.N, window) / ref - 1
        worst = {k: 100 * e[i] for i, k in enumerate(CHAIN_KEYS) if k in ("Je", "K", "Js")}
        rows.append((f"savgol {window}-sample derivatives: worst |error| Je,K,Js [%]",
                     max(abs(v) for v in worst.values()),
                     ", ".join(f"{k} {v:+.1f} %" for k, v in worst.items())
                     + " (bgfdi's consistent Gaussian regressors: see the rows above)"))
    return rows

"""The streamed diagnosis (diagnosis/_stream.py) against the whole-log one: the same Diagnosis."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from _support.stream_logs import gappy_csv, interrupt_at

from bgfdi_cli.config import load_config
from bgfdi_cli.diagnosis import diagnose
from bgfdi_cli.diagnosis._alarm_stream import EpisodeTracker, tolerance
from bgfdi_cli.diagnosis._alarms import episodes
from bgfdi_cli.diagnosis._stream import diagnose_blocks
from bgfdi_cli.filters import smooth_derivatives
from bgfdi_cli.logs import open_blocks, read_log
from bgfdi_cli.params import load_params

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def assert_same_diagnosis(whole, streamed) -> None:
    """Every field of two Diagnosis objects equal (arrays bit for bit, NaN = NaN)."""
    for f in dataclasses.fields(whole):
        x, y = getattr(whole, f.name), getattr(streamed, f.name)
        if isinstance(x, np.ndarray):
            assert x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype != bool), f.name
        elif f.name == "log":
            for g in ("time", "voltage", "current", "motor_angle", "wheel_angle", "valid"):
                np.testing.assert_array_equal(getattr(x, g), getattr(y, g), err_msg=g)
            assert list(x.vehicle) == list(y.vehicle) and list(x.vehicle_valid) == list(y.vehicle_valid)
            for k in x.vehicle:
                np.testing.assert_array_equal(x.vehicle[k], y.vehicle[k], err_msg=k)
            for k in x.vehicle_valid:
                np.testing.assert_array_equal(x.vehicle_valid[k], y.vehicle_valid[k], err_msg=k)
            assert (x.provenance, x.masked, x.dt, x.n) == (y.provenance, y.masked, y.dt, y.n)
        elif f.name == "fsm":
            assert (x is None) == (y is None)
            if x is not None:
                assert x.residuals == y.residuals and list(x.faults) == list(y.faults)
        else:
            assert x == y, f.name


def _both(path: Path, rows: int):
    cfg = load_config()
    params = load_params(None, cfg)
    return (diagnose(read_log(path, cfg), params, None, cfg),
            diagnose_blocks(open_blocks(path, cfg), params, None, cfg, rows=rows))


def test_streamed_diagnosis_of_a_sample_log_is_the_whole_logs() -> None:
    whole, streamed = _both(SAMPLES / "puncture_rl.csv.gz", rows=1500)
    assert whole.alarms and whole.alarms[0].candidates  # ranked on the spilled windows
    assert_same_diagnosis(whole, streamed)


def test_streamed_diagnosis_with_gaps_and_missing_values_is_the_whole_logs(tmp_path: Path) -> None:
    whole, streamed = _both(gappy_csv(tmp_path), rows=1000)
    assert whole.alarms and any(m[3] == "invalid data" for m in whole.mask_intervals)
    assert_same_diagnosis(whole, streamed)


def test_filter_origin_makes_a_block_the_whole_signals_interior() -> None:
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.normal(40.0, 3.0, 20000)) * 1e-3 + 300.0  # an unwrapped angle far from 0 [rad]
    whole = smooth_derivatives(x, 1e-3, 5e-3)
    s0, s1, k = 7001, 15000, 30
    own = smooth_derivatives(x[s0:s1], 1e-3, 5e-3, origin=float(x[0]))
    for w, b in zip(whole, own, strict=True):
        np.testing.assert_array_equal(b[k:-k], w[s0 + k:s1 - k])
    mine = smooth_derivatives(x[s0:s1], 1e-3, 5e-3)  # its own first sample: not the same bits
    assert not np.array_equal(mine[0][k:-k], whole[0][s0 + k:s1 - k])


@pytest.mark.parametrize("block", [1, 7, 64, 500])
def test_alarm_state_carried_across_blocks_gives_the_episodes(block: int) -> None:
    rng = np.random.default_rng(block)
    for _ in range(40):
        n = int(rng.integers(50, 2000))
        t = np.arange(n) * 0.01
        r = np.repeat(rng.normal(0, 1.2, n // 10 + 1), 10)[:n] + rng.normal(0, 0.3, n)
        a = np.ones(n)
        m = np.repeat(rng.random(n // 25 + 1) < 0.15, 25)[:n]
        r[rng.integers(0, n, 3)] = np.nan
        pers, hold = float(rng.choice([0, 0.05, 0.2, 0.6])), float(rng.choice([0, 0.1, 0.5]))
        tracker = EpisodeTracker(pers, hold, tolerance(t[0], t[-1]))
        for i0 in range(0, n, block):
            sl = slice(i0, i0 + block)
            tracker.feed(i0, t[sl], r[sl], a[sl], m[sl])
        assert tracker.finish() == episodes(t, r, a, m, pers, hold)


_FILES = ("alarms.csv", "alarms.parquet", "residuals.parquet", "summary.json", "report.pdf")


def _cli(log: Path, out: Path, stream: str) -> None:
    from click.testing import CliRunner

    from bgfdi_cli.cli import main

    res = CliRunner().invoke(main, ["-q", "diagnose", str(log), "-o", str(out)],
                             env={"SOURCE_DATE_EPOCH": "1700000000", "BGFDI_STREAM": stream})
    assert res.exit_code in (0, 1), res.output


@pytest.mark.slow
@pytest.mark.parametrize("which", ["puncture_rl", "gappy"])
def test_diagnose_command_streamed_writes_the_whole_log_bytes(tmp_path: Path, monkeypatch, which: str) -> None:
    """Every output file, the PDF report included, byte for byte (blocks of 2000 rows)."""
    import bgfdi_cli.diagnosis._stream as stream

    monkeypatch.setattr(stream, "BLOCK_ROWS", 2000)  # many block edges
    log = SAMPLES / "puncture_rl.csv.gz" if which == "puncture_rl" else gappy_csv(tmp_path)
    _cli(log, tmp_path / "whole", "0")
    _cli(log, tmp_path / "blocks", "1")
    for f in _FILES:
        assert (tmp_path / "whole" / f).read_bytes() == (tmp_path / "blocks" / f).read_bytes(), f


def test_residuals_parquet_in_row_groups_is_one_write_table(tmp_path: Path, monkeypatch) -> None:
    import pyarrow.parquet as pq

    import bgfdi_cli.outputs._residuals as residuals
    from bgfdi_cli.outputs import residual_table, write_residuals
    from bgfdi_cli.outputs._arrow import write_float_parquet

    d = diagnose(read_log(SAMPLES / "normal.csv.gz"), load_params(None))
    write_float_parquet(residual_table(d), tmp_path / "one.parquet", ["time"])
    write_residuals(d, tmp_path / "groups.parquet")
    assert (tmp_path / "one.parquet").read_bytes() == (tmp_path / "groups.parquet").read_bytes()
    monkeypatch.setattr(residuals, "ROW_GROUP", 4096)
    write_residuals(d, tmp_path / "small.parquet")
    f = pq.ParquetFile(tmp_path / "small.parquet")
    assert f.metadata.num_row_groups == -(-d.log.n // 4096)
    assert f.read().equals(pq.read_table(tmp_path / "one.parquet"))


@pytest.mark.parametrize("name", ["puncture_rl.csv.gz", "puncture_rl.mcap"])
def test_a_long_log_is_streamed_by_the_command(tmp_path: Path, monkeypatch, name: str) -> None:
    """A real process: above the size threshold the log is read in blocks (forced here by the
    variable), the outputs the same; the streaming path spills into the temporary folder (and
    the MCAP block reader's rows file is unlinked)."""
    import subprocess

    env = {"SOURCE_DATE_EPOCH": "1700000000", "BGFDI_STREAM": "1", "TMPDIR": str(tmp_path / "tmp"),
           "PATH": "/usr/bin:/bin"}
    (tmp_path / "tmp").mkdir()
    log = SAMPLES / name
    cp = subprocess.run([sys.executable, "-m", "bgfdi_cli", "-v", "diagnose", str(log), "-o", str(tmp_path / "s"),
                         "--no-report"], env=env, capture_output=True, text=True, check=False)
    assert cp.returncode == 1, cp.stderr  # the puncture alarms
    assert "read whole" not in cp.stderr  # in blocks indeed
    _cli(log, tmp_path / "w", "0")
    for f in _FILES[:4]:
        assert (tmp_path / "s" / f).read_bytes() == (tmp_path / "w" / f).read_bytes(), f
    assert not list((tmp_path / "tmp").iterdir())  # the spill folder removed


def test_streamed_parquet_diagnosis_is_the_whole_logs(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    src = gappy_csv(tmp_path, ".parquet")
    path = tmp_path / "groups.parquet"
    pq.write_table(pq.read_table(src), path, row_group_size=2500)
    whole, streamed = _both(path, rows=1800)
    assert streamed.log.provenance.format == "parquet"
    assert_same_diagnosis(whole, streamed)


def test_an_interrupt_between_blocks_leaves_no_spill(tmp_path: Path, monkeypatch) -> None:
    from bgfdi_cli import cancel

    checkpoint, calls = interrupt_at(3)
    monkeypatch.setattr(cancel, "checkpoint", checkpoint)
    cfg = load_config()
    with pytest.raises(KeyboardInterrupt):
        diagnose_blocks(open_blocks(SAMPLES / "normal.csv.gz", cfg), load_params(None, cfg), None, cfg,
                        rows=2000, spill_dir=str(tmp_path))
    assert calls["n"] == 3 and not list(tmp_path.iterdir())

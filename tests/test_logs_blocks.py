"""The block reader (logs/_blocks.py) against the whole-log loader on its uniform time base
(``uniform_time_base(read_log(path))``): the same rows, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _support.logs import synthetic_log
from _support.stream_logs import assert_blocks_are_the_whole_log, gappy_csv

from bgfdi_cli.logs import StreamUnsupported, open_blocks, read_log, uniform_time_base, write_log

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


def _assert_same(path: Path, rows: int, overlap: int, read_bytes: int) -> int:
    return assert_blocks_are_the_whole_log(uniform_time_base(read_log(path)), open_blocks(path, read_bytes=read_bytes),
                                           rows, overlap)


@pytest.mark.parametrize("name", ["normal.csv.gz", "speed_bias.csv.gz"])
def test_sample_logs_in_blocks_equal_the_whole_log(name: str) -> None:
    assert _assert_same(SAMPLES / name, rows=3000, overlap=400, read_bytes=1 << 16) >= 5


@pytest.mark.parametrize("suffix", [".csv", ".csv.zst"])
def test_missing_values_sparse_signals_and_gaps_equal_the_whole_log(tmp_path: Path, suffix: str) -> None:
    path = gappy_csv(tmp_path, suffix)
    whole = read_log(path)
    assert any(m.reason == "gap" for m in whole.masked) and "speed" in whole.vehicle_valid
    assert "heading" not in whole.vehicle and whole.provenance.warnings
    assert uniform_time_base(whole).n > whole.n  # the gap is resampled onto the uniform grid
    assert _assert_same(path, rows=1000, overlap=250, read_bytes=1 << 15) >= 12
    assert _assert_same(path, rows=5000, overlap=0, read_bytes=1 << 20) >= 3


def test_parquet_in_row_groups_equals_the_whole_log(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    src = gappy_csv(tmp_path, ".parquet")  # bgfdi's writer: one row group
    path = tmp_path / "groups.parquet"
    pq.write_table(pq.read_table(src), path, row_group_size=1000)  # 12 row groups
    assert pq.ParquetFile(path).metadata.num_row_groups == 12
    assert uniform_time_base(read_log(path)).provenance.format == "parquet"
    assert _assert_same(path, rows=1500, overlap=300, read_bytes=0) >= 8


def test_jittered_stamps_are_resampled_as_the_whole_log(tmp_path: Path) -> None:
    t = np.arange(6000) / 1000.0 + np.random.default_rng(1).uniform(0, 3e-4, 6000)
    path = tmp_path / "jitter.csv"
    write_log(synthetic_log(time=np.round(t, 6)), path)
    assert "jitter" in uniform_time_base(read_log(path)).provenance.notes[-1]
    assert _assert_same(path, rows=700, overlap=100, read_bytes=1 << 14) >= 9


def test_logs_read_whole_say_why(tmp_path: Path) -> None:
    (tmp_path / "a.blf").write_bytes(b"")
    with pytest.raises(StreamUnsupported, match=r"a CAN log needs a \[signals\.can\] section.*whole-log reader"):
        open_blocks(tmp_path / "a.blf")  # every format streams; this case is left to the whole-log reader
    with pytest.raises(ValueError, match="overlap"):
        next(open_blocks(SAMPLES / "normal.csv.gz").blocks(100, 200))

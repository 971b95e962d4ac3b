"""Identification of a lift run in blocks (bounded memory) against the same run identified whole.

Every number must be bit for bit the whole run's: the window sums continue from block to block,
the filters (identification's and the residual engine's) see the run's origins, the observers
carry their state, and the sustained peaks carry their last window (docs/design.md §8).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from bgfdi_cli import WHEELS
from bgfdi_cli.config import load_config
from bgfdi_cli.identification import IdentifySettings, identify, smooth_derivatives, sustained_peak
from bgfdi_cli.logs import read_log

CFG = load_config()
LIFT = Path(__file__).resolve().parents[1] / "sample_logs" / "lift_calibration.csv.gz"
@pytest.fixture(scope="module")
def lift():
    return read_log(LIFT, CFG)


def _same(a, b) -> None:
    for w in WHEELS:
        A, B = a.wheels[w], b.wheels[w]
        for f in ("params", "delta", "rel_se"):
            assert np.array_equal(getattr(A, f).as_array(), getattr(B, f).as_array()), (w, f)
        assert np.array_equal(A.window_estimates, B.window_estimates), w
        assert np.array_equal(A.window_rel_se, B.window_rel_se), w
        assert A.w_observer == B.w_observer, w
        assert A.w_residual == B.w_residual, w
        assert A.unstructured == B.unstructured, w
    for w in WHEELS:
        ta, tb = a.traces[w], b.traces[w]
        assert all(np.array_equal(x, y) for x, y in zip(ta["observer"], tb["observer"], strict=True))
        for fa, fb in zip(ta["fit"], tb["fit"], strict=True):
            assert all(np.array_equal(x, y) for x, y in zip(fa, fb, strict=True))
    assert a.notes == b.notes


@pytest.mark.parametrize("rows", [1000, 2500])
def test_blocks_equal_the_whole_run(lift, rows):
    whole = identify([lift], CFG, IdentifySettings(block_rows=0))
    blocks = identify([lift], CFG, IdentifySettings(block_rows=rows))
    _same(whole, blocks)


def test_gap_across_a_block_edge(lift):
    # invalid stretches (as the loader marks gaps) across block edges: the observers restart after
    # each, the windows skip it, and a stretch shorter than a block's overlap sits inside one
    valid = np.asarray(lift.valid, dtype=bool).copy()
    valid[1900:2150] = False
    valid[4001:4003] = False
    gap = dataclasses.replace(lift, valid=valid)
    st = IdentifySettings(persistence_s=0.0)
    _same(identify([gap], CFG, dataclasses.replace(st, block_rows=0)),
          identify([gap], CFG, dataclasses.replace(st, block_rows=1000)))


def test_recursive_methods_stay_whole(lift):
    # the recursive estimators need the run's whole trajectory: they run on the whole run whatever
    # block_rows says, with the same result
    a = identify([lift], CFG, IdentifySettings(method="rls", block_rows=0))
    b = identify([lift], CFG, IdentifySettings(method="rls", block_rows=1000))
    _same(a, b)
    for w in WHEELS:
        assert all(np.array_equal(x, y) for x, y in zip(a.traces[w]["trajectory"], b.traces[w]["trajectory"],
                                                        strict=True))


def test_lift_run_in_blocks_with_a_road_drive_whole(lift):
    road = read_log(LIFT.with_name("road_calibration.csv.gz"), CFG)
    a = identify([lift], CFG, IdentifySettings(block_rows=0), [road])
    b = identify([lift], CFG, IdentifySettings(block_rows=1000), [road])
    _same(a, b)
    for w in WHEELS:
        assert (a.wheels[w].rho, a.wheels[w].delta_rho) == (b.wheels[w].rho, b.wheels[w].delta_rho)
    assert a.speed_uncertainty == b.speed_uncertainty


def test_filter_origin_makes_a_block_the_whole_signal_bit_for_bit():
    rng = np.random.default_rng(7)
    x = 300.0 + np.cumsum(rng.normal(size=(5000, 3)), axis=0)  # large offsets, as unwrapped angles
    dt, sigma = 1e-3, 5e-3
    M = int(np.ceil(5 * sigma / dt))
    whole = smooth_derivatives(x, dt, sigma, (0, 1, 2))
    for s0, s1 in ((0, 1200), (777, 2100), (3900, 5000)):
        part = smooth_derivatives(x[s0:s1], dt, sigma, (0, 1, 2), origin=x[0])
        lo = 0 if s0 == 0 else M
        hi = s1 - s0 if s1 == 5000 else s1 - s0 - M
        for w, p in zip(whole, part, strict=True):
            assert np.array_equal(w[s0 + lo:s0 + hi], p[lo:hi])
    # without the origin the block is only equal to rounding
    part = smooth_derivatives(x[777:2100], dt, sigma, (2,))[0]
    assert not np.array_equal(whole[2][777 + M:2100 - M], part[M:-M])


@pytest.mark.parametrize("window", [1, 2, 7, 40])
def test_running_peak_equals_the_whole_signal(window):
    from bgfdi_cli.identification._peaks import RunningPeak

    rng = np.random.default_rng(11)
    x = rng.normal(size=(500, 4))
    x[rng.random((500, 4)) < 0.05] = -np.inf
    ref = sustained_peak(x, window)
    for sizes in ((500,), (1, 3, 496), (17,) * 29 + (7,)):
        rp = RunningPeak(4, window)
        k = 0
        for m in sizes:
            rp.add(x[k:k + m])
            k += m
        assert np.array_equal(rp.peak(), ref), sizes


def test_lift_run_from_the_block_reader(lift):
    from bgfdi_cli.identification import BlockedRun, open_lift_run

    run = open_lift_run(LIFT, CFG, min_rows=1000)  # the shipped run is 6001 rows
    assert isinstance(run, BlockedRun)
    assert run.n == lift.n and np.array_equal(run.time, lift.time)
    whole = identify([lift], CFG, IdentifySettings(block_rows=0))
    _same(whole, identify([run], CFG, IdentifySettings(block_rows=1000)))
    assert whole.sources == identify([run], CFG, IdentifySettings(block_rows=2000)).sources
    # short, or a method that needs the run in memory: read whole
    assert not isinstance(open_lift_run(LIFT, CFG), BlockedRun)
    assert not isinstance(open_lift_run(LIFT, CFG, "rls", min_rows=1000), BlockedRun)


def test_block_reader_giving_up_part_way_falls_back_to_the_whole_log(lift, monkeypatch):
    from bgfdi_cli.identification import open_lift_run
    from bgfdi_cli.logs import BlockedLog, StreamUnsupported

    blocks = BlockedLog.blocks

    def gives_up(self, rows, overlap=0):
        for k, blk in enumerate(blocks(self, rows, overlap)):
            if k == 2:
                raise StreamUnsupported("a row the block reader does not take")
            yield blk

    monkeypatch.setattr(BlockedLog, "blocks", gives_up)
    run = open_lift_run(LIFT, CFG, min_rows=1000)
    _same(identify([lift], CFG, IdentifySettings(block_rows=0)), identify([run], CFG, IdentifySettings(block_rows=1000)))

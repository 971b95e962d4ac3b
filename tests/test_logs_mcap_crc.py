"""MCAP CRCs: a chunk whose records do not match its CRC-32 is named (byte offset) and skipped,
the data section's CRC is checked, the rest of the file is read (files by mcap's Writer)."""

from __future__ import annotations

import random

import numpy as np
import pytest
from _support.logs import synthetic_log
from _support.mcap_oracle import write_with_mcap_writer
from _support.ros2 import message, typestore, write_mcap
from mcap.reader import make_reader

from bgfdi_cli.logs import read_log
from bgfdi_cli.logs.mcap.canonical import T0_NS
from bgfdi_cli.logs.mcap.reader import read_mcap_raw


def _chunks(path):
    with open(path, "rb") as fh:
        return sorted(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def _flip_digit(path, chunk, out):
    """One digit of a payload in the middle of ``chunk`` changed (the JSON still parses)."""
    raw = bytearray(path.read_bytes())
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    j = next(i for i in range(mid, mid + 400) if chr(raw[i]).isdigit() and chr(raw[i + 1]).isdigit())
    raw[j] = ord("7") if raw[j] != ord("7") else ord("3")
    out.write_bytes(bytes(raw))


@pytest.mark.parametrize("indexed", [True, False])
def test_a_chunk_with_a_flipped_byte_is_named_and_skipped(tmp_path, indexed):
    from mcap.writer import IndexType

    log = synthetic_log(n=1200, seed=12)
    p = tmp_path / "a.mcap"
    opts = {"enable_data_crcs": True}
    if not indexed:
        opts["index_types"] = IndexType.NONE  # no chunk index: the sequential read
    write_with_mcap_writer(log, str(p), compression="none", chunk_size=20_000, **opts)
    chunks = _chunks(p) if indexed else None
    if indexed:
        victim = chunks[len(chunks) // 2]
        offset = victim.chunk_start_offset
    else:
        with open(p, "rb") as fh:  # the chunk records' offsets, from mcap's stream reader
            from mcap.records import Chunk
            from mcap.stream_reader import StreamReader

            victims = []
            for rec in StreamReader(fh, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    end = fh.tell()
                    victims.append((end, rec))
        end, rec = victims[len(victims) // 2]
        size = 8 * 3 + 4 + 4 + len(rec.compression) + 8 + len(rec.data)
        offset = end - 9 - size

        class _C:  # the fields _flip_digit and the checks below use
            chunk_start_offset, chunk_length = offset, 9 + size
            message_start_time, message_end_time = rec.message_start_time, rec.message_end_time

        victim = _C
    bad = tmp_path / "bad.mcap"
    _flip_digit(p, victim, bad)
    back = read_log(bad)
    warns = back.provenance.warnings
    assert any(f"damaged chunk skipped (at byte {offset}: CRC mismatch" in w for w in warns), warns
    assert any("data section CRC mismatch" in w for w in warns), warns
    t_lo, t_hi = (victim.message_start_time - T0_NS) / 1e9, (victim.message_end_time - T0_NS) / 1e9
    assert not np.any((back.time > t_lo + 1e-9) & (back.time < t_hi - 1e-9))
    kept = np.round(back.time * 1000).astype(int)
    assert kept.size > 0.6 * log.n and back.time[-1] > t_hi
    ok = back.valid  # samples at the hole's edges may lack one topic's message (masked "nan …")
    assert ok.mean() > 0.99
    np.testing.assert_array_equal(back.current[ok], log.current[kept][ok])
    # the undamaged file: no warning
    assert not read_log(p).provenance.warnings


def test_a_flipped_byte_in_a_cdr_chunk(tmp_path):
    ts = typestore()
    name = "sensor_msgs/msg/JointState"
    rng = np.random.default_rng(4)
    msgs = [(0, T0_NS + k * 1_000_000, bytes(ts.serialize_cdr(message(ts, name, rng, random.Random(0)), name)))
            for k in range(600)]
    p = tmp_path / "js.mcap"
    write_mcap(p, ts, [("/js", name)], msgs, chunk_size=8_000, compression="none")
    victim = _chunks(p)[2]
    raw = bytearray(p.read_bytes())
    raw[victim.chunk_start_offset + victim.chunk_length - 20] ^= 0x40  # a byte of the last payload
    (tmp_path / "bad.mcap").write_bytes(bytes(raw))
    got = read_mcap_raw(str(tmp_path / "bad.mcap"), {"p": ("/js", "header.stamp.nanosec")}, "")
    assert any(f"at byte {victim.chunk_start_offset}: CRC mismatch" in w for w in got.warnings), got.warnings
    (src,) = got.sources
    assert 0 < src.time.size < 600

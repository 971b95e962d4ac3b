"""Vectorised decoding of DBC signals from many CAN frames at once (docs/design.md §1.8).

The frames of one message are a (m, L) uint8 matrix; each signal's bit field is taken from its
DBC start bit, length, byte order and sign with numpy (Intel: LSB-first bit numbering from the
start bit; Motorola: the start bit is the MSB, bits counted MSB-first across the bytes, as the
DBC file format and cantools define them), then ``physical = raw·scale + offset``. IEEE floats
(``SIG_VALTYPE_``) are reinterpreted from their 32/64 bits. The reader checks these values
against cantools' own decode of the first and last frame of every message.
"""

from __future__ import annotations

import numpy as np


def _bits(data: np.ndarray, order: str) -> np.ndarray:
    """(m, 8·L) bits of every frame: ``little`` LSB-first per byte, ``big`` MSB-first per byte."""
    return np.unpackbits(data, axis=1, bitorder=order)


def raw_values(data: np.ndarray, start: int, length: int, byte_order: str, signed: bool) -> np.ndarray:
    """The raw integer field (m,) of every frame, as uint64 (two's complement applied when
    ``signed``: then the int64 view is the value). ``data`` is (m, L) uint8."""
    if length < 1 or length > 64:
        raise ValueError(f"signal length {length} bits outside 1..64")
    if byte_order == "little_endian":
        bits = _bits(data, "little")[:, start:start + length]  # LSB first
        weights = np.uint64(1) << np.arange(length, dtype=np.uint64)
    else:
        j0 = (start // 8) * 8 + (7 - start % 8)  # the MSB's index in MSB-first numbering
        bits = _bits(data, "big")[:, j0:j0 + length]  # MSB first
        weights = np.uint64(1) << np.arange(length - 1, -1, -1, dtype=np.uint64)
    if bits.shape[1] != length:
        raise ValueError(f"bit field {start}+{length} beyond the frame's {8 * data.shape[1]} bits")
    raw = (bits.astype(np.uint64) * weights).sum(axis=1, dtype=np.uint64)
    if signed and length < 64:
        sign = np.uint64(1) << np.uint64(length - 1)
        raw = np.where(raw & sign, raw | ~((np.uint64(1) << np.uint64(length)) - np.uint64(1)), raw)
    return raw


def physical(data: np.ndarray, sig: object) -> np.ndarray:
    """Physical values (m,) float64 of a cantools ``Signal`` in every frame of ``data``."""
    raw = raw_values(data, sig.start, sig.length, sig.byte_order, bool(sig.is_signed))
    if getattr(sig, "is_float", False):
        v = (raw.astype(np.uint32).view(np.float32).astype(np.float64) if sig.length == 32
             else raw.view(np.float64))
    elif sig.is_signed:
        v = raw.view(np.int64).astype(np.float64)
    else:
        v = raw.astype(np.float64)
    scale, offset = float(sig.scale), float(sig.offset)
    return v * scale + offset if (scale != 1.0 or offset != 0.0) else v

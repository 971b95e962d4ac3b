"""A long CSV log made of copies of a shorter one, end to end (benchmarks of long logs)."""

from __future__ import annotations

from pathlib import Path


def tile_csv(src: Path, dst: Path, copies: int, gear_ratio: float) -> int:
    """``copies`` copies of the CSV log ``src`` one after the other in ``dst``; returns the rows.

    Each copy's time continues the last one's by one period and its wheel angles continue from
    the last one's end; its motor angles move by ``gear_ratio`` N times as much, so each copy
    keeps its own shaft twist θe − N·θs (an offset carried into the next copy would read as a
    twist of the shaft for the whole copy). At a join the drive's end state jumps to its start
    state (for a drive that ends at speed: a short alarm there). Written by pyarrow's CSV writer.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    table = pacsv.read_csv(src)
    span, step = tile_steps(table, gear_ratio)
    angles = list(step)
    base = {c: table.column(c).to_numpy() for c in ["time", *angles]}
    with pacsv.CSVWriter(dst, table.schema) as writer:
        for k in range(copies):
            cols = {"time": base["time"] + k * span, **{c: base[c] + k * step[c] for c in angles}}
            tk = table
            for c, v in cols.items():
                tk = tk.set_column(tk.schema.get_field_index(c), c, pa.array(v))
            writer.write_table(tk)
    return copies * table.num_rows


def tile_steps(table: object, gear_ratio: float) -> tuple[float, dict[str, float]]:
    """(how far each copy's time moves [s], angle column → how far each copy's values move) for
    copies of the log ``table`` (a pyarrow Table of the canonical columns), as :func:`tile_csv`."""
    import numpy as np

    t = table.column("time").to_numpy()  # type: ignore[attr-defined]
    period = float(np.median(np.diff(t)))
    span = float(t[-1] - t[0]) + period
    names = table.column_names  # type: ignore[attr-defined]
    step = {}
    for c in names:
        if c.startswith("wheel_angle_"):
            v = table.column(c).to_numpy()  # type: ignore[attr-defined]
            step[c] = float(v[-1] - v[0]) + float(v[-1] - v[-2])
    for c in names:
        if c.startswith("motor_angle_"):
            step[c] = gear_ratio * step["wheel_angle_" + c.removeprefix("motor_angle_")]
    return span, step

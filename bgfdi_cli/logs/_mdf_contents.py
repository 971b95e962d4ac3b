"""What an MDF file (``.mf4``, ``.mdf``, ``.dat``) holds, read without a signal map: its channel
groups with their channels (name, unit), sample count and rate from the master time.

A content reader of :data:`bgfdi_cli.logs._describe.CONTENT_READERS` (``bgfdi inspect`` lists it
when ``[signals.mdf]`` does not fit; ``bgfdi config init`` drafts the map from the channel names).
Only the block headers and each group's master channel are read, not the channels' samples.
"""

from __future__ import annotations

import numpy as np

from bgfdi_cli.errors import LogError
from bgfdi_cli.logs._describe import FileContents, Stream
from bgfdi_cli.logs._mdf import _open, _quiet
from bgfdi_cli.logs._text import one_line


def _rate(t: np.ndarray) -> float | None:
    """Samples per second of a master time: (n − 1) / span; None with fewer than two samples."""
    t = np.asarray(t, dtype=np.float64)
    if t.shape[0] < 2 or not np.isfinite(t[0]) or not np.isfinite(t[-1]) or t[-1] <= t[0]:
        return None
    return float(round((t.shape[0] - 1) / float(t[-1] - t[0]), 3))


def _unit(ch: object) -> str:
    unit = getattr(ch, "unit", "") or ""
    if not unit:
        conv = getattr(ch, "conversion", None)
        unit = getattr(conv, "unit", "") or ""
    return str(unit).strip()


def mdf_contents(path: str) -> FileContents:
    """The channel groups of an MDF file: ``group N`` (its comment as the schema), its channels'
    names (``fields``) and units (``units``, "" for none), sample count and rate."""
    fmt = path.rsplit(".", 1)[-1].lower()
    streams: list[Stream] = []
    with _quiet():
        mdf = _open(path)
        try:
            for g, grp in enumerate(mdf.groups):
                master = mdf.masters_db.get(g)
                names: list[str] = []
                units: list[str] = []
                for i, ch in enumerate(grp.channels):
                    if i == master or not ch.name:
                        continue
                    names.append(ch.name)
                    units.append(_unit(ch))
                count = int(grp.channel_group.cycles_nr)
                try:
                    rate = _rate(mdf.get_master(g)) if count > 1 else None
                except Exception as exc:  # noqa: BLE001 - asammdf raises many kinds on a damaged group
                    raise LogError(f"cannot read the master time of channel group {g}: {one_line(exc)}",
                                   path) from None
                comment = str(getattr(grp.channel_group, "comment", "") or "").strip()
                streams.append(Stream(name=f"group {g}", fields=tuple(names), schema=comment,
                                      count=count, rate_hz=rate, units=tuple(units)))
        finally:
            mdf.close()
    return FileContents(path=path, format=fmt, section="mdf", streams=tuple(streams))

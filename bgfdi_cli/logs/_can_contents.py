"""What a CAN log (``.blf``, ``.asc``, ``.trc``) holds, read without a signal map: the messages
seen (arbitration id, bus channel, frame count, rate) and, with a DBC, their names and their
signals with units.

A content reader of :data:`bgfdi_cli.logs._describe.CONTENT_READERS` (``bgfdi inspect`` lists it
when ``[signals.can]`` does not fit; ``bgfdi config init`` drafts the map from the DBC's signal
names). The frames are read once with python-can; their payloads are not decoded. A log cut
short, and python-can's own warnings, are said in the note.
"""

from __future__ import annotations

from bgfdi_cli.logs._can import _load_dbc
from bgfdi_cli.logs._canframes import CanFrames
from bgfdi_cli.logs._describe import FileContents, Stream

#: the note of a CAN log listed without a DBC
NO_DBC = ("no DBC: the messages are listed by arbitration id only; a DBC is needed to name them and "
          "their signals (give [signals.can] dbc = \"…\" in a configuration, --config)")


def _frames(reader: CanFrames) -> dict[tuple[int, bool, str], tuple[int, float, float]]:
    """(arbitration id, extended, channel) → (frame count, first, last timestamp) of the data frames."""
    out: dict[tuple[int, bool, str], tuple[int, float, float]] = {}
    for msg in reader:
        key = (int(msg.arbitration_id), bool(msg.is_extended_id),
               "" if msg.channel is None else str(msg.channel))
        n, t0, t1 = out.get(key, (0, msg.timestamp, msg.timestamp))
        out[key] = (n + 1, min(t0, msg.timestamp), max(t1, msg.timestamp))
    return out


def can_contents(path: str, dbc: str | None = None) -> FileContents:
    """The messages of a CAN log, by arbitration id then channel. With ``dbc`` (a DBC file), each
    message the DBC knows is named (``INV_FL_STATUS``) and lists its signals with units; a message
    it does not know, and every message without a DBC, is ``0x123`` with no fields, its schema
    saying why. ``rate_hz`` is (frames − 1) / time from the first frame to the last."""
    fmt = path.rsplit(".", 1)[-1].lower()
    db = _load_dbc(dbc, path) if dbc is not None else None
    reader = CanFrames(path)
    frames = _frames(reader)
    channels = {c for _, _, c in frames}
    streams = []
    for (fid, ext, chan), (n, t0, t1) in sorted(frames.items()):
        hex_id = f"0x{fid:08X}" if ext else f"0x{fid:03X}"
        msg = None
        if db is not None:
            try:
                msg = db.get_message_by_frame_id(fid)
            except KeyError:
                msg = None
        where = f" [{chan}]" if len(channels) > 1 and chan else ""
        rate = float(round((n - 1) / (t1 - t0), 3)) if n > 1 and t1 > t0 else None
        if msg is None:
            schema = "not in the DBC" if db is not None else "no DBC"
            streams.append(Stream(name=hex_id + where, fields=(), schema=schema, count=n, rate_hz=rate))
        else:
            sigs = tuple(s.name for s in msg.signals)
            units = tuple(str(s.unit or "").strip() for s in msg.signals)
            streams.append(Stream(name=msg.name, fields=sigs, schema=f"id {hex_id}{where}", count=n,
                                  rate_hz=rate, units=units))
    said = reader.warnings(None)  # the cut and python-can's warnings, beside the listing
    note = "; ".join(([] if db is not None else [NO_DBC]) + said)
    return FileContents(path=path, format=fmt, section="can", streams=tuple(streams), note=note)

"""The first pass of the block reader (:mod:`._blocks`): from the time column and the places of
the missing values, what :func:`~bgfdi_cli.logs._assemble.assemble` and
:func:`~bgfdi_cli.logs.uniform_time_base` decide for the whole log — fills, ``valid``, masked
intervals, notes, the uniform grid — by the same rules (reusing the loader's ``_missing``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from bgfdi_cli import cancel
from bgfdi_cli._spill import trim_heap
from bgfdi_cli.config import VEHICLE_SIGNALS, ProcessingConfig
from bgfdi_cli.logs._assemble import _missing, mask_missing
from bgfdi_cli.logs._formats import REQUIRED_SIGNALS
from bgfdi_cli.logs._types import MaskedInterval, Provenance

if TYPE_CHECKING:
    from bgfdi_cli.logs._blocks import BlockedLog

_B = TypeVar("_B", bound="BlockedLog")


class StreamUnsupported(Exception):
    """The log cannot be read in blocks (the reason is the message): read it whole."""


@dataclass
class _Fill:
    """How one signal's missing samples are filled (the loader's ``_missing``)."""

    sparse: bool  # interpolated in time between its own samples (else in index)
    nonfinite: np.ndarray  # (n,) bool: the samples to fill
    bad: np.ndarray  # (n,) bool: the samples the loader marks invalid
    at: np.ndarray  # anchors: index (dense) or time (sparse) of finite samples next to missing ones
    values: np.ndarray
    slopes: bool  # the whole-log np.interp tabulated its slopes (see _interp)


@dataclass(frozen=True)
class Plan:
    """What the first pass decided (see :func:`assemble_plan`)."""

    columns: dict[str, str]  # canonical signal → CSV column, the signals kept
    fills: dict[str, _Fill]
    valid: np.ndarray  # (n,) bool on the source time base
    vehicle_bad: dict[str, np.ndarray]  # vehicle signal → (n,) bool, where it is invalid
    vehicle: tuple[str, ...]
    masked: tuple[MaskedInterval, ...]
    provenance: Provenance
    grid: _Grid | None


def assemble_plan(path: str, fmt: str, wanted: dict[str, str], t: np.ndarray,
                  nonfinite: dict[str, list], count: dict[str, int], anchors: dict[str, list],
                  raw: object, proc: ProcessingConfig, sha256: str) -> Plan:
    """Steps 3 and 4 of :func:`~bgfdi_cli.logs._assemble.assemble` on the masks of pass 1.

    ``raw``: a :class:`~bgfdi_cli.logs._assemble.RawLog` whose sources carry their full time
    stamps and the names of their signals (no values); its notes (the reader's and step 2's),
    warnings, metadata and ``start_ns`` go to the provenance."""
    from bgfdi_cli.logs import _with_epoch
    from bgfdi_cli.logs._assemble import source_infos

    n = t.shape[0]
    period = float(np.median(np.diff(t)))
    notes = list(raw.notes)  # type: ignore[attr-defined]
    warnings: list[str] = list(raw.warnings)  # type: ignore[attr-defined]
    fills: dict[str, _Fill] = {}

    def fill_of(s: str) -> tuple[np.ndarray, np.ndarray, float | None]:
        """(non-finite (n,), bad (n,), sparse rate) of signal s, by the loader's own rule."""
        nf = _mask(nonfinite[s], n)
        fake = np.where(nf, np.nan, 0.0)
        _, bad, rate = _missing(t, fake, period, proc.gap_periods)
        at = np.concatenate([a for a, _ in anchors[s]])
        vals = np.concatenate([v for _, v in anchors[s]])
        ok = np.isfinite(vals)
        at, vals = at[ok], vals[ok]
        if int(np.count_nonzero(~nf)) < 2:
            raise StreamUnsupported(f"{s} has fewer than two finite samples")
        nfin = n - int(np.count_nonzero(nf))
        # the loader's np.interp: over all t (sparse), or at the missing samples (dense)
        slopes = nfin <= n if rate is not None else nfin <= n - nfin
        fills[s] = _Fill(rate is not None, nf, bad, t[at] if rate is not None else at.astype(float), vals,
                         slopes)
        return nf, bad, rate

    def judge(s: str) -> tuple[np.ndarray | None, float | None] | None:
        if s in VEHICLE_SIGNALS and count[s] == n:
            return None
        if count[s] == 0:
            return None, None
        _, bad, rate = fill_of(s)
        return bad, rate

    mk = mask_missing(t, period, proc, path, judge, [s for s in VEHICLE_SIGNALS if s in count])
    valid, vehicle, masked = mk.valid, mk.vehicle, mk.masked
    notes += mk.notes
    warnings += mk.warnings
    sources = raw.sources  # type: ignore[attr-defined]
    owner: dict[str, object] = {}
    for src in sources:
        for sig in src.signals:
            owner.setdefault(sig, src)
    infos = source_infos(sources, owner, {*REQUIRED_SIGNALS, *vehicle})  # type: ignore[arg-type]
    prov = Provenance(path=path, sha256=sha256, format=fmt, sources=infos, notes=tuple(notes),
                      warnings=tuple(warnings), metadata=dict(raw.metadata),  # type: ignore[attr-defined]
                      start_ns=raw.start_ns)  # type: ignore[attr-defined]
    prov = _with_epoch(_ProvOnly(prov)).provenance  # type: ignore[arg-type]
    vbad = mk.vehicle_bad
    grid = _uniform_grid(t, valid, vbad, prov)
    columns = {s: c for s, c in wanted.items() if s in REQUIRED_SIGNALS or s in vehicle}
    return Plan(columns, fills, valid, vbad, tuple(vehicle), tuple(masked), prov, grid)


@dataclass
class _Grid:
    """The uniform time base of :func:`~bgfdi_cli.logs.uniform_time_base` (for stamps that jitter
    or step over missing periods): output sample u lies in (t[hi[u] − 1], t[hi[u]]]."""

    time: np.ndarray  # (m,) t0 + k·dt
    hi: np.ndarray  # (m,) int
    valid: np.ndarray  # (m,) bool
    vehicle_valid: dict[str, np.ndarray]  # resampled vehicle_valid, each (m,) bool
    provenance: Provenance  # with the resampling note


def _uniform_grid(t: np.ndarray, valid: np.ndarray, vbad: dict[str, np.ndarray],
                  prov: Provenance) -> _Grid | None:
    """The loader's resampling onto a uniform grid (logs/_uniform.py), or None when not needed."""
    from bgfdi_cli.logs._uniform import grid_valid, uniform_grid

    if t.shape[0] < 3:
        return None
    dt = float(np.median(np.diff(t)))
    grid = uniform_grid(t, dt)  # on the time column only, as uniform_time_base does on the log
    if grid is None:
        return None
    tu, hi, note = grid
    vv = {s: ~b[hi] & ~b[hi - 1] for s, b in vbad.items()}
    return _Grid(tu, hi, grid_valid(t, hi, dt, valid), vv, dataclasses.replace(prov, notes=(*prov.notes, note)))


def _mask(chunks: list, n: int) -> np.ndarray:
    """The per-batch non-finite masks ((rows, mask or None when all finite)) as one (n,) bool array."""
    out = np.zeros(n, dtype=bool)
    i = 0
    for m, c in chunks:
        if c is not None:
            out[i:i + m] = c
        i += m
    return out


@dataclass(frozen=True)
class _ProvOnly:
    provenance: Provenance


def _pass1(path: str, fmt: str, header: list[str], wanted: Mapping[str, object], scaling: Mapping,
           read_bytes: int, tparts: list | None = None,
           batches: Iterable[dict[str, np.ndarray]] | None = None,
           ) -> tuple[list[np.ndarray], dict[str, list], dict[str, int], dict[str, list], int]:
    """Pass 1 (:mod:`._blocks`' docstring): the time column per batch, and per signal its non-finite
    samples per batch, their count and the anchors of the fill; and the number of rows.
    ``batches``: the rows on the time base, when not the file's (:func:`_batches`)."""
    times: list[np.ndarray] = []
    nonfinite: dict[str, list] = {s: [] for s in wanted if s != "time"}
    count = dict.fromkeys(nonfinite, 0)
    anchors: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in nonfinite}
    i0 = 0
    prev_bad: dict[str, bool] = dict.fromkeys(nonfinite, False)
    if batches is None:
        from bgfdi_cli.logs._blocks import _batches

        batches = _batches(path, fmt, header, wanted, scaling, read_bytes, tparts)  # type: ignore[arg-type]
    for cols in batches:
        cancel.checkpoint()  # Ctrl-C stops a long first pass between batches
        m = next(iter(cols.values())).shape[0]
        if "time" in cols:
            times.append(cols["time"])
        for s in nonfinite:
            fin = np.isfinite(cols[s])
            nb = m - int(np.count_nonzero(fin))
            nonfinite[s].append((m, None if nb == 0 else ~fin))
            count[s] += nb
            if nb == 0 and not prev_bad[s]:
                anchors[s].append((np.array([i0, i0 + m - 1]), cols[s][[0, m - 1]]))
                continue
            # finite samples next to a missing one (and each batch's ends): the fill's brackets
            near = np.zeros(m, dtype=bool)
            near[:-1] |= ~fin[1:]
            near[1:] |= ~fin[:-1]
            near[[0, m - 1]] = True
            if prev_bad[s]:
                near[0] = True
            idx = np.flatnonzero(near & fin)
            anchors[s].append((i0 + idx, cols[s][idx]))
            prev_bad[s] = not fin[-1]
        i0 += m
        del cols
        trim_heap()
    return times, nonfinite, count, anchors, i0


def with_digest(path: str, plan: Callable[[], _B]) -> _B:
    """``plan()`` (a first pass over the file ``path``) with the file's sha256 computed on a
    thread meanwhile (hashlib releases the GIL, as in ``read_log``), set into the plan's
    provenance; a file that cannot be read is a LogError."""
    from concurrent.futures import ThreadPoolExecutor

    from bgfdi_cli._atomic import sha256_file
    from bgfdi_cli.errors import LogError

    with ThreadPoolExecutor(max_workers=1) as pool:
        digest = pool.submit(sha256_file, path)
        blocked = plan()
        try:
            sha256 = digest.result()
        except OSError as exc:
            raise LogError(f"cannot read: {exc.strerror}", path) from None
    blocked.provenance = dataclasses.replace(blocked.provenance, sha256=sha256)
    return blocked

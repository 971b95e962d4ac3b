"""Ground truth: which fault is active when, beside a simulated or injected log.

For a log ``runs/r1.csv.gz`` the ground truth is ``runs/r1.truth.json``. The file is written by
``bgfdi simulate`` and ``bgfdi inject`` (the documents of :func:`bgfdi_cli.scenario.ground_truth`
and :func:`bgfdi_cli.simulation.truth_document`, written by :func:`write_truth`); it is read in
one place, :meth:`GroundTruth.from_dict` (through :func:`read_ground_truth`), into the typed
record :class:`GroundTruth`, which checks every key and type and names the file and the key of a
bad one. :meth:`GroundTruth.to_json` gives the document back as it was read (``summary.json``
embeds it).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bgfdi_cli._atomic import atomic_open
from bgfdi_cli.errors import LogError

_LOG_SUFFIXES = (".csv.gz", ".csv.zst", ".csv", ".mcap")

__all__ = [
    "GroundTruth",
    "Magnitude",
    "TruthFault",
    "log_stem",
    "read_ground_truth",
    "read_truth",
    "truth_path",
    "write_truth",
]


def log_stem(path: str | Path) -> str:
    """File name of a log without its format suffix (``r1.csv.gz`` → ``r1``)."""
    name = Path(path).name
    for suf in _LOG_SUFFIXES:
        if name.lower().endswith(suf):
            return name[: -len(suf)]
    return Path(name).stem


def truth_path(log_path: str | Path) -> Path:
    """Where the ground truth of ``log_path`` lives."""
    p = Path(log_path)
    return p.with_name(log_stem(p) + ".truth.json")


# ----------------------------------------------------------------------------------------------
# the typed record


@dataclass(frozen=True)
class Magnitude:
    """A fault's magnitude over time as breakpoints: linear interpolation between consecutive
    points gives it exactly (a jump is two points at the same time).

    time : shape (m,) [s], non-decreasing; value : shape (m,), in the fault's ``unit``.
    """

    time: tuple[float, ...]
    value: tuple[float, ...]


@dataclass(frozen=True)
class TruthFault:
    """One fault of the ground truth.

    name : the fault as the fault signature matrix names it (``R_rl``, ``current_fr``, ``speed``)
    target : the parameter, ``Fx`` or sensor it changes; wheel : ``fl fr rl rr``, None for the
        vehicle-level sensors
    kind : sensor fault kind (``bias`` … ``dropout``), None for parameter and force faults
    profile : ``step``, ``ramp`` or ``intermittent``
    onset_s, end_s : the fault is active from ``onset_s`` until ``end_s`` [s] (None: to the end)
    in_log : some of it falls inside the log's time span
    unit : unit of the magnitude
    active : the intervals ``(on_s, off_s)`` inside the log it is active in (``off_s`` None:
        still active at the log's end)
    magnitude : the change over the log's span
    fields : the fault as the scenario gave it (``target``, ``wheel``, ``profile``, ``start`` and
        the profile's parameters: ``value``, ``rate``, ``max``, ``period``, ``duty`` …)
    """

    name: str
    target: str
    wheel: str | None
    kind: str | None
    profile: str
    onset_s: float
    end_s: float | None
    in_log: bool
    unit: str
    active: tuple[tuple[float, float | None], ...]
    magnitude: Magnitude
    fields: Mapping[str, Any]

    def to_json(self) -> dict[str, Any]:
        """The fault as the ground-truth file has it."""
        return {
            "name": self.name, "target": self.target, "wheel": self.wheel, "kind": self.kind,
            "profile": self.profile, "onset_s": self.onset_s, "end_s": self.end_s, "in_log": self.in_log,
            "fields": dict(self.fields), "unit": self.unit, "active": [list(iv) for iv in self.active],
            "magnitude": {"time": list(self.magnitude.time), "value": list(self.magnitude.value)},
        }


@dataclass(frozen=True)
class GroundTruth:
    """The ground truth of one log (``<stem>.truth.json``).

    scenario, description : the scenario's name and what it should show
    source : ``"simulated"`` or ``"injected"``
    log_span_s : first and last sample time of the log [s]
    faults : the scenario's faults, as written (in the scenario's order)
    onsets_s : fault name → onset [s]
    simulation : how a simulated log was made (tool, drive, profile, controller, seed, rate_hz,
        duration_s, config, scenario_file, params_file), None for an injected one
    injection : how an injected log was made (source_log, source_sha256, seed, params, replay,
        tool), None for a simulated one
    true_parameters : wheel → parameter → healthy value of the simulated plant, None when not
        simulated
    road : the road segments of a simulated field drive, each as in the scenario with its
        Burckhardt set ``c`` and the time intervals ``active`` it was in force; None without
    """

    scenario: str
    description: str
    source: str
    log_span_s: tuple[float, float]
    faults: tuple[TruthFault, ...]
    onsets_s: Mapping[str, float]
    simulation: Mapping[str, Any] | None = None
    injection: Mapping[str, Any] | None = None
    true_parameters: Mapping[str, Mapping[str, float]] | None = None
    road: tuple[Mapping[str, Any], ...] | None = None

    @classmethod
    def from_dict(cls, doc: Any, path: str | Path | None = None) -> GroundTruth:
        """The record of a ground-truth document (as the writers build it, or as read from JSON).

        Raises :class:`LogError` naming ``path`` and the key for a missing or unknown key or a
        value of the wrong type. Numbers are kept as given (an int stays an int), so
        :meth:`to_json` gives the document back.
        """
        return _Reader(path).truth(doc)

    def to_json(self) -> dict[str, Any]:
        """The document, JSON-able, equal to the one read (the keys of ``<stem>.truth.json``)."""
        doc: dict[str, Any] = {
            "scenario": self.scenario, "description": self.description, "source": self.source,
            "log_span_s": list(self.log_span_s), "faults": [f.to_json() for f in self.faults],
            "onsets_s": dict(self.onsets_s),
        }
        for key in ("simulation", "injection"):
            block = getattr(self, key)
            if block is not None:
                doc[key] = dict(block)
        if self.true_parameters is not None:
            doc["true_parameters"] = {w: dict(p) for w, p in self.true_parameters.items()}
        if self.road is not None:
            doc["road"] = [dict(r) for r in self.road]
        return doc


# ----------------------------------------------------------------------------------------------
# the one reader

_FAULT_KEYS = ("name", "target", "wheel", "kind", "profile", "onset_s", "end_s", "in_log", "fields", "unit",
               "active", "magnitude")
_REQUIRED = ("scenario", "description", "source", "log_span_s", "faults", "onsets_s")
_OPTIONAL = ("simulation", "injection", "true_parameters", "road")
_SCALARS = (str, int, float, bool, type(None))


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


class _Reader:
    """Checks a ground-truth document key by key; errors name the file and the key."""

    def __init__(self, path: str | Path | None) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> LogError:
        return LogError(f"ground truth: {where}: {problem}", self.path)

    def keys(self, obj: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
        if not isinstance(obj, Mapping):
            raise self.fail(where, f"expected an object, got {type(obj).__name__}")
        for k in required:
            if k not in obj:
                raise self.fail(where, f"key {k!r} missing")
        unknown = sorted(str(k) for k in obj if k not in required and k not in optional)
        if unknown:
            raise self.fail(where, f"unknown key {unknown[0]!r}")

    def text(self, v: Any, where: str, *, optional: bool = False) -> Any:
        if isinstance(v, str) or (optional and v is None):
            return v
        raise self.fail(where, f"expected {'a string or null' if optional else 'a string'}, got {v!r}")

    def number(self, v: Any, where: str, *, optional: bool = False) -> Any:
        if _is_number(v) or (optional and v is None):
            return v
        raise self.fail(where, f"expected a finite number{' or null' if optional else ''}, got {v!r}")

    def numbers(self, v: Any, where: str) -> tuple[Any, ...]:
        if not isinstance(v, list | tuple):
            raise self.fail(where, f"expected a list of numbers, got {type(v).__name__}")
        return tuple(self.number(x, f"{where}[{i}]") for i, x in enumerate(v))

    def obj(self, v: Any, where: str) -> dict[str, Any]:
        """A JSON object of scalars (the scenario's fields, the provenance blocks)."""
        if not isinstance(v, Mapping) or not all(isinstance(k, str) for k in v):
            raise self.fail(where, "expected an object")
        for k, x in v.items():
            if not isinstance(x, _SCALARS) or (isinstance(x, float) and not math.isfinite(x)):
                raise self.fail(f"{where}.{k}", f"expected a string, number, boolean or null, got {x!r}")
        return dict(v)

    def fault(self, f: Any, where: str) -> TruthFault:
        self.keys(f, where, _FAULT_KEYS)
        active = f["active"]
        if not isinstance(active, list | tuple):
            raise self.fail(f"{where}.active", "expected a list of [on_s, off_s] intervals")
        ivs = []
        for i, iv in enumerate(active):
            at = f"{where}.active[{i}]"
            if not isinstance(iv, list | tuple) or len(iv) != 2:
                raise self.fail(at, f"expected [on_s, off_s], got {iv!r}")
            ivs.append((self.number(iv[0], at), self.number(iv[1], at, optional=True)))
        mag = f["magnitude"]
        self.keys(mag, f"{where}.magnitude", ("time", "value"))
        time = self.numbers(mag["time"], f"{where}.magnitude.time")
        value = self.numbers(mag["value"], f"{where}.magnitude.value")
        if len(time) != len(value):
            raise self.fail(f"{where}.magnitude", f"{len(time)} times but {len(value)} values")
        if not isinstance(f["in_log"], bool):
            raise self.fail(f"{where}.in_log", f"expected true or false, got {f['in_log']!r}")
        return TruthFault(
            name=self.text(f["name"], f"{where}.name"), target=self.text(f["target"], f"{where}.target"),
            wheel=self.text(f["wheel"], f"{where}.wheel", optional=True),
            kind=self.text(f["kind"], f"{where}.kind", optional=True),
            profile=self.text(f["profile"], f"{where}.profile"),
            onset_s=self.number(f["onset_s"], f"{where}.onset_s"),
            end_s=self.number(f["end_s"], f"{where}.end_s", optional=True), in_log=f["in_log"],
            unit=self.text(f["unit"], f"{where}.unit"), active=tuple(ivs), magnitude=Magnitude(time, value),
            fields=self.obj(f["fields"], f"{where}.fields"),
        )

    def truth(self, doc: Any) -> GroundTruth:
        self.keys(doc, "document", _REQUIRED, _OPTIONAL)
        span = self.numbers(doc["log_span_s"], "log_span_s")
        if len(span) != 2:
            raise self.fail("log_span_s", f"expected [first_s, last_s], got {list(span)!r}")
        faults = doc["faults"]
        if not isinstance(faults, list | tuple):
            raise self.fail("faults", f"expected a list, got {type(faults).__name__}")
        onsets = doc["onsets_s"]
        if not isinstance(onsets, Mapping):
            raise self.fail("onsets_s", "expected an object")
        tp = doc.get("true_parameters")
        if tp is not None:
            if not isinstance(tp, Mapping):
                raise self.fail("true_parameters", "expected an object")
            tp = {str(w): {str(k): self.number(v, f"true_parameters.{w}.{k}")
                           for k, v in self.obj(p, f"true_parameters.{w}").items()} for w, p in tp.items()}
        return GroundTruth(
            scenario=self.text(doc["scenario"], "scenario"), description=self.text(doc["description"], "description"),
            source=self.text(doc["source"], "source"), log_span_s=(span[0], span[1]),
            faults=tuple(self.fault(f, f"faults[{i}]") for i, f in enumerate(faults)),
            onsets_s={str(k): self.number(v, f"onsets_s.{k}") for k, v in onsets.items()},
            simulation=None if doc.get("simulation") is None else self.obj(doc["simulation"], "simulation"),
            injection=None if doc.get("injection") is None else self.obj(doc["injection"], "injection"),
            true_parameters=tp,
            road=None if doc.get("road") is None else self.road(doc["road"]),
        )

    def road(self, v: Any) -> tuple[dict[str, Any], ...]:
        """Road segments: objects of scalars, with ``c`` (three numbers) and ``active`` ([on, off or
        null] pairs)."""
        if not isinstance(v, list | tuple):
            raise self.fail("road", f"expected a list, got {type(v).__name__}")
        out = []
        for i, seg in enumerate(v):
            where = f"road[{i}]"
            if not isinstance(seg, Mapping):
                raise self.fail(where, "expected an object")
            rest = self.obj({k: x for k, x in seg.items() if k not in ("c", "active")}, where)
            if "c" in seg:
                rest["c"] = list(self.numbers(seg["c"], f"{where}.c"))
            if "active" in seg:
                ivs = seg["active"]
                if not isinstance(ivs, list | tuple) or not all(isinstance(iv, list | tuple) and len(iv) == 2
                                                                 for iv in ivs):
                    raise self.fail(f"{where}.active", "expected a list of [on_s, off_s] pairs")
                rest["active"] = [[self.number(a, f"{where}.active"), self.number(b, f"{where}.active",
                                                                                optional=True)]
                                  for a, b in ivs]
            out.append({k: rest[k] for k in seg})
        return tuple(out)


def read_ground_truth(log_path: str | Path) -> GroundTruth | None:
    """The ground truth beside ``log_path``, or None when there is none.

    Raises :class:`LogError` naming the ground-truth file when it is not valid JSON or not a
    ground-truth document (the key that is missing, unknown or of the wrong type).
    """
    p = truth_path(log_path)
    if not p.exists():
        return None
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise LogError(f"ground truth is not valid JSON: {exc}", p) from None
    return GroundTruth.from_dict(doc, p)


def read_truth(log_path: str | Path) -> dict[str, Any] | None:
    """The ground truth beside ``log_path`` as its JSON document (checked by
    :func:`read_ground_truth`), or None when there is none."""
    truth = read_ground_truth(log_path)
    return None if truth is None else truth.to_json()


def write_truth(log_path: str | Path, doc: dict[str, Any]) -> Path:
    """Write the ground truth of ``log_path`` atomically (sorted keys, stable formatting).

    ``doc`` is the document as :func:`bgfdi_cli.scenario.ground_truth` builds it (with the
    ``source`` and ``simulation`` or ``injection`` blocks the writers add).
    """
    out = truth_path(log_path)
    with atomic_open(out, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=2, sort_keys=True, allow_nan=False)
        fh.write("\n")
    return out

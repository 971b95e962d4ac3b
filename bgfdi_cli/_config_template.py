"""``bgfdi config init``: a commented vehicle configuration to fill in, whose signal map is drafted
from the names a log holds.

The template extends the reference vehicle (``extend = "builtin:robucar"``), repeats the physical
values to replace (``[vehicle]``, ``[chain]``, ``[sensors]``, with the reference's values, units
and sources) and drafts the signal map: each canonical signal is matched against the log's names
(columns; topic + field), best kind of match first:

1. the reference map's own entry (the canonical layout);
2. the same words, ignoring case and separators (``Voltage_FL``, ``voltage-fl``);
3. an obvious alias: the name ends with the canonical words (``VehSpeed``, ``pos_x``), or its words
   hold a word for the quantity (``U``, ``volt``, ``I``, ``amps``, ``motor pos``, ``wheel enc``,
   ``vel``, ``gyro z`` …) and, for per-wheel signals, one for the wheel (``fl``, ``lf``,
   ``front left``, ``FrontLeft`` …).

Each name goes to the signal(s) it matches best; a signal is filled only when exactly one name went
to it at its best kind and that name went to no other signal. The others are written as comments
(``# current_fl = ""``, with the candidates when several matched), and the log's names left
unmapped are listed, so the map is completed by editing a few lines.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from bgfdi_cli._config_show import toml_value
from bgfdi_cli.config import CANONICAL_SIGNALS, DEFAULT_CONFIG, VEHICLE_SIGNALS

#: sections of the reference file the template repeats: the values that describe a vehicle
PHYSICAL_SECTIONS = ("vehicle", "chain", "sensors")

_WHEEL_WORDS: Mapping[str, tuple[frozenset[str], ...]] = {
    w: tuple(frozenset(s.split()) for s in forms) for w, forms in {
        "fl": ("fl", "lf", "front left", "left front", "vl"),
        "fr": ("fr", "rf", "front right", "right front", "vr"),
        "rl": ("rl", "lr", "rear left", "left rear", "back left", "hl"),
        "rr": ("rr", "rear right", "right rear", "back right", "hr"),
    }.items()
}
_ALIASES: Mapping[str, tuple[frozenset[str], ...]] = {
    k: tuple(frozenset(s.split()) for s in forms) for k, forms in {
        "time": ("time", "t", "timestamp", "stamp", "time s", "times"),
        "voltage": ("voltage", "volt", "volts", "u", "udc", "vdc", "ua", "uarm", "armature voltage"),
        "current": ("current", "curr", "cur", "i", "idc", "ia", "iarm", "amps", "amp", "armature current"),
        "motor_angle": ("motor angle", "motor pos", "motor position", "motor theta", "motor enc",
                        "motor encoder", "rotor angle", "rotor position", "motorangle", "theta m"),
        "wheel_angle": ("wheel angle", "wheel pos", "wheel position", "wheel theta", "wheel enc",
                        "wheel encoder", "wheelangle", "theta w"),
        "speed": ("speed", "velocity", "vel", "v", "vx", "vehicle speed", "ground speed"),
        "yaw_rate": ("yaw rate", "yawrate", "gyro z", "wz", "omega z", "yaw velocity", "angular z"),
        "x": ("x", "pos x", "position x", "east"),
        "y": ("y", "pos y", "position y", "north"),
        "heading": ("heading", "yaw", "psi", "course"),
    }.items()
}
#: abbreviated aliases (``MOT_FL_ANGLE``, ``WHL_FL_ANGLE``): a match scores below a full word's of the
#: same length, so ``MOT_RR_POS.WHEEL_ANGLE`` (a wheel angle in a motor message) stays the wheel's
_WEAK_ALIASES: Mapping[str, tuple[frozenset[str], ...]] = {
    k: tuple(frozenset(s.split()) for s in forms) for k, forms in {
        "motor_angle": ("mot angle", "mot pos", "mot enc", "mtr angle", "mtr pos", "mot ang", "motor ang"),
        "wheel_angle": ("whl angle", "whl pos", "whl enc", "whl ang", "wheel ang"),
    }.items()
}
_GLUED_WHEELS = ("fl", "fr", "rl", "rr", "lf", "rf", "lr")
_ALIAS_WORDS = frozenset(w for k in ("voltage", "current") for f in _ALIASES[k] for w in f)


def _unglue(word: str) -> tuple[str, ...]:
    """A quantity's word glued to a wheel's (``ifl`` → ``i fl``, ``udcrr`` → ``udc rr``)."""
    for wheel in _GLUED_WHEELS:
        head = word[: -len(wheel)]
        if word.endswith(wheel) and head in _ALIAS_WORDS:
            return (head, wheel)
    return (word,)


def words(name: str) -> tuple[str, ...]:
    """The lower-case words of a name: split at separators and at camelCase humps, a quantity's
    word glued to a wheel's apart (``"/traction/FrontLeft/U_dc"`` → ``traction front left u dc``,
    ``"IFL"`` → ``i fl``)."""
    spaced = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", " ", name)
    return tuple(p for w in re.split(r"[^A-Za-z0-9]+", spaced) if w for p in _unglue(w.lower()))


@dataclass(frozen=True)
class Draft:
    """A drafted signal map: ``filled`` canonical → map value, ``how`` canonical → kind of match,
    ``ambiguous`` canonical → the candidate labels, ``unmapped`` the log's labels nobody took."""

    filled: Mapping[str, Any]
    how: Mapping[str, str]
    ambiguous: Mapping[str, tuple[str, ...]]
    unmapped: tuple[str, ...]


def _alias_score(signal: str, ws: frozenset[str]) -> int:
    """How strongly the name's words say ``signal`` (0: no match): two points per word of the
    longest alias and of the wheel's word, one less for an abbreviated alias. A name with a wheel's
    word is a per-wheel signal's, one without is a vehicle signal's (or the time's)."""
    has_wheel = any(f <= ws for forms in _WHEEL_WORDS.values() for f in forms)
    if signal in VEHICLE_SIGNALS or signal == "time":
        if has_wheel:
            return 0
        stem, wheel_score = signal, 0
    else:
        stem, wheel = signal.rsplit("_", 1)
        wheel_score = max((len(f) for f in _WHEEL_WORDS[wheel] if f <= ws), default=0)
        if not wheel_score:
            return 0
    best = max([2 * len(f) for f in _ALIASES[stem] if f <= ws]
               + [2 * len(f) - 1 for f in _WEAK_ALIASES.get(stem, ()) if f <= ws], default=0)
    return best + 2 * wheel_score if best else 0


def _quality(sig: str, label: str, value: Any, reference: Mapping[str, Any]) -> tuple[int, int]:
    """(kind, score) of a match: kind 3 the reference's entry, 2 the same name, 1 an alias."""
    if sig in reference and value == reference[sig]:
        return (3, 0)
    lw, sw = words(label), words(sig)
    if lw == sw:
        return (2, 0)
    if lw[-len(sw):] == sw:  # "VehSpeed", "pos_x", "inv.voltage_fl": the name ends with it
        return (1, 100)
    score = _alias_score(sig, frozenset(lw))
    return (1, score) if score else (0, 0)


_KIND = {3: "exact", 2: "same name", 1: "alias"}


def draft_map(candidates: Sequence[tuple[str, Any]], reference: Mapping[str, Any], *,
              with_time: bool = True) -> Draft:
    """Match every canonical signal (and ``time`` when ``with_time``) to the log's ``candidates``:
    (label, map value) pairs, e.g. ``("U_FL", "U_FL")`` or ``("/inv/fl voltage", {"topic": …,
    "field": …})``. ``reference`` is the reference map of the same section (canonical → value).

    Each name goes to the signal(s) it matches best; a signal is filled when exactly one name
    went to it at its best kind of match and that name went to no other signal.
    """
    signals = (("time",) if with_time else ()) + CANONICAL_SIGNALS
    assigned: dict[str, list[tuple[tuple[int, int], int]]] = {s: [] for s in signals}
    owners: dict[int, list[str]] = {}
    for i, (label, value) in enumerate(candidates):
        q = {sig: _quality(sig, label, value, reference) for sig in signals}
        best = max(q.values())
        if best[0] == 0:
            continue
        owners[i] = [sig for sig in signals if q[sig] == best]
        for sig in owners[i]:
            assigned[sig].append((best, i))
    filled: dict[str, Any] = {}
    how: dict[str, str] = {}
    ambiguous: dict[str, tuple[str, ...]] = {}
    used: set[int] = set()
    for sig in signals:
        if not assigned[sig]:
            continue
        top = max(q for q, _ in assigned[sig])
        idx = [i for q, i in assigned[sig] if q == top]
        if len(idx) == 1 and len(owners[idx[0]]) == 1:
            filled[sig] = candidates[idx[0]][1]
            how[sig] = _KIND[top[0]]
            used.add(idx[0])
        else:
            ambiguous[sig] = tuple(candidates[i][0] for i in idx)
    unmapped = tuple(label for i, (label, _) in enumerate(candidates) if i not in used)
    return Draft(filled=filled, how=how, ambiguous=ambiguous, unmapped=unmapped)


def _reference_sections() -> dict[str, list[str]]:
    """The reference file's lines per top-level section (with their comments)."""
    out: dict[str, list[str]] = {}
    current: str | None = None
    for line in DEFAULT_CONFIG.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\[([A-Za-z_.]+)\]", line)
        if m:
            current = m.group(1)
            out[current] = []
        if current is not None:
            out[current].append(line)
    return out


def _wrap(label: str, names: Sequence[str], width: int = 96) -> list[str]:
    lines, cur = [], f"# {label}:"
    for n in names:
        piece = f" {n!s}"
        if len(cur) + len(piece) + 1 > width and cur != f"# {label}:":
            lines.append(cur)
            cur = "#  "
        cur += piece + ","
    lines.append(cur.rstrip(","))
    return lines


def template(name: str, section: str | None, draft: Draft | None, source: str | None, *,
             head: Sequence[str] = ()) -> str:
    """The text of a new configuration: ``extend``, the physical values, the drafted map of
    ``section`` (``"csv"``, ``"mcap"``, ``"mdf"``, ``"can"``; None without a log); ``head``: lines
    the section starts with (a CAN map's ``dbc = "…"``)."""
    ref = _reference_sections()
    out = [
        "# Vehicle configuration for bgfdi (docs/design.md §2.1, §1.3)"
        + (f", drafted by `bgfdi config init` from {' '.join(source.splitlines())}." if source else "."),
        "# What this file leaves out comes from the reference vehicle (extend below). Replace the",
        "# reference values with your vehicle's, complete the signal map, then check the result with",
        "#   bgfdi config show --config THIS_FILE      and      bgfdi inspect --config THIS_FILE LOG",
        'extend = "builtin:robucar"',
        f"name = {toml_value(name)}",
        "",
        "# ---- physical values: the reference vehicle's, to replace with yours (SI units)",
    ]
    for sec in PHYSICAL_SECTIONS:
        out += [*ref[sec], ""] if ref[sec][-1].strip() else ref[sec]
    out += ["# The tire model [tire], default bounds [uncertainty.*] and loader settings [processing]",
            "# are the reference's: copy a section from `bgfdi config show` here to change it.", ""]
    out.append("# ---- signal map: canonical signal = where the log holds it (docs/design.md §1.3)")
    if section is None or draft is None:
        out += ["# Give a log to draft it: bgfdi config init LOG -o FILE. The reference maps every",
                "# canonical signal to the column of the same name (CSV, Parquet) and to the topics",
                "# /traction/<wheel> and /vehicle/state (MCAP); e.g.",
                "# [signals.csv]", '# current_fl = "I_FL"']
        return "\n".join(out) + "\n"
    signals = (("time",) if section == "csv" else ()) + CANONICAL_SIGNALS
    out += [f"# {len(draft.filled)} of {len(signals)} signals found; fill in the lines that start with '#'",
            "# (the 16 per-wheel signals are required; " + ("a signal left out is not read)" if section == "can"
                                                            else "a signal left out is read from its canonical name)"),
            f"[signals.{section}]", *head]
    for sig in signals:
        if sig in draft.filled:
            out.append(f"{sig} = {toml_value(draft.filled[sig])}   # {draft.how[sig]}")
        elif sig in draft.ambiguous:
            cands = ", ".join(draft.ambiguous[sig][:6]) + (" …" if len(draft.ambiguous[sig]) > 6 else "")
            out.append(f'# {sig} = ""   # several candidates: {" ".join(cands.splitlines())}')
        else:
            optional = sig in VEHICLE_SIGNALS
            out.append(f'# {sig} = ""   # not found{" (optional)" if optional else ""}')
    if draft.unmapped:
        out += _wrap(f"names in the log not mapped ({len(draft.unmapped)})",
                     [" ".join(n.splitlines()) for n in draft.unmapped])
    return "\n".join(out) + "\n"

"""Which of bgfdi's TOML files a document is, so that a file given to the wrong option is named as
such: a vehicle configuration (``--config``), a parameter file (``-p/--params``, written by
``bgfdi identify``) or a fault scenario (``-s/--scenario``; ``--fault`` on the command line).

The kinds are told apart by keys only one of them has (docs/design.md §2.1, §5.8, §6.4):

* configuration: ``extend``, ``tire``, ``chain``, ``sensors``, ``uncertainty``, ``processing``,
  ``signals``;
* parameter file: ``wheel`` (the per-wheel tables), or a ``[meta]`` table beside ``vehicle``;
* scenario: ``fault`` (the ``[[fault]]`` array) or ``description``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bgfdi_cli.errors import BgfdiError

CONFIG_KEYS = frozenset({"extend", "tire", "chain", "sensors", "uncertainty", "processing", "signals"})
PARAMS_KEYS = frozenset({"wheel"})
SCENARIO_KEYS = frozenset({"fault", "description"})

#: what each kind is called, and how it is given on the command line
DESCRIPTION = {
    "config": ("a vehicle configuration", "give it with --config"),
    "params": ("a parameter file", "give it with -p/--params (bgfdi identify writes them)"),
    "scenario": ("a fault scenario", "give it with -s/--scenario (simulate, inject)"),
}

#: file-name endings of logs (every format bgfdi reads or may read)
LOG_SUFFIXES = (".csv", ".csv.gz", ".csv.zst", ".mcap", ".parquet", ".pq", ".mf4", ".mdf", ".dat",
                ".blf", ".asc", ".trc", ".db3")


def kind_of(doc: Mapping[str, Any]) -> str | None:
    """``"config"``, ``"params"``, ``"scenario"``, or None when the keys do not tell."""
    keys = set(doc)
    if keys & CONFIG_KEYS:
        return "config"
    if keys & PARAMS_KEYS or (isinstance(doc.get("meta"), Mapping) and "vehicle" in keys):
        return "params"
    if keys & SCENARIO_KEYS:
        return "scenario"
    return None


def looks_like_log(path: str | Path) -> bool:
    """Whether the file name ends like a log's (``run.csv.gz``, ``bag.mcap``, ``trip.mf4``)."""
    return Path(path).name.lower().endswith(LOG_SUFFIXES)


def refuse_log(path: str | Path, expected: str, error: type[BgfdiError]) -> None:
    """Raise ``error`` when ``path`` is named like a log, not like ``expected``'s TOML file."""
    if looks_like_log(path):
        what, how = DESCRIPTION[expected]
        raise error(f"this is a log, not {what} (a TOML file; {how}); logs are the command's "
                    "arguments", path)


def check_kind(doc: Mapping[str, Any], expected: str, path: str | Path, error: type[BgfdiError]) -> None:
    """Raise ``error`` (one line naming ``path``) when ``doc`` is another kind than ``expected``."""
    kind = kind_of(doc)
    if kind is None or kind == expected:
        return
    what, how = DESCRIPTION[kind]
    raise error(f"this is {what}, not {DESCRIPTION[expected][0]}: {how}", path)

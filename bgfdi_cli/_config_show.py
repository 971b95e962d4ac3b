"""The resolved vehicle configuration as TOML (``bgfdi config show``): deterministic text that
``--config`` reads back to the same configuration."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from bgfdi_cli.config import DEFAULT_CONFIG, VehicleConfig
from bgfdi_cli.errors import ConfigError

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else _quoted(k)


def _quoted(k: str) -> str:
    # tomli_w quotes keys itself; take its spelling of a one-key document
    line = tomli_w.dumps({k: 0}).strip()
    return line.rsplit(" = ", 1)[0]


def toml_value(v: Any) -> str:
    """A TOML value, tables and arrays inline (``{ topic = "/a", field = "b" }``)."""
    if isinstance(v, Mapping):
        inner = ", ".join(f"{_key(str(k))} = {toml_value(x)}" for k, x in v.items())
        return f"{{ {inner} }}" if inner else "{}"
    if isinstance(v, list | tuple):  # inline, also when it holds tables
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return tomli_w.dumps({"v": v}).strip()[len("v = "):]


def _one_line(text: str) -> str:
    return " ".join(text.splitlines())


def dump_toml(doc: Mapping[str, Any], notes: Mapping[tuple[str, ...], str] | None = None) -> str:
    """TOML text of ``doc`` in its own key order: tables one and two levels deep as sections
    (``[vehicle]``, ``[signals.csv]``), deeper tables inline (``speed = { topic = …, field = … }``).
    ``notes``: a comment for the line of a key path (``("vehicle", "mass")`` → ``"car.toml"``)."""
    lines: list[str] = []
    notes = notes or {}

    def table(prefix: list[str], tbl: Mapping[str, Any]) -> None:
        plain = {k: v for k, v in tbl.items() if not (isinstance(v, Mapping) and len(prefix) < 2)}
        subs = {k: v for k, v in tbl.items() if k not in plain}
        if prefix and (plain or not subs):
            if lines:
                lines.append("")
            lines.append(f"[{'.'.join(_key(p) for p in prefix)}]")
        for k, v in plain.items():
            note = notes.get((*prefix, str(k)))
            lines.append(f"{_key(str(k))} = {toml_value(v)}" + (f"   # {_one_line(note)}" if note else ""))
        for k, v in subs.items():
            table([*prefix, str(k)], v)

    table([], doc)
    return "\n".join(lines) + "\n"


def resolved(path: str | Path | None) -> tuple[list[str], dict[str, Any], VehicleConfig]:
    """(the chain's files, top first; the resolved document; the validated configuration) of the
    configuration at ``path`` (``None``: the reference vehicle). Invalid files raise ConfigError."""
    from bgfdi_cli._config_layers import layers, merged
    from bgfdi_cli._files import read_toml
    from bgfdi_cli.config import load_config

    p = Path(path) if path is not None else DEFAULT_CONFIG
    cfg = load_config(p)  # every check, with errors naming the file of the chain
    chain = layers(read_toml(p, ConfigError), str(p), lambda q: read_toml(q, ConfigError))
    doc = merged(chain)
    doc = {"name": cfg.name, **{k: v for k, v in doc.items() if k != "name"}}
    return [layer.label for layer in chain], doc, cfg


def _label(c: str) -> str:
    return "builtin:robucar" if not c.startswith("builtin:") and Path(c) == DEFAULT_CONFIG else c


def show_text(path: str | Path | None, *, with_origins: bool = False) -> str:
    """The text ``bgfdi config show`` prints: a header naming the chain, then the resolved TOML;
    ``with_origins``: each value's line ends with the file of the chain that gave it."""
    from bgfdi_cli._config_layers import layers, origins
    from bgfdi_cli._files import read_toml

    chain, doc, _ = resolved(path)
    names = [_label(c) for c in chain]
    source = _one_line(" → ".join(names))  # a comment stays one line
    notes = None
    if with_origins:
        p = Path(path) if path is not None else DEFAULT_CONFIG
        layered = layers(read_toml(p, ConfigError), str(p), lambda q: read_toml(q, ConfigError))
        notes = {k: _label(v) for k, v in origins(layered).items()}
        notes[("name",)] = notes.get(("name",), "the file's name" if path is not None else names[0])
    head = [f"# resolved vehicle configuration {toml_value(doc['name'])}, from {source}",
            "# (every value bgfdi uses; --config reads this text back to the same configuration)"]
    return "\n".join(head) + "\n" + dump_toml(doc, notes)

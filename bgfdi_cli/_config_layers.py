"""Layered vehicle configurations: ``extend = "other.toml"`` or ``extend = "builtin:robucar"``.

A configuration may start with ``extend``: the file it names (relative to the extending file's
folder) or a configuration shipped in ``bgfdi_cli/data/`` (``builtin:NAME``). The resolved document is
a deep merge: tables merge key by key, and every other value (numbers, strings, arrays, inline
tables that are not tables of the base) of the extending file replaces the base's. Chains are
followed (``a`` extends ``b`` extends ``builtin:robucar``); a cycle is an error naming the files.

``name`` is not inherited: a configuration's name is its own ``name`` or its file's stem. Path
values that a base file holds (:data:`PATH_KEYS`) stay relative to the base file's folder.

When the merged document fails validation, the error names the file of the chain that brought
the bad value in (:func:`parse_layered`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from bgfdi_cli.errors import ConfigError

#: the folder of the configurations shipped with bgfdi (``builtin:NAME`` → ``NAME.toml``)
BUILTIN_DIR = Path(__file__).resolve().parent / "data"
BUILTIN_PREFIX = "builtin:"
#: values that are file paths relative to the configuration that holds them
PATH_KEYS: tuple[tuple[str, ...], ...] = (("signals", "can", "dbc"),)
#: how to repair a configuration that holds only part of the keys
EXTEND_HINT = ('a configuration may hold only what differs from the reference vehicle: add '
               'extend = "builtin:robucar" as its first line')

T = TypeVar("T")


@dataclass(frozen=True)
class Layer:
    """One file of a chain: its label (a path, or ``builtin:NAME``) and its own document
    (without ``extend``; path values already made relative to the chain's top file)."""

    label: str
    doc: Mapping[str, Any]


def builtin_names() -> tuple[str, ...]:
    """The names ``builtin:NAME`` accepts, sorted."""
    return tuple(sorted(p.stem for p in BUILTIN_DIR.glob("*.toml")))


def _builtin_path(name: str, where: str) -> Path:
    p = BUILTIN_DIR / f"{name}.toml"
    if not name or "/" in name or "\\" in name or not p.is_file():
        raise ConfigError(f"extend: no built-in configuration {name!r} (built-in: "
                          f"{', '.join(BUILTIN_PREFIX + n for n in builtin_names())})", where)
    return p


def _target(value: Any, base: Path | None, where: str) -> tuple[str, Path]:
    """(label, file) of an ``extend`` value found in ``where`` (a file in folder ``base``)."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f'extend must be a file name or "builtin:NAME", got {value!r}', where)
    if value.startswith(BUILTIN_PREFIX):
        name = value[len(BUILTIN_PREFIX):]
        return value, _builtin_path(name, where)
    p = Path(value)
    if not p.is_absolute():
        p = (base if base is not None else Path.cwd()) / p
    return str(p), p


def _relocate(doc: dict[str, Any], src_dir: Path, top_dir: Path) -> None:
    """Rewrite :data:`PATH_KEYS` values of a base file so they stay right from the top's folder."""
    for key in PATH_KEYS:
        d: Any = doc
        for k in key[:-1]:
            d = d.get(k) if isinstance(d, Mapping) else None
        if isinstance(d, dict) and isinstance(d.get(key[-1]), str):
            p = Path(d[key[-1]])
            if not p.is_absolute():
                full = (src_dir / p).resolve()
                try:
                    d[key[-1]] = os.path.relpath(full, top_dir)
                except ValueError:  # another drive: keep it absolute
                    d[key[-1]] = str(full)


def layers(doc: Mapping[str, Any], path: str, read: Callable[[Path], dict[str, Any]]) -> list[Layer]:
    """The chain of ``doc`` (read from ``path``), top first: ``[path, its base, …]``.

    ``read`` reads one TOML file, raising ConfigError naming it. A cycle or a bad ``extend``
    is a ConfigError naming the file.
    """
    top_dir = Path(path).parent if not path.startswith("<") else Path.cwd()
    out: list[Layer] = []
    seen: dict[str, str] = {}  # resolved file → label
    label, current, here = path, dict(doc), (Path(path) if not path.startswith("<") else None)
    if here is not None:
        seen[str(here.resolve())] = label
    while True:
        ext = current.pop("extend", None)
        if here is not None and here.parent != top_dir:
            _relocate(current, here.parent, top_dir)
        out.append(Layer(label, current))
        if ext is None:
            return out
        where = label
        label, target = _target(ext, here.parent if here is not None else None, where)
        try:
            key = str(target.resolve())
            exists, is_file = target.exists(), target.is_file()
        except (OSError, ValueError) as exc:  # a NUL byte, a name too long for the file system
            raise ConfigError(f"extend: cannot use {ext!r} as a file name ({exc})", where) from None
        if key in seen:
            chain = " → ".join([*(layer.label for layer in out), label])
            raise ConfigError(f"extend: the configurations extend each other in a cycle: {chain}", where)
        if not is_file:
            raise ConfigError(f"extend: {'not a file' if exists else 'no such configuration'}: {label}", where)
        seen[key] = label
        here = target
        current = read(target)
        if not isinstance(current, dict):  # pragma: no cover - a TOML document is a table
            raise ConfigError("not a table", label)


#: tables this many levels deep merge key by key (``[vehicle]``, ``[signals.csv]``,
#: ``[uncertainty.delta]``); deeper ones are values (a map entry ``{ topic = …, field = … }``)
MERGE_DEPTH = 2


def merge(base: Mapping[str, Any], top: Mapping[str, Any], depth: int = 0) -> dict[str, Any]:
    """Deep merge: tables (down to :data:`MERGE_DEPTH` levels) key by key, any other value of
    ``top`` — a number, a string, an array, a map entry's inline table — replaces ``base``'s."""
    out: dict[str, Any] = dict(base)
    for k, v in top.items():
        b = out.get(k)
        if isinstance(b, Mapping) and isinstance(v, Mapping) and depth < MERGE_DEPTH:
            out[k] = merge(b, v, depth + 1)
        else:
            out[k] = v
    return out


def origins(chain: list[Layer]) -> dict[tuple[str, ...], str]:
    """Which file of the chain (top first) gave each value of the resolved document: key path →
    label (a table key's path when it is a value, see :func:`merge`)."""
    out: dict[tuple[str, ...], str] = {}

    def walk(doc: Mapping[str, Any], prefix: tuple[str, ...], label: str) -> None:
        for k, v in doc.items():
            path = (*prefix, str(k))
            if isinstance(v, Mapping) and len(prefix) < MERGE_DEPTH:
                walk(v, path, label)
            else:
                out[path] = label

    for layer in reversed(chain):
        walk({k: v for k, v in layer.doc.items() if k != "name" or layer is chain[0]}, (), layer.label)
    return out


def merged(chain: list[Layer]) -> dict[str, Any]:
    """The resolved document of a chain (top first); ``name`` only from the top file."""
    doc: dict[str, Any] = {}
    for layer in reversed(chain):
        own = dict(layer.doc)
        if layer is not chain[0]:
            own.pop("name", None)
        doc = merge(doc, own)
    return doc


def _ends_in_builtin(chain: list[Layer]) -> bool:
    return chain[-1].label.startswith(BUILTIN_PREFIX)


def parse_layered(chain: list[Layer], parse: Callable[[Mapping[str, Any], str], T]) -> T:
    """Validate the chain's resolved document with ``parse(doc, top_path)``.

    On a ConfigError the message names the file that brought the bad value in: the first file,
    from the base up, whose merge with its bases fails with the same message. A missing key in a
    chain that does not end in a built-in configuration says how to repair it (``extend``).
    """
    top = chain[0].label
    try:
        return parse(merged(chain), top)
    except ConfigError as exc:
        message = exc.message
    culprit = top
    if len(chain) > 1:
        for k in range(len(chain) - 1, 0, -1):
            try:
                parse(merged(chain[k:]), top)
            except ConfigError as exc:
                if exc.message == message:
                    culprit = chain[k].label
                    break
    if message.startswith("missing") and not _ends_in_builtin(chain):
        culprit = chain[-1].label
        message = f"{message} ({EXTEND_HINT})"
    raise ConfigError(message, culprit) from None

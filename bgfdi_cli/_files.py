"""Reading the tool's small input files with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from bgfdi_cli.errors import BgfdiError


def read_text(path: str | Path, error: type[BgfdiError], what: str = "file") -> str:
    """The UTF-8 text of ``path``; a missing, unreadable or non-UTF-8 file raises ``error``."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"no such {what}", p) from None
    except UnicodeDecodeError as exc:
        raise error(f"cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})", p) from None
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror or exc}", p) from None


def read_toml(path: str | Path, error: type[BgfdiError]) -> dict[str, Any]:
    """The parsed TOML document of ``path``; any problem raises ``error`` naming the file."""
    text = read_text(path, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"not valid TOML: {exc}", path) from None

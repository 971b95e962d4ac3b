"""Field paths of the MCAP signal map: ``"speed"``, ``"position[2]"``, ``"twist.linear.x"``,
``"a.b[1].c"``, parsed without heavy imports, so that a vehicle configuration is checked when it
is loaded (and the MCAP reader uses the same parser)."""

from __future__ import annotations

import re

_PART = re.compile(r"^([A-Za-z0-9_]+)(?:\[([^\]]+)\])?$")


def compile_path(field: str) -> list[tuple[str, str | None]] | None:
    """``"a.b[2].c"`` → ``[("a", None), ("b", "2"), ("c", None)]``; None for a plain key.

    Raises ``ValueError`` for a path that is not names joined by ``.``, each with at most one
    ``[index]`` or ``[name]``.
    """
    if "." not in field and "[" not in field:
        return None
    parts = []
    for p in field.split("."):
        m = _PART.match(p)
        if m is None:
            raise ValueError(f"bad field path {field!r}")
        parts.append((m.group(1), m.group(2)))
    return parts

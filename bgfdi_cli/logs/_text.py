"""Library messages quoted in bgfdi's one-line errors."""

from __future__ import annotations


def one_line(exc: BaseException, limit: int = 300) -> str:
    """A library exception's message on one line (whitespace runs joined), at most ``limit``
    characters, or its type's name when it has no message."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 1] + "…"

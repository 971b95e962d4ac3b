"""Domain errors. Every error a user can cause is a :class:`BgfdiError`; the CLI maps it to exit 2."""

from __future__ import annotations

from os import PathLike


class BgfdiError(Exception):
    """A usage or input error, reported as one line ``<file>: <problem>``.

    Parameters
    ----------
    message : str
        What is wrong, phrased for the user.
    path : str or PathLike, optional
        The file the problem is in; prefixed to the message.
    """

    def __init__(self, message: str, path: str | PathLike[str] | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class ConfigError(BgfdiError):
    """A vehicle configuration file is invalid."""


class ParamsError(BgfdiError):
    """A parameter file (identification output) is invalid."""


class LogError(BgfdiError):
    """A log file cannot be read or fails validation."""


class ScenarioError(BgfdiError):
    """A fault scenario file is invalid."""


class IdentificationError(BgfdiError):
    """Calibration data cannot identify a parameter."""


class Terminated(KeyboardInterrupt):  # noqa: N818 — an interrupt, as KeyboardInterrupt
    """Raised in the main thread on SIGTERM, so cleanup runs as on Ctrl-C; the CLI exits 143."""

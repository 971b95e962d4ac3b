"""bgfdi — robust fault detection and isolation of a four-wheel electric traction system.

Implements Djeziri, Merzouki and Ould Bouamama, *Robust Monitoring of an Electric Vehicle With
Structured and Unstructured Uncertainties*, IEEE Trans. Vehicular Technology 58(9), 2009.
The library below ``bgfdi_cli.cli`` knows nothing of the command line.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("bgfdi")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

#: Wheel order of every per-wheel array, shape (n, 4): front-left, front-right, rear-left, rear-right.
WHEELS: tuple[str, ...] = ("fl", "fr", "rl", "rr")

__all__ = ["WHEELS", "__version__"]

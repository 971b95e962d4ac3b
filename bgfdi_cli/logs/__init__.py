"""Log ingestion (CSV, MCAP) and writing: :func:`read_log` → :class:`Log`, :func:`write_log`."""

from bgfdi_cli.logs._types import Log, MaskedInterval, Provenance, SourceInfo

__all__ = ["Log", "MaskedInterval", "Provenance", "SourceInfo"]

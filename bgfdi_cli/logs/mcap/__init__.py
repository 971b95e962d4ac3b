"""MCAP logs (docs/design.md §1.2): records, compiled scanning, reader, writer, canonical layout, rewrite.

Laid out as mcap's own package is: :mod:`.records` (opcodes, field layouts, chunk compression),
:mod:`.scan` (compiled passes over record bytes), :mod:`.topics` and :mod:`.reader` (the indexed
and sequential reads of mapped topics), :mod:`.writer` (the one MCAP writer), :mod:`.canonical`
(bgfdi's layout of a log), :mod:`.segments` and :mod:`.rewrite` (the format-preserving rewrite),
:mod:`.blocks` and :mod:`.block_rows` (a long log read chunk by chunk, in blocks).
Other packages use these through :mod:`bgfdi_cli.logs`.
"""

"""The engine: task model -> behaviour tree of parameterized primitives, run on a cell.

``pbd.bt`` imports ``pbd.dsl`` and ``pbd.cell`` (its interface, its registry, which
builds a cell from a cell file, and its perception). Embedding: see ``docs/embedding.md``.
"""

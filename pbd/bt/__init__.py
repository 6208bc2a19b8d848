"""The engine: task model -> behaviour tree of parameterized primitives, run on a cell.

``pbd.bt`` imports ``pbd.dsl`` and ``pbd.cell`` (and builds cells from cell
files in ``cell_factory``). Embedding: see ``docs/embedding.md``.
"""

"""Errors a cell raises when its hardware (or simulated hardware) lets it down."""


class CellError(RuntimeError):
    """A device of the cell failed; the run cannot go on safely."""

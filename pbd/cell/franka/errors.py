"""Errors of the Franka backend (cell errors: the engine fails the step with their text)."""

from pbd.cell.errors import CellError


class FrankaFault(CellError):
    """The robot or its link failed (reflex, lost connection, missed deadline); it holds."""


class FrankaUnavailable(CellError):
    """The robot or the Hand could not be reached or set up."""

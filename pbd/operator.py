"""The operator's side of a run: what a person can tell the engine, and who may say it.

A run asks a person things (a ``Confirm`` step's question) and a person may
pause, resume or stop it. Where the person is differs: at the terminal that
started ``pbd run`` (keys), in the browser viewer (buttons), in an HMI that
embeds the engine, or nowhere (``--yes`` answers for them; with nobody at
all a question fails at once instead of waiting for a timeout nobody meets).
Each of these is an :class:`OperatorInput`; the engine polls every input it
was given once per tick, on its own thread, and applies what they say.

A small shared module (standard library only), like ``pbd.auth``: the
engine (``pbd.bt``) applies operator input and the viewer (``pbd.view``)
produces it, and the viewer may not import the engine.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Protocol


class Command(str, Enum):
    """What an operator can tell a run."""

    START = "start"
    YES = "yes"
    NO = "no"
    PAUSE = "pause"
    RESUME = "resume"
    STOP = "stop"


@dataclass(frozen=True)
class Question:
    """A Confirm step waiting for the operator's answer."""

    pointer: str
    label: str
    message: str


@dataclass(frozen=True)
class OperatorRequest:
    """One command from one input; ``by`` names the input for the report
    (``terminal``, ``viewer``, ``--yes``), ``reason`` says why a NO was given
    when no person gave it."""

    command: Command
    by: str
    reason: str = ""


@dataclass(frozen=True)
class RunState:
    """What an input may look at before it speaks: the run's status and open question."""

    status: str
    question: Question | None


class OperatorInput(Protocol):
    """A place operator input comes from. ``poll`` must not block: the engine calls it
    every tick, on the engine's thread (an input fed by other threads queues)."""

    def poll(self, state: RunState) -> Sequence[OperatorRequest]: ...


class AutoYes:
    """Answers every question yes at once (``pbd run --yes``, ``Engine(auto_confirm=True)``)."""

    def poll(self, state: RunState) -> Sequence[OperatorRequest]:
        if state.question is None:
            return ()
        return (OperatorRequest(Command.YES, "--yes"),)


class Unattended:
    """Nobody can answer: every question is answered no at once, with ``reason``.

    ``pbd run`` uses it when standard input is not a terminal and neither
    ``--yes`` nor ``--view`` gives the run an operator: a Confirm then fails
    immediately and says why, instead of waiting for its timeout.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason

    def poll(self, state: RunState) -> Sequence[OperatorRequest]:
        if state.question is None:
            return ()
        return (OperatorRequest(Command.NO, "nobody", self.reason),)

"""The ``lkm`` command line's contract: exit codes, one-line errors, Ctrl-C.

Exit status:

=====  ==================================================================
0      success; also ``lkm view`` stopped by Ctrl-C, its way of stopping
1      an internal error (a defect of lkm-pin): one line, and the
       traceback with ``--debug`` or ``LKM_DEBUG=1``
2      usage: a bad argument, input file or output path
3      tracking stopped before a singularity, an interference or a joint
       limit (``lkm track``: the rows reached are written; ``lkm solve``:
       no closed configuration on the branch, where the line stopped;
       ``lkm simulate``: the states simulated are summarised and written)
130    interrupted by Ctrl-C (SIGINT); what was finished is kept (the rows
       tracked, the samples drawn: written or summarised)
141    the output pipe was closed by its reader (``lkm track | head``)
143    terminated by SIGTERM; handled as Ctrl-C
=====  ==================================================================

Every error is one line on stderr, ``lkm COMMAND: error: ...``; no traceback
unless ``--debug`` (anywhere on the command line) or ``LKM_DEBUG=1`` (or
``true``, ``yes``, ``on``). :func:`lkm_pin.cli.main` applies it;
the subcommands (:mod:`lkm_pin.cli.commands`) use the exit codes and the
parser defined here. This module and ``lkm_pin.cli`` import nothing heavy: a
Ctrl-C that lands while Pinocchio loads is handled like any other.
"""

from __future__ import annotations

import argparse
import os
import signal
from collections.abc import Sequence
from types import FrameType
from typing import NoReturn

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_STOPPED = 3
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_PIPE = 128 + signal.SIGPIPE
EXIT_TERMINATED = 128 + signal.SIGTERM

#: Commands for which Ctrl-C is the normal end (exit 0): they serve until stopped.
SERVING_COMMANDS = ("view",)

_TRUE_WORDS = ("1", "true", "yes", "on")


class UsageError(Exception):
    """A command line argparse rejects, as one line."""

    def __init__(self, prog: str, message: str) -> None:
        super().__init__(message)
        self.prog = prog


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (raised, printed by :func:`main`)."""

    def error(self, message: str) -> NoReturn:
        """Raise the message as a :class:`UsageError` instead of printing usage and exiting."""
        raise UsageError(self.prog, message)


class Signals:
    """The last terminating signal received (SIGINT unless SIGTERM came), and whether one did.

    ``pending`` stays set after the KeyboardInterrupt is raised: a library that
    loses the exception (pyzmq can, in a blocking receive) cannot lose the
    request to stop, which a serving command checks before it serves.
    """

    received = signal.SIGINT
    pending = False


def on_signal(signum: int, frame: FrameType | None) -> None:
    """SIGINT and SIGTERM handler: remember the signal and unwind as Ctrl-C does."""
    Signals.received = signal.Signals(signum)
    Signals.pending = True
    raise KeyboardInterrupt


def interrupt_pending() -> bool:
    """Whether a Ctrl-C or SIGTERM came since the command started."""
    return Signals.pending


def debug_requested(argv: Sequence[str]) -> bool:
    """Whether tracebacks are wanted: ``--debug`` in argv or LKM_DEBUG set to a true word."""
    return "--debug" in argv or os.environ.get("LKM_DEBUG", "").strip().lower() in _TRUE_WORDS


def interrupt_status() -> int:
    """The exit status of an interrupted command: 130 for SIGINT, 143 for SIGTERM."""
    return EXIT_TERMINATED if Signals.received == signal.SIGTERM else EXIT_INTERRUPTED


def interrupt_words() -> str:
    """How the last interruption came, in words."""
    return "terminated (SIGTERM)" if Signals.received == signal.SIGTERM else "interrupted"


def command_word(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (before it is parsed), if any."""
    return next((a for a in argv if not a.startswith("-")), None)


def hold_signals() -> dict[int, object]:
    """Ignore further Ctrl-C and SIGTERM while the outcome is reported; the previous handlers."""
    held: dict[int, object] = {}
    for number in (signal.SIGINT, signal.SIGTERM):
        try:
            held[number] = signal.signal(number, signal.SIG_IGN)
        except ValueError:  # not the main thread (main() called from a thread)
            break
    return held


def release_signals(held: dict[int, object]) -> None:
    """Restore the handlers :func:`hold_signals` replaced."""
    for number, handler in held.items():
        signal.signal(number, handler)  # type: ignore[arg-type]

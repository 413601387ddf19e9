"""The ``lkm`` command line (see :mod:`lkm_pin.cli.contract` for its exit codes).

Only the standard library is imported here; the subcommands and the library
are imported inside :func:`main`, under its handling of Ctrl-C.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import sys
import traceback
from collections.abc import Sequence
from typing import NoReturn

from .contract import (
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_PIPE,
    EXIT_USAGE,
    SERVING_COMMANDS,
    Signals,
    UsageError,
    command_word,
    debug_requested,
    hold_signals,
    interrupt_status,
    interrupt_words,
    on_signal,
    release_signals,
)


def main(argv: Sequence[str] | None = None, *, last: bool = False) -> int:
    """Entry point of ``lkm``; returns the exit status (see :mod:`lkm_pin.cli.contract`).

    With ``last`` (the process ends after this call, as :func:`run` does), Ctrl-C
    and SIGTERM stay ignored once the command is done instead of getting their
    previous handlers back: a signal that comes while the process exits cannot
    interrupt the exit.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    word = command_word(args)
    name = [f"lkm {word}" if word else "lkm"]  # the command's name once parsed
    try:
        return _run(args, name, last)
    except KeyboardInterrupt:  # wherever it landed, including in _run's own handlers
        held = hold_signals()
        try:
            if word in SERVING_COMMANDS and Signals.received == signal.SIGINT:
                return EXIT_OK
            print(f"{name[0]}: {interrupt_words()}", file=sys.stderr)
            return interrupt_status()
        finally:
            release_signals(held)


def _run(argv: list[str], name: list[str], last: bool) -> int:
    debug = debug_requested(argv)
    Signals.received, Signals.pending = signal.SIGINT, False
    previous = {}
    try:
        with contextlib.suppress(ValueError):  # ValueError: not the main thread
            for number in (signal.SIGTERM, signal.SIGINT):
                previous[number] = signal.signal(number, on_signal)
        from .commands import build_parser

        args = build_parser().parse_args([a for a in argv if a != "--debug"])
        name[0] = f"lkm {args.command}"
        return int(args.func(args))
    except UsageError as exc:
        print(f"{exc.prog}: error: {exc} (see {exc.prog} --help)", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into a reader that stopped early (| head)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_PIPE
    except Exception as exc:
        if Signals.pending:  # the interrupt came first; this is what it broke (numpy, for one,
            raise KeyboardInterrupt from None  # turns one during its import into ImportError)
        from ..errors import LKMError

        if debug:
            traceback.print_exc()
        if isinstance(exc, LKMError):
            print(f"{name[0]}: error: {one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        print(
            f"{name[0]}: internal error: {type(exc).__name__}: {one_line(exc)} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_IGN if last else handler)


def run() -> NoReturn:
    """The ``lkm`` executable: exit with :func:`main`'s status.

    After a Ctrl-C or SIGTERM the process ends with ``os._exit`` once the exit
    handlers (servers, pools, temporary files) have run: CPython would
    otherwise end a process whose KeyboardInterrupt was handled by sending
    itself SIGINT, when the interrupt first surfaced in code that an extension
    module ran while it was imported.
    """
    status = main(last=True)
    if Signals.pending:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        atexit._run_exitfuncs()
        os._exit(status)
    sys.exit(status)


def one_line(exc: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    run()

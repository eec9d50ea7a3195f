"""The ``haptics`` command line.

Errors in what the user gave (a bad config file, a bad option value) print one line,
``haptics: error: ...``, and exit with status 2; no traceback. Output piped into a reader that
stops early (``haptics run wall | head -3``) ends the command quietly, with status 0. Ctrl-C
(SIGINT) in a command that does not handle it itself ends it with one line and status 130; during
the start-up (the imports and the parser), at the start-up's end.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

from estimation.errors import HapticsError

if TYPE_CHECKING:
    from haptics.cli.args import Parser

__all__ = ["main"]


def parser() -> Parser:
    """The command line's parser: each group's module registers its subcommands, each with a
    ``handler(args) -> int`` default."""
    # imported here, inside main's handling of Ctrl-C: importing them (NumPy, the registries, the
    # plug-ins) is most of a command's start-up
    from haptics.cli import export, link, run, stability, velocity
    from haptics.cli.args import Parser, VersionAction

    top = Parser(prog="haptics", description=__doc__.splitlines()[0])
    top.add_argument("--version", action=VersionAction, help="print the installed version (haptics X.Y.Z) and exit")
    sub = top.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in (run, velocity, stability, link, export):
        group.add_parsers(sub)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        try:
            with _start_up():
                args = parser().parse_args(argv)
            return _dispatch(args)
        finally:
            # what is still buffered is written here, inside the try, so that a reader gone
            # away raises BrokenPipeError now rather than when the interpreter exits
            sys.stdout.flush()
    except KeyboardInterrupt:
        return _interrupted()
    except BrokenPipeError:
        if not _stdout_closed():
            raise
        # the Python docs' recipe (signal module, "Note on SIGPIPE"): stdout onto os.devnull, so
        # that the interpreter's own flush at exit finds nothing to complain about
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return 0
    except Exception as error:
        # a compiled module whose import Ctrl-C interrupts fails with an error of its own, caused by
        # the KeyboardInterrupt (MuJoCo's: ImportError, "initialization failed")
        if _caused_by_interrupt(error):
            return _interrupted()
        raise


@contextlib.contextmanager
def _start_up() -> Iterator[None]:
    """The command line's start-up (its imports, the plug-ins, the parser: most of a second) with a
    Ctrl-C held until its end, then raised there: a KeyboardInterrupt raised inside an import can
    surface as another error (a compiled module's failed initialisation) or be lost (in an import
    lock's callback, "Exception ignored"). Only in the main thread, and over Python's own handler."""
    held: list[int] = []
    own = threading.current_thread() is threading.main_thread() \
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if own:
        signal.signal(signal.SIGINT, lambda signum, _frame: held.append(signum))
    try:
        yield
    finally:
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    if held:
        raise KeyboardInterrupt


def _interrupted() -> int:
    print("haptics: interrupted", file=sys.stderr)
    return 128 + signal.SIGINT


def _caused_by_interrupt(error: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among the causes of ``error``."""
    seen: set[int] = set()
    cause: BaseException | None = error
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def _dispatch(args: argparse.Namespace) -> int:
    try:
        return args.handler(args)
    except HapticsError as error:
        print(f"haptics: error: {error}", file=sys.stderr)
        return 2


def _stdout_closed() -> bool:
    """Whether the reader of stdout has gone: a BrokenPipeError from anything else (a pipe to a
    child process) is an error of its own and propagates."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # replaced by an object without a descriptor
        return False
    try:
        import select

        poller = select.poll()
    except (ImportError, AttributeError):  # no poll() on this platform: trust the error
        return True
    poller.register(fd, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))


if __name__ == "__main__":
    sys.exit(main())

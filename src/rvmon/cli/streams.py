"""The process's edges: closed standard streams, a reader that goes away, signals.

Exit status on these edges: 141 when the reader of standard output went away
(``rvmon run ... | head``, as a shell reports SIGPIPE), 130 on Ctrl-C, 143 on
SIGTERM, 1 when a standard stream the command needs is closed.
"""

from __future__ import annotations

import errno
import os
import signal
import sys

EXIT_PIPE, EXIT_INTERRUPT, EXIT_TERMINATED = 141, 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is: outputs in progress are abandoned whole, workers stopped."""


class _Closed:
    """A standard stream that was closed when rvmon started: using it is an error that says so."""

    def __init__(self, name: str):
        self.name = name

    def _fail(self, *args, **kwargs):
        raise OSError(errno.EBADF, f"{self.name} is closed")

    write = read = readline = fileno = _fail

    def flush(self) -> None:  # nothing was written; also called at the interpreter's exit
        pass

    def isatty(self) -> bool:
        return False

    @property
    def buffer(self):
        self._fail()


def guard_std_streams() -> None:
    """Hold descriptors 0-2 open (on /dev/null where closed), so no file rvmon opens takes their place
    and no child inherits it as its output; a closed stdin or stdout fails where it is used, and a closed
    stderr is silent."""
    closed = []
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            closed.append(fd)
    for fd in closed:
        null = os.open(os.devnull, os.O_RDWR)
        if null != fd:
            os.dup2(null, fd)
            os.close(null)
    if 0 in closed or sys.stdin is None:
        sys.stdin = _Closed("standard input")  # type: ignore[assignment]
    if 1 in closed or sys.stdout is None:
        sys.stdout = _Closed("standard output")  # type: ignore[assignment]
    if 2 in closed or sys.stderr is None:
        sys.stderr = open(os.devnull, "w")


#: Set by the first SIGINT or SIGTERM: an ImportError raised after it is the interrupt's doing.
received: list[int] = []


#: How often a signal that came during an import looks again for the import's end (seconds).
_RETRY_S = 0.005


def _importing(frame) -> bool:
    """Whether ``frame`` runs inside an import: an exception raised there can reach a C extension's
    initialisation (numpy's), which prints it as a traceback before it turns it into an ImportError."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _stop(frame) -> None:
    """Raise the first signal's exception here, or, inside an import, once the import is over (polled
    with SIGALRM every few milliseconds: the interrupt is late by at most the import's rest)."""
    if _importing(frame):
        signal.signal(signal.SIGALRM, lambda _signum, later: _stop(later))
        signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
        return
    raise Terminated() if received[0] == signal.SIGTERM else KeyboardInterrupt()


def _terminate(signum, frame) -> None:
    received.append(signum)
    _stop(frame)


def _interrupt(signum, frame) -> None:
    received.append(signum)
    _stop(frame)


def handle_sigterm() -> None:
    """SIGTERM stops rvmon as Ctrl-C does (cleanup runs, then exit 143)."""
    signal.signal(signal.SIGTERM, _terminate)


def handle_sigint() -> None:
    """Ctrl-C as Python's default (KeyboardInterrupt), but noted, for :func:`interrupted_import`."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupt)


def quiet_broken_pipe() -> None:
    """After EPIPE on standard output: nothing more goes there, and the interpreter's last flush stays silent."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
    except OSError:
        pass


def interrupted(error: KeyboardInterrupt) -> tuple[str, int]:
    """The line said on an interrupt, and the exit status."""
    terminated = isinstance(error, Terminated) or (received and received[0] == signal.SIGTERM)
    what = "terminated (SIGTERM)" if terminated else "interrupted"
    text = f"rvmon: {what}; outputs not finished were not written (each output file is written whole or not at all)"
    return text, EXIT_TERMINATED if terminated else EXIT_INTERRUPT


def interrupted_import(error: BaseException) -> bool:
    """An ImportError that an interrupt during the import caused: its chain holds a KeyboardInterrupt, or a
    signal came (numpy's C API prints the interrupt and raises a new ImportError without it)."""
    if received:
        return True
    seen: set[int] = set()
    cause: BaseException | None = error
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False

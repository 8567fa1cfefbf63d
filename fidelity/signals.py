"""SIGTERM and SIGHUP handled like Ctrl-C (issue 10).

``timeout``, Slurm (``scancel``, the end of a job's time limit), ``docker stop`` and a closed
terminal stop a process with SIGTERM or SIGHUP, whose default action kills Python without running
any cleanup: no summary.json, recordings left as ``.partial``. Inside :func:`handled` (installed by
``fidelity.cli.main`` around every subcommand) these signals raise :class:`Interrupted`, a
``KeyboardInterrupt`` subclass, so they take exactly the path Ctrl-C takes: the run driver writes
its summary (status ``interrupted``), the recorders' context managers close and rename their files,
the sweep engine keeps finished points, and the CLI exits with code 130 (the one "interrupted,
resume with --resume" code, whichever of SIGINT, SIGTERM or SIGHUP arrived; the message names it).

SIGINT raises on every delivery (a second Ctrl-C still abandons a slow cleanup, as before);
SIGTERM/SIGHUP raise once, later ones are ignored so that the cleanup they triggered can finish
(a batch system that wants the process gone sends SIGKILL after its grace period). A signal that
is ignored when the block starts (``nohup``: SIGHUP; a background job of a script: SIGINT) stays
ignored.

Python runs signal handlers between bytecodes of the main thread, i.e. between integration chunks
(a compiled chunk is not interrupted; chunks take about a second).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Iterator

__all__ = ["Interrupted", "handled", "received", "check", "signal_name"]


class Interrupted(KeyboardInterrupt):
    """Raised by the handler of SIGINT, SIGTERM or SIGHUP; ``signum`` is the signal number."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"received {signal_name(signum)}")


_received: list[int] = []


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def received() -> int | None:
    """The first signal received inside :func:`handled` (None if none)."""
    return _received[0] if _received else None


_undelivered: list[int] = []


def _handler(signum, frame):  # noqa: ARG001 - signal handler signature
    first_of_kind = signum not in _received
    _received.append(signum)
    if signum == signal.SIGINT or first_of_kind:
        raise Interrupted(signum)


def _unraisable(hook):
    """sys.unraisablehook that remembers a swallowed :class:`Interrupted` for :func:`check`."""
    def h(unraisable):
        if isinstance(unraisable.exc_value, Interrupted):
            _undelivered[:] = [unraisable.exc_value.signum]
            return
        hook(unraisable)
    return h


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived whose exception may have been lost.

    Python runs a signal handler wherever the main thread happens to be; when that is a callback
    from C (numba's compiler calls back into Python through ctypes) the handler's exception is
    reported to ``sys.unraisablehook`` and swallowed. Inside :func:`handled` that hook records it,
    and the run driver calls this at every chunk boundary (fidelity.run.iter_chunks), so such a
    signal still stops the run at the next chunk.
    """
    if _undelivered:
        signum = _undelivered.pop()
        raise Interrupted(signum)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Install the handlers for the duration of the block (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    old = {}
    del _received[:]
    del _undelivered[:]
    for s in sigs:
        try:
            if signal.getsignal(s) is signal.SIG_IGN:  # respect nohup / a background job's ignored SIGINT
                continue
            old[s] = signal.signal(s, _handler)
        except (ValueError, OSError):  # pragma: no cover - not settable here
            pass
    old_hook = sys.unraisablehook
    sys.unraisablehook = _unraisable(old_hook)
    try:
        yield
    finally:
        sys.unraisablehook = old_hook
        for s, h in old.items():
            signal.signal(s, h)
        del _received[:]
        del _undelivered[:]

"""One part of an identification computed in a forked process beside the caller.

The z axis is identified from its own runs alone, so on a machine with two or more cores it
can be fitted while x and y are (:class:`~.identify.ModelIdentifier`, ``n_jobs``). A fork
copies the dataset and the fitted state for free, and the child's answer comes back pickled
through a pipe; the numbers are those of the same function run in the caller.

Forking is only safe where no other thread can hold a lock the child would need (a MAVLink
reader, a dask worker's pool, a progress bar's refresh thread): :func:`can_fork` says whether
this process is such a place.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
import threading
from collections.abc import Callable
from typing import Any


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def can_fork() -> bool:
    """True where a fork is safe and useful: Linux (macOS's system libraries are not
    fork-safe), two or more usable cores, this thread the process's only one, and not a
    daemonic process (multiprocessing refuses children there: dask's worker processes)."""
    return (
        sys.platform.startswith("linux")
        and usable_cores() >= 2
        and threading.active_count() == 1
        and not multiprocessing.current_process().daemon
    )


class Beside:
    """``fn()`` computed in a forked child; :meth:`result` waits for it.

    Parameters
    ----------
    fn : callable
        Called without arguments in the child; its return value must pickle. An exception it
        raises is raised again by :meth:`result`.
    """

    def __init__(self, fn: Callable[[], Any]) -> None:
        ctx = multiprocessing.get_context("fork")
        self._receive, send = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_serve, args=(fn, send), daemon=True)
        self._process.start()
        send.close()  # the child holds the sending end: EOF here once it has gone
        self._answer: tuple[bool, Any] | None = None

    def result(self) -> Any:
        """The child's return value (its exception raised here); waits for it."""
        if self._answer is None:
            try:
                self._answer = self._receive.recv()
            except EOFError:
                self._process.join()
                code = self._process.exitcode
                self._answer = (False, RuntimeError(f"the forked fit died (exit status {code})"))
            finally:
                self._receive.close()
            self._process.join()
        ok, value = self._answer
        if not ok:
            raise value
        return value

    def cancel(self) -> None:
        """Stop the child if it still runs (its answer is no longer wanted)."""
        if self._answer is None and self._process.is_alive():
            self._process.kill()
        self._process.join()
        self._receive.close()


def _serve(fn: Callable[[], Any], send: Any) -> None:
    try:
        answer = (True, fn())
    except BaseException as exc:  # every failure, Ctrl-C included, is the caller's to raise
        answer = (False, exc)
    try:
        try:
            send.send(answer)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:  # unpicklable
            send.send((False, RuntimeError(f"the forked fit failed: {answer[1]!r} ({exc})")))
    except BrokenPipeError:  # the caller has gone or cancelled: nobody is listening
        pass
    finally:
        send.close()

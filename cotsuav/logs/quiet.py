"""Silence a library that prints to the process's stdout / stderr (pymavlink's DataFlash
reader writes a line per corrupt byte, from Python and from C)."""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys
import tempfile
from collections.abc import Iterator


@contextlib.contextmanager
def silenced() -> Iterator[None]:
    """Route file descriptors 1 and 2, ``sys.stdout`` and ``sys.stderr`` to a scratch file
    for the duration of the block; everything printed there is dropped."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with tempfile.TemporaryFile() as sink:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with (
                contextlib.redirect_stdout(io.StringIO()),
                contextlib.redirect_stderr(io.StringIO()),
            ):
                yield
        finally:
            _flush_c_stdio()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _flush_c_stdio() -> None:
    """Flush the C library's buffered streams (a C extension's printf) into the sink."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)

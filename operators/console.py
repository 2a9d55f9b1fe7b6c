"""What the command line prints: its own lines, ``footfall: ...``, and none of Blender's.

Blender prints from C (its log's ``Read blend: ...``, operator reports such as ``Info: Saved
copy as ...``, file-format errors) straight to file descriptors 1 and 2, which no Python stream
reaches. So while a command runs, those descriptors point at an unnamed temporary file (gone
with the process, whatever ends it), and Footfall's own lines go to the streams the command was
started with. What Blender said is shown when it could not read a file; ``--verbose`` lets all
of it through.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys
import tempfile

ERROR_PREFIX = "footfall: error: "
# How Blender's kept-back lines are shown, when they are: still one of Footfall's lines.
BLENDER_PREFIX = "footfall: blender: "


class Console:
    """Where Footfall's lines go, and what Blender printed meanwhile (when it is kept back)."""

    def __init__(self, out, err, kept=None):
        self.out, self.err, self._kept = out, err, kept

    def say(self, line: str) -> None:
        print(line, file=self.out, flush=True)

    def error(self, text: str) -> None:
        print(f"{ERROR_PREFIX}{text}", file=self.err, flush=True)

    def mark(self) -> int:
        """A place in Blender's output, for :meth:`show_blender_output_since`."""
        if self._kept is None:
            return 0
        _flush_everything()
        return os.fstat(self._kept.fileno()).st_size

    def show_blender_output_since(self, mark: int) -> None:
        """Show, on stderr, what Blender printed since ``mark`` (when it was kept back)."""
        if self._kept is None:
            return
        _flush_everything()
        self._kept.seek(mark)
        for line in self._kept.read().decode("utf-8", "replace").splitlines():
            if line.strip():
                print(f"{BLENDER_PREFIX}{line.rstrip()}", file=self.err, flush=True)
        self._kept.seek(0, io.SEEK_END)


def _flush_everything() -> None:
    """Flush Python's streams and C's stdio buffers, so nothing written before a switch of
    file descriptors comes out after it."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)  # NULL: every C output stream


def _stream_beside(stream, descriptor: int, saved: int):
    """A stream to what ``stream`` writes to, unaffected by redirecting ``descriptor``: a new
    one on the saved copy of the descriptor where ``stream`` writes to it, else ``stream``
    itself (a test's capture, say, which no descriptor backs)."""
    try:
        backed = stream.fileno() == descriptor
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        backed = False
    if not backed:
        return stream
    return open(saved, "w", encoding=getattr(stream, "encoding", None) or "utf-8",
                errors="replace", closefd=False, buffering=1)


@contextlib.contextmanager
def blender_output_kept_back(verbose: bool):
    """While the block runs, Blender's output (descriptors 1 and 2) goes to an unnamed temporary
    file; yields the :class:`Console` that Footfall prints through."""
    if verbose:
        yield Console(sys.stdout, sys.stderr)
        return
    _flush_everything()
    try:
        saved = os.dup(1), os.dup(2)
    except OSError:  # no standard descriptors at all: there is nothing to keep back from
        yield Console(sys.stdout, sys.stderr)
        return
    kept = tempfile.TemporaryFile(buffering=0)
    console = Console(_stream_beside(sys.stdout, 1, saved[0]),
                      _stream_beside(sys.stderr, 2, saved[1]), kept)
    os.dup2(kept.fileno(), 1)
    os.dup2(kept.fileno(), 2)
    try:
        yield console
    finally:
        _flush_everything()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for stream in (console.out, console.err):
            if stream not in (sys.stdout, sys.stderr):
                stream.close()
        for descriptor in saved:
            os.close(descriptor)
        kept.close()

"""Temporary files and folders, named for the process that writes them.

A Footfall temporary carries its writer's host and process id in its name:
``.shot.footfall-ws1-51813-0b8e1f2a.blend`` is ``shot.blend`` being written by process 51813 on
host ``ws1`` (``…blend@`` is Blender's own half-written file of it), and
``footfall-ws1-51813-0b8e1f2a.batch`` a batch's working folder. So a temporary that a killed
process left behind can be told from one that a live bake, a ``--jobs`` child, a second batch
or a farm worker is still writing: a temporary is *abandoned* only when it was written on this
host by a process that no longer runs. A folder that other processes write into (a batch's,
whose children bake on after their batch is killed) names them too, with a ``writer-PID``
file each, and is abandoned only when none of them runs either. Nothing else is ever
removed, so files written from another host into a shared folder stay, and so does
everything on Windows, where this module does not look for processes.

No bpy here: the batch runner and the tools' set-up use it too.
"""

from __future__ import annotations

import os
import pathlib
import re
import secrets
import shutil
import socket

HOST = re.sub(r"[^A-Za-z0-9.-]", "-", socket.gethostname()) or "localhost"
# The writer's mark is the last "footfall-HOST-PID-TOKEN" of a name (an output named like a
# temporary keeps its own); a suffix and Blender's "@" may follow it.
_MARKED = re.compile(
    r"^(?:.*\.)?footfall-(?P<host>[A-Za-z0-9.-]+)-(?P<pid>\d+)-[0-9a-f]{8}(?:\.[^.@]+)?@?$"
)


def new_mark() -> str:
    """``footfall-HOST-PID-TOKEN`` for this process; the token makes each mark unique."""
    return f"footfall-{HOST}-{os.getpid()}-{secrets.token_hex(4)}"


def temporary_file(final: pathlib.Path, mark: str | None = None) -> pathlib.Path:
    """Where to write ``final`` before it is renamed into place: beside it, so the rename
    stays on one file system; hidden; with its suffix, which Blender wants on a .blend."""
    return final.with_name(f".{final.stem}.{mark or new_mark()}{final.suffix}")


def temporary_folder(parent: pathlib.Path, kind: str) -> pathlib.Path:
    """A new private folder ``footfall-HOST-PID-TOKEN.<kind>`` in ``parent``."""
    path = parent / f"{new_mark()}.{kind}"
    path.mkdir(mode=0o700)
    return path


def add_writer(folder: pathlib.Path, pid: int) -> None:
    """Note that process ``pid`` (on this host) writes into ``folder``, a temporary folder:
    it stays while that process runs, even once the folder's own process is gone."""
    (folder / f"{_WRITER}{pid}").touch()


_WRITER = "writer-"


def holding_folders(paths) -> list[pathlib.Path]:
    """The Footfall temporary folder nearest above each of ``paths`` that is a file in one:
    what a child started with those files needs while it runs (the development tools start a
    batch's children from the extension linked into their own temporary folder)."""
    found = []
    for path in map(pathlib.Path, paths):
        if not path.is_file():
            continue
        folder = next((f for f in path.absolute().parents if _MARKED.match(f.name)), None)
        if folder is not None and folder not in found:
            found.append(folder)
    return found


def _writers(folder: pathlib.Path) -> list[int]:
    """The processes :func:`add_writer` noted in ``folder``."""
    try:
        names = [entry.name for entry in folder.iterdir()]
    except OSError:
        return []
    return [int(name[len(_WRITER):]) for name in names if name.startswith(_WRITER) and name[len(_WRITER):].isdigit()]


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists on this host (a zombie counts, the safe way)."""
    if os.name == "nt" or pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)  # signal 0: only asks whether it could be signalled
    except ProcessLookupError:
        return False
    except OSError:  # it exists, as another user's process
        return True
    return True


def is_abandoned(path: pathlib.Path) -> bool:
    """A Footfall temporary written on this host by a process that no longer runs (nor any
    process noted as writing into it, for a folder)."""
    marked = _MARKED.match(path.name)
    if not marked or marked["host"] != HOST or _running(int(marked["pid"])):
        return False
    return not (path.is_dir() and not path.is_symlink() and any(_running(pid) for pid in _writers(path)))


def remove_abandoned(folder: pathlib.Path) -> list[pathlib.Path]:
    """Remove the abandoned temporaries directly in ``folder``; returns those removed."""
    try:
        entries = sorted(folder.iterdir())
    except OSError:  # no folder yet: nothing left in it
        return []
    removed = []
    for path in entries:
        if not is_abandoned(path):
            continue
        try:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        except FileNotFoundError:  # another process removed it first
            continue
        except OSError:  # not ours to remove after all (permissions): leave it
            continue
        removed.append(path)
    return removed

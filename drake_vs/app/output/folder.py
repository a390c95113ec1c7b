"""Results folders written atomically: a run writes into a fresh folder beside ``--out`` and
moves it into place only when every file is written.

So an interrupted run (Ctrl-C while simulating or while writing) leaves the previous
results untouched and no mix of two runs, and a run into a folder of an earlier run
replaces all of it (no stale ``joints.png`` from a robot run under a free-flying one).
The folder is checked before anything is simulated.  An existing folder is replaced only
when it is empty or was written by drake-vs (it holds the :data:`MARKER` file): never a
folder of the user's own files.
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile

#: the file that marks a folder as drake-vs results (written into every results folder)
MARKER = ".drake-vs-results"


class OutputError(ValueError):
    """The ``--out`` folder cannot be used; the message says why."""


def check_out_dir(path: str) -> str:
    """The absolute path of a usable results folder ``path``, or OutputError naming ``--out``."""
    if not isinstance(path, str) or not path.strip():
        raise OutputError("--out: give a folder name (got an empty string)")
    full = resolve_link(path)
    if os.path.exists(full):
        if not os.path.isdir(full):
            raise OutputError(f"--out {path}: exists and is not a folder")
        entries = os.listdir(full)
        if entries and MARKER not in entries:
            raise OutputError(f"--out {path}: exists and holds files that drake-vs did not write; "
                              "give a new or empty folder")
    ancestor = os.path.dirname(full)
    while not os.path.exists(ancestor):
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        raise OutputError(f"--out {path}: '{ancestor}' is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"--out {path}: cannot write in '{ancestor}' (permission denied)")
    return full


def resolve_link(path: str) -> str:
    """The absolute path of ``--out`` ``path``; where it is a symbolic link, the folder it names.
    OutputError for a link to nothing, a loop of links, or a link to a file: found before any
    work, not when the results are moved into place."""
    full = os.path.abspath(path)
    if not os.path.islink(full):
        return full
    try:
        target = os.path.realpath(full, strict=True)
    except OSError as ex:
        why = ("a loop of symbolic links" if ex.errno == errno.ELOOP else
               f"a symbolic link to '{os.readlink(full)}', which does not exist")
        raise OutputError(f"--out {path}: is {why}; give a folder") from None
    if not os.path.isdir(target):
        raise OutputError(f"--out {path}: is a symbolic link to '{target}', not a folder")
    return target


@contextlib.contextmanager
def staged(path: str):
    """Yield a fresh folder to write into; on success it replaces ``path``, on any
    exception (KeyboardInterrupt included) it is removed and ``path`` is left as it was.  An
    OSError while writing or moving the folder into place (the disk full, a read-only or
    immutable folder) becomes an OutputError naming ``--out``, the file and the cause."""
    full = check_out_dir(path)
    parent, name = os.path.split(full)
    try:
        os.makedirs(parent, exist_ok=True)
        remove_abandoned(parent, name)
        stage = tempfile.mkdtemp(prefix=f".{name}.partial-{os.getpid()}-", dir=parent)
    except OSError as ex:
        raise OutputError(f"--out {path}: cannot create a folder there ({ex.strerror})") from None
    old = None
    try:
        with open(os.path.join(stage, MARKER), "w", encoding="utf-8") as f:
            f.write("written by drake-vs; the folder is replaced whole by the next run into it\n")
        yield stage
        if os.path.exists(full):
            old = tempfile.mkdtemp(prefix=f".{name}.old-{os.getpid()}-", dir=parent)
            os.rmdir(old)
            os.rename(full, old)
        os.rename(stage, full)
    except BaseException as ex:
        shutil.rmtree(stage, ignore_errors=True)
        if old is not None and not os.path.exists(full):
            os.rename(old, full)                     # the earlier results back in place
        if isinstance(ex, OSError):
            where = f" {ex.filename}" if ex.filename else ""
            raise OutputError(f"--out {path}: could not write the results ({ex.strerror or ex}{where}); "
                              "an earlier results folder there is untouched") from None
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def remove_abandoned(parent: str, name: str) -> None:
    """Remove the staged files and folders of ``name`` that a killed run left in ``parent`` (a
    SIGKILL leaves ``.NAME.partial-PID-*`` / ``.NAME.old-PID-*`` behind): those whose process no
    longer runs.  (The results folder's and the recordings' staging, :mod:`recorded_streams`.)"""
    for entry in os.listdir(parent):
        for kind in (".partial-", ".old-"):
            head = f".{name}{kind}"
            if not entry.startswith(head):
                continue
            pid = entry[len(head):].split("-", 1)[0]
            if pid.isdigit() and not _running(int(pid)):
                remove_path(os.path.join(parent, entry))


def remove_path(path: str) -> None:
    """Remove a file or a folder tree, quietly (a link is unlinked, not followed)."""
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            os.unlink(path)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:              # another user's process: it runs
        return True
    return True


def moved(paths: list[str], stage: str, final: str) -> list[str]:
    """``paths`` inside ``stage`` as they are after the stage became ``final``."""
    return [os.path.join(final, os.path.relpath(p, stage)) for p in paths]


__all__ = ["MARKER", "OutputError", "check_out_dir", "resolve_link", "staged", "moved"]

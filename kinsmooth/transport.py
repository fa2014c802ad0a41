"""Results of worker processes handed over through shared memory: :func:`pack`, :func:`unpack`.

A piece of a search's work returns megabytes of arrays (a Panda batch of 32 runs: 20 MB). Pickled through
the pipe of a process pool, they cost the receiving process about 3 ms a MB. Instead the worker writes the
arrays' bytes (pickle protocol 5's out-of-band buffers) into a file of a folder in memory (``/dev/shm``),
and only the rest of the pickle goes through the pipe; this process maps the file (copy-on-write) and the
arrays are views of it, not copies. The file is removed as soon as it is mapped (the memory lives on while
an array of it does), and the folder with whatever is left in it (a piece stopped half-way) when the
workers close, or, if this process was killed first, when the next search starts. Where there is no such
folder, where a file would take more than half the room left in it, or where writing fails, the result is
pickled whole.
"""

from __future__ import annotations

import mmap
import os
import pickle
import shutil
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

#: Folder in memory the shared files are made in (Linux).
SHARED_ROOT = Path("/dev/shm")
#: The shared folders' names: this, the pid of the search's process, a dash and a random part.
PREFIX = "kinsmooth-"
#: Each buffer starts at a multiple of this many bytes of the file (aligned for any dtype).
ALIGN = 64


class Packed(NamedTuple):
    """A pickled result: ``data``, the pickle; ``file``, the shared file holding its out-of-band buffers at
    ``spans`` ``(offset, size)`` [bytes] (``None``: all in ``data``)."""

    data: bytes
    file: str | None = None
    spans: tuple[tuple[int, int], ...] = ()


def shared_folder() -> str | None:
    """A new private folder in memory for one search's shared files, or ``None`` where there is none; the
    folders of searches whose process is gone (killed before it could remove them) are removed first."""
    if not (SHARED_ROOT.is_dir() and os.access(SHARED_ROOT, os.W_OK)):
        return None
    for folder in SHARED_ROOT.glob(f"{PREFIX}*-*"):
        if not _running(folder.name[len(PREFIX):].split("-")[0]):
            remove_folder(str(folder))
    try:
        return tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-", dir=SHARED_ROOT)
    except OSError:
        return None


def _running(pid: str) -> bool:
    """Whether the process ``pid`` (a folder name's digits) is alive; not for a name that is no pid."""
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:  # another user's
        return True
    return True


def remove_folder(folder: str | None) -> None:
    """Remove a folder of :func:`shared_folder` and the files left in it."""
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def pack(value: Any, folder: str | None) -> Packed:
    """``value`` pickled, its arrays' bytes written to a new file of ``folder`` (``None``, or where the
    file would take more than half the room left there: all in the pickle)."""
    buffers: list[pickle.PickleBuffer] = []
    data = pickle.dumps(value, protocol=5, buffer_callback=buffers.append)
    if not buffers:
        return Packed(data)
    spans, end = [], 0
    for buffer in buffers:
        size = buffer.raw().nbytes
        spans.append((end, size))
        end += -(-size // ALIGN) * ALIGN
    file = _written(folder, [buffer.raw() for buffer in buffers], spans, end) if folder and end else None
    if file is None:
        return Packed(pickle.dumps(value, protocol=5))
    return Packed(data, file, tuple(spans))


def _written(folder: str, chunks: list[memoryview], spans: list[tuple[int, int]], end: int) -> str | None:
    """A new file of ``folder`` with the ``chunks`` at the ``spans``' offsets, ``end`` bytes long; ``None``
    where there is not twice that room left, or writing it failed (nothing left behind)."""
    file = None
    try:
        if 2 * end > shutil.disk_usage(folder).free:
            return None
        fd, file = tempfile.mkstemp(dir=folder)
        with open(fd, "wb") as out:
            for (start, _), chunk in zip(spans, chunks, strict=True):
                out.seek(start)
                out.write(chunk)
            out.truncate(end)
        return file
    except OSError:
        if file is not None:
            os.unlink(file)
        return None


def unpack(packed: Packed) -> Any:
    """The value of :func:`pack`, its arrays views of the shared file (mapped copy-on-write, so writable),
    which is removed."""
    if packed.file is None:
        return pickle.loads(packed.data)
    try:
        with open(packed.file, "rb") as source:
            memory = mmap.mmap(source.fileno(), 0, access=mmap.ACCESS_COPY)
    finally:
        os.unlink(packed.file)
    view = memoryview(memory)
    return pickle.loads(packed.data, buffers=[view[start:start + size] for start, size in packed.spans])

"""Results of worker processes handed over through shared memory: :func:`pack`, :func:`unpack`.

A piece of a search's work returns megabytes of arrays (a Panda batch of 32 runs: 20 MB). Pickled through
the pipe of a process pool, they cost the receiving process about 3 ms a MB. Instead the worker writes the
arrays' bytes (pickle protocol 5's out-of-band buffers) into a file of a folder in memory (``/dev/shm``),
and only the rest of the pickle goes through the pipe; this process maps the file (copy-on-write) and the
arrays are views of it, not copies. The file is removed as soon as it is mapped (the memory lives on while
an array of it does, and counts against the size of ``/dev/shm``), and the folder with whatever is left in
it (a piece stopped half-way, one never taken) when the workers close, or, if this process was killed
first, when the next search starts workers. Where there is no such folder, where a file would take more
than half the room left in it, or where writing fails, the result is pickled whole.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import pickle
import shutil
import stat
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple

#: Folder in memory the shared files are made in (Linux).
SHARED_ROOT = Path("/dev/shm")
#: The shared folders' names: this and a random part.
PREFIX = "kinsmooth-"
#: Each shared folder's lock file, held while its search's processes live.
LOCK = "lock"
#: A shared folder younger than this [s] is never taken for abandoned (it may be being made).
FRESH = 60.0
#: Each buffer starts at a multiple of this many bytes of the file (aligned for any dtype).
ALIGN = 64


class Packed(NamedTuple):
    """A pickled result: ``data``, the pickle; ``file``, the shared file holding its out-of-band buffers at
    ``spans`` ``(offset, size)`` [bytes] (``None``: all in ``data``)."""

    data: bytes
    file: str | None = None
    spans: tuple[tuple[int, int], ...] = ()


class SharedFolder:
    """A private folder in memory for one search's shared files (``path``), locked (``flock`` on its lock
    file) while the search's processes live: the lock, not a pid, tells a live folder from an abandoned one,
    in any pid namespace sharing ``/dev/shm``."""

    def __init__(self, path: str, lock: int):
        self.path, self._lock = path, lock

    def remove(self) -> None:
        """Remove the folder and the files left in it, and let go of its lock."""
        shutil.rmtree(self.path, ignore_errors=True)
        os.close(self._lock)


def shared_folder() -> SharedFolder | None:
    """A new :class:`SharedFolder`, or ``None`` where there is no folder in memory (or no ``flock``); this
    user's folders abandoned by a search that was killed before it could remove them go first."""
    try:
        import fcntl
    except ImportError:  # not a POSIX system
        return None
    if not (SHARED_ROOT.is_dir() and os.access(SHARED_ROOT, os.W_OK)):
        return None
    for folder in SHARED_ROOT.glob(f"{PREFIX}*"):
        if _abandoned(folder, fcntl):
            shutil.rmtree(folder, ignore_errors=True)
    path = lock = None
    try:
        path = tempfile.mkdtemp(prefix=PREFIX, dir=SHARED_ROOT)
        lock = os.open(os.path.join(path, LOCK), os.O_CREAT | os.O_RDWR, 0o600)
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        if lock is not None:
            os.close(lock)
        if path is not None:
            shutil.rmtree(path, ignore_errors=True)
        return None
    return SharedFolder(path, lock)


def _abandoned(folder: Path, fcntl) -> bool:
    """Whether ``folder`` is one of this user's shared folders whose search is gone: its lock file can be
    locked (one without a lock file counts once it is older than :data:`FRESH`: it is being made)."""
    try:
        info = folder.lstat()
        if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid():
            return False
        try:
            fd = os.open(folder / LOCK, os.O_RDWR | os.O_NOFOLLOW)
        except FileNotFoundError:
            return time.time() - info.st_mtime > FRESH
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        finally:
            os.close(fd)
        return True
    except OSError:
        return False


def pack(value: Any, folder: str | None) -> Packed:
    """``value`` pickled, its arrays' bytes written to a new file of ``folder`` (``None``, or where the
    file would take more than half the room left there: all in the pickle)."""
    if folder is None:
        return Packed(pickle.dumps(value, protocol=5))
    buffers: list[pickle.PickleBuffer] = []
    data = pickle.dumps(value, protocol=5, buffer_callback=buffers.append)
    if not buffers:
        return Packed(data)
    chunks, spans, end = [buffer.raw() for buffer in buffers], [], 0
    for chunk in chunks:
        spans.append((end, chunk.nbytes))
        end += -(-chunk.nbytes // ALIGN) * ALIGN
    file = _written(folder, chunks, spans, end) if end else None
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
            with contextlib.suppress(OSError):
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
        discard(packed)
    view = memoryview(memory)
    return pickle.loads(packed.data, buffers=[view[start:start + size] for start, size in packed.spans])


def discard(packed: Packed) -> None:
    """Remove the shared file of a packed value (one that will not be unpacked, or is mapped already)."""
    if packed.file is not None:
        with contextlib.suppress(OSError):
            os.unlink(packed.file)

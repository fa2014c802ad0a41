"""Atomic output files: nothing half-written, no mix of two runs, nothing but regular files replaced.

- One file (:func:`write_file`) is written to a hidden temporary file in its folder and renamed into place.
- A set of files (:func:`write_outputs`, e.g. ``trajectory.csv`` + ``report.json``) is written into a
  fresh hidden folder next to the destination, which then takes the destination's place in one atomic
  exchange (Linux ``renameat2(RENAME_EXCHANGE)``): a reader, or a kill at any moment, sees the old set or
  the new set, never a mix. Other entries of the destination folder are carried over (files by hard
  link before the exchange, subfolders moved after it). A shared folder (not owned by this user, sticky
  like /tmp, a mount point, or holding sockets or pipes) is never swapped, nor where the file system
  cannot exchange: there the files are renamed one by one (a shared folder's from a staging folder inside
  it: a mount point's parent is another file system).
- Only regular files are ever replaced: a device node, a symlink or a folder where an output goes is
  refused (:class:`OutputError`).
- Temporary files and folders carry the writer's process id; those of a process that no longer runs
  (e.g. killed by SIGKILL) are removed by the next write into the same place.
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path as FilePath

from ..errors import OutputError

#: Permissions of the files written (owner read/write, everyone read), as an ordinary ``open`` gives.
FILE_MODE = 0o644
_TMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[A-Za-z0-9_]+\.tmp$")
_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


# -- checks (before any work) ------------------------------------------------------------------------
def _existing_ancestor(path: FilePath) -> FilePath:
    path = FilePath(os.path.abspath(path))
    while not os.path.lexists(path):
        path = path.parent
    return path


def _check_parent(option: str, target: FilePath, probe: bool = True) -> None:
    ancestor = _existing_ancestor(target.parent)
    if not ancestor.is_dir():
        raise OutputError(f"{option} {target}: {ancestor} exists and is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {target}: folder {ancestor} is not writable")
    if probe:
        _probe(option, target, ancestor)


def _probe(option: str, target: FilePath, folder: FilePath) -> None:
    """Refuse ``target`` where ``folder`` takes no new file or its file system is full: what access()
    cannot tell (/proc, a read-only or full file system, root's writes)."""
    try:
        _hidden_tmp(folder, target.name).unlink()  # named as write_file's: a leftover is cleaned up
        full = _full(folder)
    except OSError as exc:
        raise OutputError(f"{option} {target}: cannot create files in {folder} "
                          f"({exc.strerror or exc})") from None
    if full:
        raise OutputError(f"{option} {target}: the file system of {folder} is full")


def _full(folder: FilePath) -> bool:
    """Whether the file system of ``folder`` has no block left for this user (root may use the reserved
    ones; a file system that reports no blocks at all, as some FUSE ones do, is not full)."""
    st = os.statvfs(folder)
    free = st.f_bfree if getattr(os, "geteuid", lambda: -1)() == 0 else st.f_bavail
    return st.f_blocks > 0 and free == 0


def check_file(option: str, file: str | os.PathLike, probe: bool = True) -> None:
    """Refuse an output file whose place holds something other than a regular file, or is not writable
    (with ``probe``, also where no file can be created, or the file system is full)."""
    file = FilePath(file)
    if os.path.lexists(file):
        mode = os.lstat(file).st_mode
        if not stat.S_ISREG(mode):
            kind = "a folder" if stat.S_ISDIR(mode) else "a symbolic link" if stat.S_ISLNK(mode) else \
                "not a regular file (a device, pipe or socket)"
            raise OutputError(f"{option} {file}: is {kind}; kinsmooth only replaces regular files")
    _check_parent(option, file, probe)


def check_folder(option: str, folder: str | os.PathLike, names: Iterable[str] = ()) -> None:
    """Refuse an output folder that is not a folder or not writable, or holds a non-regular ``names``."""
    folder = FilePath(folder)
    if os.path.exists(folder):
        if not folder.is_dir():
            raise OutputError(f"{option} {folder}: exists and is not a folder")
        _check_parent(option, folder.resolve())
        names = list(names)
        for name in names:
            check_file(option, folder / name, probe=False)
        if names:  # once for them all (a mount point's file system is not its parent's)
            _probe(option, folder / names[0], folder.resolve())
    else:
        _check_parent(option, FilePath(os.path.abspath(folder)))


# -- writing ---------------------------------------------------------------------------------------------
def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stale(folder: FilePath, name: str | None = None) -> list[FilePath]:
    """Hidden temporary entries in ``folder`` (for ``name``, or any) left by processes no longer running."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return []
    found = []
    for entry in entries:
        m = _TMP.match(entry.name)
        if m and (name is None or m["name"] == name) and int(m["pid"]) != os.getpid() \
                and not _alive(int(m["pid"])):
            found.append(entry)
    return found


def _hidden_tmp(folder: FilePath, name: str, directory: bool = False) -> FilePath:
    prefix, suffix = f".{name}.{os.getpid()}.", ".tmp"
    make = tempfile.mkdtemp if directory else tempfile.mkstemp
    made = make(prefix=prefix, suffix=suffix, dir=folder)
    if not directory:
        os.close(made[0])
        made = made[1]
    return FilePath(made)


def _write(file: FilePath, data: str | bytes) -> None:
    binary = isinstance(data, bytes)
    text = {} if binary else {"newline": "", "encoding": "utf-8"}
    with open(file, "wb" if binary else "w", **text) as fh:
        fh.write(data)
    os.chmod(file, FILE_MODE)


def write_file(file: str | os.PathLike, data: str | bytes, option: str = "output") -> FilePath:
    """Write one file atomically (its folder is created if needed); only a regular file is replaced.

    Raises:
        OutputError: the destination holds something other than a regular file, or cannot be written.
    """
    file = FilePath(file)
    check_file(option, file)
    file.parent.mkdir(parents=True, exist_ok=True)
    for entry in _stale(file.parent, file.name):
        _remove(entry)
    tmp = None
    try:
        tmp = _hidden_tmp(file.parent, file.name)
        _write(tmp, data)
        check_file(option, file, probe=False)  # (the file written may have taken the last free block)
        os.replace(tmp, file)
    except OSError as exc:  # a full disk, say: the message names the file asked for, not the temporary one
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {file}: {exc.strerror or exc}") from None
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    return file


def _remove(entry: FilePath) -> None:
    """Remove a stale temporary entry: a file, or a folder with what it holds."""
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry, ignore_errors=True)
    else:
        entry.unlink(missing_ok=True)


def _exchange(a: FilePath, b: FilePath) -> None:
    """Swap the two paths atomically (Linux ``renameat2``); OSError(ENOSYS/EINVAL) where unsupported."""
    renameat2 = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if renameat2 is None:
        raise OSError(errno.ENOSYS, "renameat2 is not available")
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code), str(b))


def _restore_stale(folder: FilePath, names: Iterable[str]) -> None:
    """Remove the staging folders of killed runs, moving back the entries they took from ``folder``."""
    for stage in _stale(folder.parent, folder.name):
        if stage.is_dir() and not stage.is_symlink():
            _move_back(stage, folder, names)
        _remove(stage)


def _move_back(stage: FilePath, folder: FilePath, names: Iterable[str]) -> None:
    """Move the entries of ``stage`` other than ``names`` that ``folder`` lacks into ``folder``."""
    if folder.is_dir():
        for entry in stage.iterdir():
            if entry.name not in names and not os.path.lexists(folder / entry.name):
                os.rename(entry, folder / entry.name)


def write_outputs(folder: str | os.PathLike, files: Mapping[str, str | bytes], option: str = "output",
                  replaces: Iterable[str] = ()) -> list[FilePath]:
    """Write ``{name: text or bytes}`` into ``folder`` (created if needed), all or nothing (see the module
    docstring). Files named in ``replaces`` but not in ``files`` (e.g. the ``timed.csv`` of an earlier
    run) are removed with the switch, so the folder never mixes two runs' files.

    Returns:
        The files written, in the order given.

    Raises:
        OutputError: ``folder`` is not a folder, or one of the names holds something other than a regular
            file.
    """
    folder = FilePath(os.path.realpath(folder))
    check_folder(option, folder, files)
    managed = set(files) | set(replaces)
    folder.parent.mkdir(parents=True, exist_ok=True)
    _restore_stale(folder, files)
    for name in (*files, folder.name):  # (a shared folder's own staging folder is inside it)
        for entry in _stale(folder, name):
            _remove(entry)
    # a shared folder (e.g. /tmp, or a mount point) is never swapped: its files are staged inside it, on
    # its file system, and renamed in one by one
    shared = folder.exists() and not _exchangeable(folder)
    stage = _hidden_tmp(folder if shared else folder.parent, folder.name, directory=True)
    try:
        for name, data in files.items():
            _write(stage / name, data)
        if not folder.exists():
            os.chmod(stage, 0o777 & ~_umask())
            os.rename(stage, folder)
            return [folder / name for name in files]
        if shared:
            _replace_one_by_one(stage, folder, files, managed)
            return [folder / name for name in files]
        os.chmod(stage, stat.S_IMODE(os.stat(folder).st_mode))
        _carry_over_files(folder, stage, managed)
        try:
            _exchange(stage, folder)
        except OSError as exc:
            if exc.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
                raise
            _replace_one_by_one(stage, folder, files, managed)  # no atomic exchange on this file system
        _move_back(stage, folder, managed)  # the old folder, now at the staging name: its subfolders
    finally:
        if os.path.lexists(stage):
            shutil.rmtree(stage, ignore_errors=True)
    return [folder / name for name in files]


def _exchangeable(folder: FilePath) -> bool:
    """Whether ``folder`` may be swapped for a new one: owned by this user, not sticky (shared, like
    /tmp), not a mount point, and holding only regular files, folders and symbolic links."""
    st = os.stat(folder)
    if st.st_uid != os.geteuid() or st.st_mode & stat.S_ISVTX or os.path.ismount(folder):
        return False
    return all(stat.S_ISREG(m) or stat.S_ISDIR(m) or stat.S_ISLNK(m)
               for m in (os.lstat(e).st_mode for e in folder.iterdir()))


def _replace_one_by_one(stage: FilePath, folder: FilePath, files: Iterable[str],
                        managed: Iterable[str]) -> None:
    """The fallback of the exchange: rename the new files in, remove the managed ones not written."""
    for name in files:
        os.replace(stage / name, folder / name)
    for name in set(managed) - set(files):
        if os.path.isfile(folder / name) and not os.path.islink(folder / name):
            os.unlink(folder / name)


def _carry_over_files(folder: FilePath, stage: FilePath, names: Iterable[str]) -> None:
    """Hard-link the regular files of ``folder`` other than ``names`` into ``stage``."""
    for entry in folder.iterdir():
        if entry.name in names or _TMP.match(entry.name) or not entry.is_file() or entry.is_symlink():
            continue
        try:
            os.link(entry, stage / entry.name)
        except OSError:
            shutil.copy2(entry, stage / entry.name)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

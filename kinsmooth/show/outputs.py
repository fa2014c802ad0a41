"""Atomic output files: nothing half-written is ever left behind.

Each file is written to a temporary file in its target folder and renamed into place only when complete
(and, for several files, only when all of them are complete).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path as FilePath

#: Permissions of the files written (owner read/write, everyone read), as an ordinary ``open`` gives.
FILE_MODE = 0o644


def write_outputs(folder: str | os.PathLike, files: Mapping[str, str | bytes]) -> list[FilePath]:
    """Write ``{name: text or bytes}`` into ``folder`` (created if needed), all or nothing.

    Returns:
        The files written, in the order given.
    """
    folder = FilePath(folder)
    folder.mkdir(parents=True, exist_ok=True)
    staged = []
    try:
        for name, data in files.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
            staged.append((tmp, folder / name))
            os.fchmod(fd, FILE_MODE)
            binary = isinstance(data, bytes)
            with os.fdopen(fd, "wb" if binary else "w",
                           **({} if binary else {"newline": "", "encoding": "utf-8"})) as fh:
                fh.write(data)
    except BaseException:
        for tmp, _ in staged:
            FilePath(tmp).unlink(missing_ok=True)
        raise
    for tmp, final in staged:
        os.replace(tmp, final)
    return [final for _, final in staged]


def write_file(file: str | os.PathLike, data: str | bytes) -> FilePath:
    """Write one file atomically (its folder is created if needed)."""
    file = FilePath(file)
    return write_outputs(file.parent, {file.name: data})[0]

"""The path file reader: a CSV file's header and rows as numbers, with one-line messages naming the file,
the line and the column (:meth:`kinsmooth.path.Path.from_csv` builds the path from them)."""

from __future__ import annotations

import csv
from pathlib import Path as FilePath

import numpy as np

from .bounds import MAX_PATH_BYTES, check_file_size, not_a_file
from .errors import PathFileError, shortened


def read_path_file(file: str | FilePath) -> tuple[np.ndarray, np.ndarray, list[str], list[int]]:
    """The ``t`` column, the value columns (one row per ``t``), their names and the file line of each row.

    Raises:
        PathFileError: missing file, too large, not UTF-8 CSV, no header, no ``t`` column, a row of the
            wrong length, or a cell that is not a finite number.
    """
    path = FilePath(file)
    problem = not_a_file(path, "path")
    if problem:
        raise PathFileError(problem)
    check_file_size(path, MAX_PATH_BYTES, "path")
    try:
        rows = _csv_rows(path)
    except OSError as exc:
        raise PathFileError(f"{path}: cannot read the path file ({exc.strerror or exc})") from None
    if not rows:
        raise PathFileError(f"{path}: empty path file; expected a header such as 't,x,y'")
    header = [c.strip() for c in rows[0][1]]
    if header[0] != "t":
        raise PathFileError(f"{path}:{rows[0][0]}: first column must be 't', got '{_shown(header[0])}'")
    if len(header) < 2 or len(set(header)) != len(header) or "" in header:
        raise PathFileError(f"{path}:{rows[0][0]}: header needs 't' and distinct component names, "
                            f"got {_shown(','.join(header))}")
    data = []
    for n, row in rows[1:]:
        if len(row) != len(header):
            spans = " (a quoted cell runs on to the next lines: a quote not closed?)" if any(
                "\n" in cell for cell in row) else ""
            raise PathFileError(f"{path}:{n}: {len(row)} values, the header has {len(header)} columns{spans}")
        try:
            values = [_number(c) for c in row]
        except ValueError:
            bad = next(i for i, c in enumerate(row) if not _is_number(c))
            raise PathFileError(f"{path}:{n}: column '{header[bad]}' is not a number: "
                                f"'{_shown(row[bad])}'") from None
        if not all(np.isfinite(values)):
            bad = next(i for i, v in enumerate(values) if not np.isfinite(v))
            raise PathFileError(f"{path}:{n}: column '{header[bad]}' is not finite: "
                                f"'{_shown(row[bad])}'")
        data.append(values)
    array = np.array(data, dtype=float).reshape(len(data), len(header))
    return array[:, 0], array[:, 1:], header[1:], [n for n, _ in rows[1:]]


def _shown(cell: str, limit: int = 40) -> str:
    """A cell for a one-line message: stripped, shortened, line breaks and control characters escaped."""
    cell = shortened(cell.strip(), limit)
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in cell)


def _csv_rows(path: FilePath) -> list[tuple[int, list[str]]]:
    """The file's rows that are not empty or comments, with their line numbers."""
    rows = []
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader, read = csv.reader(fh), 0
            for row in reader:  # a quoted cell may span lines: a row is named by its first line
                if row and not row[0].lstrip().startswith("#"):
                    rows.append((read + 1, row))
                read = reader.line_num
    except UnicodeDecodeError as exc:
        raise PathFileError(f"{path}: not a UTF-8 text file (byte {exc.start}); expected CSV "
                            "text") from None
    except csv.Error as exc:
        raise PathFileError(f"{path}:{reader.line_num}: not a CSV row ({exc})") from None
    return rows


def _number(cell: str) -> float:
    """The number in a cell: as Python's ``float`` reads it, but without its digit groups (``1_0`` is 10
    to Python, no number in a CSV file)."""
    if "_" in cell:
        raise ValueError(f"not a number: {cell!r}")
    return float(cell)


def _is_number(cell: str) -> bool:
    try:
        _number(cell)
    except ValueError:
        return False
    return True

"""The header line of the CSV outputs (``trajectory.csv``, ``timed.csv``, ``barriers.csv``), names quoted
where they must be."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence


def header_line(names: Sequence[str]) -> str:
    """``names`` as one CSV line with its newline: a name holding a comma, a quote or a line break (a URDF's
    joint may be named so) is quoted as the ``csv`` module writes it, so every row keeps its columns."""
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow(names)
    return out.getvalue()

"""Fuzzing (issue #11): generated path files and mutated URDFs through the readers and the command line.

Property: the readers return or raise an :class:`~kinsmooth.errors.InputError`; the command line exits 0,
1 or 2, never with a traceback (or exit 3), and on exit 2 prints one line and leaves no output file.

The ``ci`` profile (the default, registered in conftest.py) runs a fixed, derandomised set of examples;
``python -m pytest tests/test_fuzz.py --hypothesis-profile=long --hypothesis-show-statistics`` runs
thousands.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import tempfile
from pathlib import Path as FilePath

from conftest import PAPER_PATH, PLANAR3R
from hypothesis import given
from hypothesis import strategies as st

from kinsmooth.cli import main
from kinsmooth.errors import InputError
from kinsmooth.path import Path
from kinsmooth.robot import Robot

TABLE5 = "0.7615,0.5989,0.2234"
HEADERS = ["t,x,y", "t,x,y,z", "t,x,y,z,qx,qy,qz,qw", "t,x,y,z,roll,pitch,yaw", "t,x,y,z,ax,ay,az",
           "t,x,y,qx,qy,qz", "t,x,y,roll,pitch,yaw,qx,qy,qz,qw", "t", "x,y,t", "t,x,x", "t,x,y,bogus"]
LIMITS = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, 1e300, 1.7976931348623157e308,
          -1.7976931348623157e308, math.inf, -math.inf, math.nan, 1.0, -1.0, 0.5, 1e6, 1e17]

numbers = st.one_of(st.sampled_from(LIMITS), st.floats(width=64), st.floats(-10, 10))
cells = st.one_of(numbers.map(repr), numbers.map(lambda x: f"{x:.3g}"),
                  st.sampled_from(["", " ", "1e400", "-1e400", "nan", "0x10", "1_0", "abc", '"1,2"',
                                   "1" * 400]),
                  st.text(max_size=6))


@st.composite
def t_columns(draw, rows: int) -> list[str]:
    """Path parameters: usually monotonic from an offset by steps of any scale, sometimes anything."""
    if draw(st.booleans()):
        return [draw(cells) for _ in range(rows)]
    start = draw(st.one_of(st.sampled_from([0.0, 1e300, -1e308, 1e17]), st.floats(-1e6, 1e6)))
    steps = draw(st.lists(st.one_of(st.sampled_from([5e-324, 1e-300, 1e-9, 5e-4, 1.0, 1e6, 1e300, 0.0]),
                                    st.floats(-2, 2)), min_size=rows, max_size=rows))
    sign = draw(st.sampled_from([1, -1]))
    values, t = [], start
    for step in steps:
        values.append(repr(t))
        t = t + sign * step
    return values


@st.composite
def path_files(draw) -> bytes:
    header = draw(st.one_of(st.sampled_from(HEADERS), st.lists(st.sampled_from(
        ["t", "x", "y", "z", "qx", "qy", "qz", "qw", "ax", "ay", "az", "roll", "pitch", "yaw", "w", ""]),
        max_size=8).map(",".join)))
    width = len(header.split(","))
    rows = draw(st.integers(0, 8))
    ts = draw(t_columns(rows))
    lines = [header]
    for i in range(rows):
        n = width - 1 if draw(st.integers(0, 9)) else draw(st.integers(0, width + 2))  # ragged sometimes
        lines.append(",".join([ts[i], *(draw(cells) for _ in range(n))]))
    text = "\n".join(lines).encode()
    if draw(st.integers(0, 9)) == 0:  # a binary row
        text += b"\n" + draw(st.binary(max_size=24))
    return text


@st.composite
def paper_like_paths(draw) -> bytes:
    """The paper's path, with values, rows or t perturbed: tracked runs end in 0, 1 or 2."""
    rows = [line.split(",") for line in PAPER_PATH.read_text().splitlines()[2:]]
    for _ in range(draw(st.integers(0, 3))):
        r, c = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, 2))
        rows[r][c] = draw(st.one_of(cells, st.floats(2.0, 4.0).map(repr))) if c else \
            draw(st.floats(2.5, 3.6).map(repr))  # t stays in a bounded span: runs stay short
    if draw(st.booleans()):
        del rows[draw(st.integers(0, len(rows) - 1))]
    return ("t,x,y\n" + "\n".join(",".join(r) for r in rows)).encode()


def _run_cli(args: list[str], out: FilePath) -> tuple[int, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main([*args, "--quiet", "--out", str(out)])
    return status, stderr.getvalue()


def _check_cli(args: list[str], folder: FilePath) -> None:
    out = folder / "out"
    status, err = _run_cli(args, out)
    assert status in (0, 1, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    if status == 2:
        assert not out.exists() and err.startswith("kinsmooth: error: ") and err.count("\n") == 1, err


@given(path_files())
def test_path_reader_never_raises_anything_but_input_errors(data):
    with tempfile.TemporaryDirectory() as folder:
        file = FilePath(folder) / "p.csv"
        file.write_bytes(data)
        try:
            path = Path.from_csv(file)
        except InputError:
            return
        assert all(math.isfinite(v) for v in path.t)


@given(st.one_of(path_files(), paper_like_paths()))
def test_cli_on_generated_paths_exits_0_1_or_2(data):
    with tempfile.TemporaryDirectory() as folder:
        file = FilePath(folder) / "p.csv"
        file.write_bytes(data)
        _check_cli(["--urdf", str(PLANAR3R), "--path", str(file), "--start", TABLE5], FilePath(folder))


ATTRIBUTE = re.compile(r'="([^"]*)"')
URDF_VALUES = st.one_of(st.sampled_from(["", "0 0 0", "nan 0 0", "1e400 0 0", "1e300 0 0", "0 0", "a b c",
                                         "1 2 3 4", "-1", "1e-320", "fixed", "floating", "continuous",
                                         "prismatic", "link1", "nolink", "&amp;", "&lt;x&gt;"]),
                        numbers.map(repr), st.text(max_size=8).map(lambda s: s.replace('"', "")
                                                                    .replace("&", "").replace("<", "")))


@st.composite
def mutated_urdfs(draw) -> bytes:
    text = PLANAR3R.read_text()
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.integers(0, 4))
        spots, lines = list(ATTRIBUTE.finditer(text)), text.splitlines()
        if not spots or not lines:
            break
        if kind <= 1:  # an attribute value replaced
            m = spots[draw(st.integers(0, len(spots) - 1))]
            text = text[:m.start(1)] + draw(URDF_VALUES) + text[m.end(1):]
        elif kind == 2:  # a line removed or doubled
            i = draw(st.integers(0, len(lines) - 1))
            lines[i:i + 1] = [] if draw(st.booleans()) else [lines[i], lines[i]]
            text = "\n".join(lines)
        elif kind == 3:  # truncated
            text = text[:draw(st.integers(0, len(text)))]
        else:  # bytes inserted
            i = draw(st.integers(0, len(text)))
            return text[:i].encode() + draw(st.binary(max_size=8)) + text[i:].encode()
    return text.encode()


@given(mutated_urdfs())
def test_urdf_reader_and_cli_on_mutated_urdfs(data):
    with tempfile.TemporaryDirectory() as folder:
        urdf = FilePath(folder) / "arm.urdf"
        urdf.write_bytes(data)
        with contextlib.redirect_stderr(io.StringIO()):
            try:
                Robot.from_urdf(urdf)
            except InputError:
                pass
        _check_cli(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", TABLE5], FilePath(folder))

"""Issue #11, classes 1 and 2: path files that used to raise tracebacks, and the bound on the work."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_PATH, PLANAR3R

from kinsmooth import bounds
from kinsmooth.bounds import MAX_STEPS, check_step_count
from kinsmooth.cli import main
from kinsmooth.errors import OptionError, PathFileError
from kinsmooth.path import Path
from kinsmooth.tracker import track

TABLE5 = [0.7615, 0.5989, 0.2234]


def _file(tmp_path, text: str | bytes, name: str = "p.csv"):
    f = tmp_path / name
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    return f


@pytest.mark.parametrize("text, expected", [
    ("t,x,y\n", "at least two rows"),                                           # header, no rows
    ("t,x,y\n0," + "1" * 200_000 + ",1\n1,2,3\n", ":2: not a CSV row"),         # beyond the csv field limit
    ("t,x,y\n0,1e308,0\n1,-1e308,0\n2,1e308,0\n", ":2: column 'x' is 1e\\+308"),  # beyond the bound
    ("t,x,y\n0,1e9,0\n1e-300,-1e9,0\n2,1e9,0\n", "cannot be interpolated"),  # spline overflows
    ("t,x,y\n0,0,0\n5e-324,1,0\n1e-323,0,0\n", "cannot be interpolated"),       # denormal t steps
    ("t,x,y,z,roll,pitch,yaw\n0,1,0,0,0,0,0\n5e-324,1,0,0,1,0,0\n1,0,0,0,0,1,0\n", "cannot be interpolated"),
    ("t,x,y\n-1e308,1,0\n1e308,1,1\n", "too wide for floating point"),          # t span overflows
    ("t,x,y\n0,1,0\n1,2\n", ":3: 2 values"),                                    # ragged row
    (b"t,x,y\n0,1,\xff\x00\n1,2,3\n", "not a UTF-8 text file"),                 # binary row
    ("t,x,y\n0,1,0\n1,nan,0\n", "not finite"),
    # a quoted cell running over lines (found by fuzzing): shown on one line
    ('t,x,y\n0,1,"2\n1,2,3\n2,3,4\n', r"column 'y' is not a number: '2\\n1,2,3\\n2,3,4'$"),
])
def test_bad_path_files_are_one_line_errors(tmp_path, text, expected):
    with pytest.raises(PathFileError, match=expected):
        Path.from_csv(_file(tmp_path, text))


def test_duplicate_t_names_the_file_lines(tmp_path):
    """Comment lines and the header count: the message gives the lines of the file, not row indices."""
    text = "# a comment\n\nt,x,y\n0,1,0\n1,1,1\n1,2,2\n"
    with pytest.raises(PathFileError, match="not at lines 5 and 6 .t = 1, 1."):
        Path.from_csv(_file(tmp_path, text))
    with pytest.raises(PathFileError, match="not at lines 5 and 6 .t = 1, 0.5."):
        Path.from_csv(_file(tmp_path, "# c\n\nt,x,y\n0,1,0\n1,1,1\n0.5,2,2\n"))


def test_huge_quaternion_components_are_normalised_without_overflow(tmp_path):
    """(1e200, 1e200, 0, 0) is the rotation of (1, 1, 0, 0)/sqrt(2); its norm overflows if taken naively."""
    big = Path.from_csv(_file(tmp_path, "t,x,y,z,qx,qy,qz,qw\n0,1,0,0,1e200,1e200,0,0\n"
                                        "1,1,0,0,1e200,0,1e200,0\n", "big.csv"))
    unit = Path.from_csv(_file(tmp_path, "t,x,y,z,qx,qy,qz,qw\n0,1,0,0,1,1,0,0\n1,1,0,0,1,0,1,0\n"))
    np.testing.assert_allclose(big.rotation(0.3), unit.rotation(0.3), atol=1e-14)
    axis = Path.from_csv(_file(tmp_path, "t,x,y,z,ax,ay,az\n0,1,0,0,1e308,1e308,0\n1,1,0,0,0,1e308,1e308\n",
                               "axis.csv"))
    np.testing.assert_allclose(axis.axis(0.0)[0], [2 ** -0.5, 2 ** -0.5, 0], atol=1e-15)
    with pytest.raises(PathFileError, match="norm 0"):
        Path.from_csv(_file(tmp_path, "t,x,y,z,ax,ay,az\n0,1,0,0,0,0,0\n1,1,0,0,0,1,1\n", "zero.csv"))


def test_file_size_bound(tmp_path, monkeypatch):
    monkeypatch.setattr(bounds, "MAX_PATH_BYTES", 100)
    monkeypatch.setattr("kinsmooth.path_file.MAX_PATH_BYTES", 100)
    f = _file(tmp_path, "t,x,y\n" + "".join(f"{i},1,{i}\n" for i in range(40)))
    with pytest.raises(PathFileError, match=r"at most 100 bytes"):
        Path.from_csv(f)


def test_step_count_bound_gives_the_number():
    assert check_step_count(3.3, 2.9, 0.0005) == 800  # the paper's run
    with pytest.raises(OptionError, match=f"4e\\+06 steps; at most {MAX_STEPS} steps"):
        check_step_count(3.3, 2.9, 1e-7)
    with pytest.raises(OptionError, match="2e\\+09 steps"):
        check_step_count(0.0, 1e6, 0.0005)  # the 15 GiB request
    with pytest.raises(OptionError, match="below the floating-point resolution"):
        check_step_count(1e17, 1e17 + 64, 0.0005)  # 128000 steps, but t's spacing there is 16
    with pytest.raises(OptionError, match="positive"):
        check_step_count(0.0, 1.0, -1.0)


def test_track_refuses_an_unbounded_grid(planar3r, tmp_path):
    """The path starts where the Table 5 start puts the tip, so only the grid is wrong."""
    tip = planar3r.placement(planar3r.to_q(TABLE5)).translation
    path = Path([0.0, 1e6], [tip[:2], tip[:2] + 0.1], ("x", "y"))
    with pytest.raises(OptionError, match="2e\\+09 steps"):
        track(planar3r, path, TABLE5, step=0.0005)
    shifted = Path([1e17, 1e17 + 64], [tip[:2], tip[:2] + 0.1], ("x", "y"))
    with pytest.raises(OptionError, match="resolution"):
        track(planar3r, shifted, TABLE5, step=0.0005)


def test_cli_refuses_a_tiny_step_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--start", "0.7615,0.5989,0.2234",
                   "--step", "1e-7", "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 2 and not out.exists() and captured.out == ""
    assert captured.err.count("\n") == 1 and "4e+06 steps" in captured.err
    # the search (no --start) is refused the same way, before sampling any start
    assert main(["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--step", "1e-7"]) == 2
    assert capsys.readouterr().out == ""

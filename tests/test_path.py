"""Path files: parsing, validation and interpolation."""

import numpy as np
import pytest

from kinsmooth import Path
from kinsmooth.errors import PathFileError


def write(tmp_path, text, name="p.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_paper_path_is_the_line_t_sqrt3_t(paper_path):
    assert paper_path.columns == ("x", "y")
    assert paper_path.t_start == 3.3 and paper_path.t_end == 2.9 and paper_path.direction == -1
    ts = np.linspace(2.9, 3.3, 37)
    assert np.allclose(paper_path.value(ts), np.column_stack([ts, np.sqrt(3) * ts]), atol=1e-12)
    assert np.allclose(paper_path.derivative(ts), [1, np.sqrt(3)], atol=1e-10)


def test_spline_is_c2_and_exact_for_a_cubic(tmp_path):
    t = np.linspace(0, 1, 6)
    rows = "\n".join(f"{a},{a**3 - a},{2 * a}" for a in t)
    path = Path.from_csv(write(tmp_path, "t,x,y\n" + rows + "\n"))
    ts = np.linspace(0, 1, 101)
    assert np.allclose(path.value(ts)[:, 0], ts**3 - ts, atol=1e-12)
    assert np.allclose(path.derivative(ts)[:, 0], 3 * ts**2 - 1, atol=1e-10)


def test_two_rows_make_a_straight_line(tmp_path):
    path = Path.from_csv(write(tmp_path, "t,x,y,z\n0,0,0,0\n2,2,4,6\n"))
    assert np.allclose(path.value(0.5), [0.5, 1, 1.5]) and np.allclose(path.derivative(1.3), [1, 2, 3])


@pytest.mark.parametrize("text,match", [
    ("", "empty path file"),
    ("x,y\n1,2\n3,4\n", "first column must be 't'"),
    ("t,x,y\n0,1,2\n", "at least two rows"),
    ("t,x,y\n0,1,2\n1,abc,3\n", r"p.csv:3: column 'x' is not a number: 'abc'"),
    ("t,x,y\n0,1,2\n1,nan,3\n", r"p.csv:3: column 'x' is not finite"),
    ("t,x,y\n0,1,2\n1,2\n", r"p.csv:3: 2 values, the header has 3 columns"),
    ("t,x,y\n0,1,2\n1,2,3\n0.5,2,3\n", "strictly monotonic"),
    ("t,x,y\n0,1,2\n0,2,3\n", "strictly monotonic"),
    ("t,x,x\n0,1,2\n1,2,3\n", "distinct component names"),
])
def test_malformed_path_files(tmp_path, text, match):
    with pytest.raises(PathFileError, match=match):
        Path.from_csv(write(tmp_path, text))

"""Worker results handed over through shared memory (kinsmooth.transport): the same values, writable,
nothing left behind; the whole pickle where there is no room."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from kinsmooth.tasks import make_task
from kinsmooth.transport import SHARED_ROOT, pack, remove_folder, shared_folder, unpack
from kinsmooth.workers import Workers


def _value() -> dict:
    rng = np.random.default_rng(0)
    big = rng.normal(size=(300, 7))
    return {"rows": big, "column": big[:, 2], "fortran": np.asfortranarray(big[:40]),
            "empty": np.empty((0, 3)), "ints": np.arange(5), "bools": big[:9, 0] > 0, "text": "seam",
            "nested": [big[:3].T, None]}


def _assert_same(a, b) -> None:
    assert type(a) is type(b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    else:
        assert a == b


@pytest.mark.parametrize("in_memory", [True, False])
def test_a_packed_value_comes_back_the_same_and_writable_and_its_file_goes(tmp_path, in_memory):
    folder = shared_folder() if in_memory else str(tmp_path)
    if folder is None:
        pytest.skip("no /dev/shm here")
    try:
        value = _value()
        packed = pack(value, folder)
        assert packed.file is not None and len(packed.data) < value["rows"].nbytes / 4
        back = unpack(packed)
        assert os.listdir(folder) == []  # removed once mapped
        _assert_same(value, back)
        back["rows"][0, 0] = 42.0  # a private copy of the page: writable, the original untouched
        assert back["rows"][0, 0] == 42.0 and value["rows"][0, 0] != 42.0
    finally:
        if in_memory:
            remove_folder(folder)


def test_without_a_folder_or_room_the_value_goes_whole(tmp_path):
    value = _value()
    for folder in (None, str(tmp_path / "gone")):  # none, or one that cannot be written to
        packed = pack(value, folder)
        assert packed.file is None
        _assert_same(value, unpack(packed))
    assert pack({"small": 1}, str(tmp_path)).file is None and os.listdir(tmp_path) == []  # no arrays


def _big(context, piece):
    return np.full((1000, 50), float(piece))


def test_the_workers_folder_is_empty_between_calls_and_gone_after(planar3r, paper_path):
    with Workers(planar3r, paper_path, make_task(planar3r, paper_path, None), jobs=2) as workers:
        out = workers.map(_big, [0, 1, 2])
        folder = workers._folder
        assert [float(a[0, 0]) for a in out] == [0.0, 1.0, 2.0] and out[1].flags.writeable
        assert folder is None or os.listdir(folder) == []
    assert folder is None or not os.path.exists(folder)
    assert float(out[1].sum()) == 50_000.0  # the arrays outlive the folder


def test_a_killed_searchs_folder_goes_when_the_next_one_starts():
    if not SHARED_ROOT.is_dir():
        pytest.skip("no /dev/shm here")
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()  # its pid is no process's now
    stale, live = (SHARED_ROOT / f"kinsmooth-{pid}-test" for pid in (child.pid, os.getpid()))
    for folder in (stale, live):
        folder.mkdir()
        (folder / "left").write_bytes(b"x" * 100)
    try:
        new = shared_folder()
        assert not stale.exists() and live.exists() and new is not None
        remove_folder(new)
    finally:
        remove_folder(str(stale))
        remove_folder(str(live))

"""Worker results handed over through shared memory (kinsmooth.transport): the same values, writable,
nothing left behind; the whole pickle where there is no room."""

from __future__ import annotations

import os
import shutil
import tempfile

import numpy as np
import pytest

from kinsmooth import transport
from kinsmooth.tasks import make_task
from kinsmooth.transport import LOCK, SHARED_ROOT, pack, shared_folder, unpack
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
    shared = shared_folder() if in_memory else None
    if in_memory and shared is None:
        pytest.skip("no /dev/shm here")
    folder = shared.path if in_memory else str(tmp_path)
    try:
        value = _value()
        packed = pack(value, folder)
        assert packed.file is not None and len(packed.data) < value["rows"].nbytes / 4
        back = unpack(packed)
        assert sorted(os.listdir(folder)) == ([LOCK] if in_memory else [])  # removed once mapped
        _assert_same(value, back)
        back["rows"][0, 0] = 42.0  # a private copy of the page: writable, the original untouched
        assert back["rows"][0, 0] == 42.0 and value["rows"][0, 0] != 42.0
    finally:
        if in_memory:
            shared.remove()
    assert not in_memory or not os.path.exists(folder)


def test_without_a_folder_or_room_the_value_goes_whole(tmp_path, monkeypatch):
    value = _value()
    for folder in (None, str(tmp_path / "gone")):  # none, or one that cannot be written to
        packed = pack(value, folder)
        assert packed.file is None
        _assert_same(value, unpack(packed))
    assert pack({"small": 1}, str(tmp_path)).file is None and os.listdir(tmp_path) == []  # no arrays
    room = value["rows"].nbytes  # less than twice the file (all the arrays, aligned)

    def usage(folder):
        return shutil._ntuple_diskusage(room, 0, room)

    monkeypatch.setattr(transport.shutil, "disk_usage", usage)
    packed = pack(value, str(tmp_path))
    assert packed.file is None and os.listdir(tmp_path) == []
    _assert_same(value, unpack(packed))


def _big(context, piece):
    return np.full((1000, 50), float(piece))


def test_the_workers_folder_is_empty_between_calls_and_gone_after(planar3r, paper_path):
    with Workers(planar3r, paper_path, make_task(planar3r, paper_path, None), jobs=2) as workers:
        out = workers.map(_big, [0, 1, 2])
        folder = None if workers._folder is None else workers._folder.path
        assert [float(a[0, 0]) for a in out] == [0.0, 1.0, 2.0] and out[1].flags.writeable
        assert folder is None or os.listdir(folder) == [LOCK]
    assert folder is None or not os.path.exists(folder)
    assert float(out[1].sum()) == 50_000.0  # the arrays outlive the folder


def test_a_killed_searchs_folder_goes_when_the_next_one_starts_workers():
    if not SHARED_ROOT.is_dir():
        pytest.skip("no /dev/shm here")
    live = shared_folder()  # a search's, locked while it lives (here: this process)
    # one whose search was killed: its lock file held by no process
    abandoned = tempfile.mkdtemp(prefix=transport.PREFIX, dir=SHARED_ROOT)
    for name in (LOCK, "left"):
        with open(os.path.join(abandoned, name), "wb") as f:
            f.write(b"x" * 100)
    making = tempfile.mkdtemp(prefix=transport.PREFIX, dir=SHARED_ROOT)  # just made, its lock not yet in
    other = SHARED_ROOT / f"{transport.PREFIX}link"  # a link of the same name: not followed, not removed
    other.symlink_to(live.path)
    try:
        new = shared_folder()
        assert not os.path.exists(abandoned)
        assert os.path.exists(live.path) and os.path.exists(making) and other.is_symlink()
        new.remove()
    finally:
        live.remove()
        other.unlink()
        shutil.rmtree(making, ignore_errors=True)
        shutil.rmtree(abandoned, ignore_errors=True)

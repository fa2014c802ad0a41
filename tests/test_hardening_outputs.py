"""Issue #11, classes 7-9: outputs (only regular files replaced, all-or-nothing sets, stale temporaries,
checks before the work), Ctrl-C with --jobs, and the exit status of an internal error."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import subprocess
import sys

import pytest
from conftest import PAPER_PATH, PLANAR3R, ROOT

from kinsmooth import search, tracker, trials, workers
from kinsmooth.cli import main
from kinsmooth.errors import OutputError
from kinsmooth.show.outputs import write_file, write_outputs

TABLE1, TABLE5 = "0.8030,0.7816,-0.5946", "0.7615,0.5989,0.2234"
RUN = ["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--quiet"]
PAIR = ("trajectory.csv", "report.json")

#: Runs the CLI and SIGKILLs itself at the K-th rename, link, exchange or removal inside write_outputs.
KILLER = r"""
import os, shutil, signal, sys
import kinsmooth.show.outputs as o
k, calls, writing = int(sys.argv[1]), [0], [False]
def counted(f):
    def g(*args, **kwargs):
        if writing[0]:
            calls[0] += 1
            if calls[0] == k:
                os.kill(os.getpid(), signal.SIGKILL)
        return f(*args, **kwargs)
    return g
os.rename, os.replace, os.link, o._exchange = map(counted, (os.rename, os.replace, os.link, o._exchange))
shutil.rmtree = counted(shutil.rmtree)
def write_outputs(*args, _write=o.write_outputs, **kwargs):
    writing[0] = True
    return _write(*args, **kwargs)
o.write_outputs = write_outputs
from kinsmooth.cli import main
sys.exit(main(sys.argv[2:]))
"""


def _pair(folder) -> tuple[str, int]:
    """(status in report.json, rows of trajectory.csv): which run the pair in ``folder`` comes from."""
    status = json.loads((folder / "report.json").read_text())["status"]
    return status, len((folder / "trajectory.csv").read_text().splitlines())


def test_a_kill_at_any_moment_of_writing_leaves_the_old_pair_or_the_new(tmp_path):
    out = tmp_path / "out"
    assert main([*RUN, "--start", TABLE5, "--out", str(out)]) == 0
    new, new_files = _pair(out), {name: (out / name).read_text() for name in PAIR}
    assert main([*RUN, "--start", TABLE1, "--out", str(out)]) == 1
    old, old_files = _pair(out), {name: (out / name).read_text() for name in PAIR}
    assert old != new
    (out / "notes.txt").write_text("mine")
    (out / "plots").mkdir()
    (out / "plots" / "keep.txt").write_text("mine too")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    seen = set()
    for k in range(1, 20):
        write_outputs(out, old_files)
        command = [sys.executable, "-c", KILLER, str(k), *RUN, "--start", TABLE5, "--out", str(out)]
        proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
        seen.add(_pair(out))
        assert _pair(out) in (old, new), (k, proc.stderr)
        if proc.returncode == 0:  # k is past the last call: the run completed
            break
        assert proc.returncode == -9, proc.stderr
        # the next run cleans up after the killed one and keeps the user's files
        write_outputs(out, new_files)
        assert (out / "notes.txt").read_text() == "mine" and (out / "plots" / "keep.txt").is_file()
        assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no hidden staging folder left
        assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "plots", *sorted(PAIR)]
    assert k > 2 and seen == {old, new}  # kills before and after the switch were both exercised


@pytest.mark.parametrize("kind", ["fifo", "symlink", "folder"])
def test_outputs_never_replace_what_is_not_a_regular_file(tmp_path, capsys, kind):
    target = tmp_path / "replay.html"
    if kind == "fifo":
        os.mkfifo(target)  # like /dev/null, a special file
    elif kind == "symlink":
        (tmp_path / "elsewhere.html").write_text("keep")
        target.symlink_to(tmp_path / "elsewhere.html")
    else:
        target.mkdir()
    out = tmp_path / "out"
    status = main([*RUN, "--start", TABLE5, "--out", str(out), "--html", str(target)])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == "" and not out.exists()  # refused before the work
    assert "--html" in captured.err and captured.err.count("\n") == 1
    assert os.path.lexists(target) and not target.is_file() or target.is_symlink()
    with pytest.raises(OutputError):
        write_file(target, "x")


def test_special_file_inside_an_output_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "report.json")
    assert main([*RUN, "--start", TABLE5, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "report.json: is not a regular file" in captured.err
    assert sorted(p.name for p in out.iterdir()) == ["report.json"]


def test_unwritable_destinations_are_reported_before_the_work(tmp_path, capsys):
    (tmp_path / "file.txt").write_text("x")
    for option in ("--out", "--plots", "--html"):
        status = main([*RUN, "--start", TABLE5, option, str(tmp_path / "file.txt" / "sub")])
        captured = capsys.readouterr()
        assert status == 2 and captured.out == "" and "is not a folder" in captured.err


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_a_folder_that_takes_no_files_is_reported_before_the_work(tmp_path, capsys):
    # root passes access() on /proc, where no file can be created: --out must not be written first
    out = tmp_path / "out"
    status = main([*RUN, "--start", TABLE5, "--out", str(out), "--html", "/proc/replay.html"])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == "" and not out.exists()
    reason = "cannot create files in /proc" if os.geteuid() == 0 else "folder /proc is not writable"
    assert captured.err == f"kinsmooth: error: --html /proc/replay.html: {reason}" + (
        " (No such file or directory)\n" if os.geteuid() == 0 else "\n")


def test_a_full_file_system_is_reported_before_the_work(tmp_path, capsys, monkeypatch):
    real = os.statvfs

    def full(path):  # the file system of tmp_path/full has no block left
        st = real(path)
        if os.fspath(path) != os.fspath(tmp_path / "full"):
            return st
        return os.statvfs_result((st.f_bsize, st.f_frsize, st.f_blocks, 0, 0, *st[5:]))

    (tmp_path / "full").mkdir()
    monkeypatch.setattr(os, "statvfs", full)
    out = tmp_path / "out"
    status = main([*RUN, "--start", TABLE5, "--out", str(out), "--html", str(tmp_path / "full" / "r.html")])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == "" and not out.exists()
    full_html = tmp_path / "full" / "r.html"
    assert f"--html {full_html}: the file system of {full_html.parent} is full" in captured.err


def test_two_options_writing_one_file_are_refused_before_the_work(tmp_path, capsys):
    out = tmp_path / "out"
    status = main([*RUN, "--start", TABLE5, "--out", str(out), "--html", str(out / "report.json")])
    captured = capsys.readouterr()
    assert status == 2 and f"--html {out / 'report.json'}: --out writes that file too" in captured.err
    assert captured.out == "" and not out.exists()


@pytest.mark.skipif(not os.path.exists("/proc/self/mem"), reason="needs Linux /proc/self/mem")
@pytest.mark.parametrize("option, kind", [("--path", "path"), ("--urdf", "URDF"), ("--scene", "scene")])
def test_an_unreadable_input_is_named(capsys, option, kind):
    args = {"--urdf": str(PLANAR3R), "--path": str(PAPER_PATH), option: "/proc/self/mem"}
    status = main([*(a for kv in args.items() for a in kv), "--start", TABLE5, "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and err == (f"kinsmooth: error: /proc/self/mem: cannot read the {kind} file "
                                   "(Input/output error)\n")


def test_control_characters_in_a_message_are_escaped(capsys):
    status = main([*RUN, "--start", TABLE5, "--frame", "ee\nsecond line\x1b[31m"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "frame 'ee\\nsecond line\\x1b[31m' not found" in err


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_of_killed_runs_are_removed(tmp_path):
    pid = _dead_pid()
    out = tmp_path / "out"
    out.mkdir()
    stale = [out / f".trajectory.csv.{pid}.abc123.tmp", tmp_path / f".replay.html.{pid}.x_1.tmp"]
    for f in stale:
        f.write_text("half")
    (tmp_path / f".out.{pid}.zz9.tmp").mkdir()  # the staging folder of a killed set
    (tmp_path / f".replay.html.{pid}.d_2.tmp").mkdir()  # a folder under a file's temporary name
    running = out / f".report.json.{os.getpid()}.keep.tmp"  # a live writer's file is left alone
    running.write_text("busy")
    write_outputs(out, {"trajectory.csv": "a", "report.json": "b"})
    write_file(tmp_path / "replay.html", "<html>")
    assert not any(f.exists() for f in stale) and running.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "replay.html"]


def test_a_write_that_takes_the_last_free_block_is_kept(tmp_path, monkeypatch):
    # the file system counts as full only once the file is written: the write stands (the pre-check
    # before the work is what refuses a full one), and a file system reporting no blocks is never full
    from kinsmooth.show import outputs

    calls, full, real = [], outputs._full, os.statvfs
    monkeypatch.setattr(outputs, "_full", lambda folder: calls.append(folder) or len(calls) > 1)
    assert write_file(tmp_path / "r.html", "<html>").read_text() == "<html>" and len(calls) == 1
    monkeypatch.setattr(outputs, "_full", full)
    monkeypatch.setattr(os, "statvfs", lambda path: os.statvfs_result((4096, 4096, 0, 0, 0, *real(path)[5:])))
    assert write_file(tmp_path / "s.html", "<html>").read_text() == "<html>"


def test_ctrl_c_with_jobs_cancels_the_queued_trials(planar3r, paper_path, monkeypatch):
    pools = []

    class Recording(cf.ProcessPoolExecutor):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.futures = []
            pools.append(self)

        def submit(self, *args, **kwargs):
            self.futures.append(super().submit(*args, **kwargs))
            return self.futures[-1]

    def interrupt(done, total, reached):
        raise KeyboardInterrupt

    monkeypatch.setattr(workers.cf, "ProcessPoolExecutor", Recording)
    monkeypatch.setattr(trials, "BATCH_LANES", 1)  # one queued job per start
    starts = search.sample_starts(planar3r, paper_path, count=40)
    with pytest.raises(KeyboardInterrupt):
        trials.run_trials(planar3r, paper_path, starts, jobs=2, progress=interrupt, step=0.0005)
    cancelled = sum(f.cancelled() for f in pools[0].futures)
    handed = pools[0].futures  # this process tracks the first batch and the last half itself
    assert len(handed) == len(starts) - -(-len(starts) // 2) >= 20
    assert cancelled >= len(handed) - 8  # only those the worker had begun, or had queued, ran (or stopped)


def test_ctrl_c_exits_130(monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tracker, "track", interrupted)
    assert main([*RUN, "--start", TABLE5]) == 130
    assert capsys.readouterr().err == "kinsmooth: interrupted\n"


@pytest.mark.parametrize("debug", ["", "--debug", "env"])
def test_internal_error_exits_3_not_1(monkeypatch, capsys, debug):
    def broken(*args, **kwargs):
        raise RuntimeError("an invariant broke")

    monkeypatch.setattr(tracker, "track", broken)
    if debug == "env":
        monkeypatch.setenv("KINSMOOTH_DEBUG", "1")
    else:
        monkeypatch.delenv("KINSMOOTH_DEBUG", raising=False)
    assert main([*RUN, "--start", TABLE5, *([debug] if debug == "--debug" else [])]) == 3
    err = capsys.readouterr().err
    assert "kinsmooth: internal error: RuntimeError: an invariant broke" in err and "report it" in err
    assert ("Traceback" in err) == bool(debug)


def test_own_folders_are_swapped_whole_shared_ones_never(tmp_path):
    own, shared = tmp_path / "own", tmp_path / "shared"
    own.mkdir()
    shared.mkdir()
    shared.chmod(0o1777)  # sticky, like /tmp
    (shared / "other.sock").write_text("someone else's")
    inodes = {f: os.stat(f).st_ino for f in (own, shared)}
    for folder in (own, shared):
        write_outputs(folder, {"trajectory.csv": "a", "report.json": "b"})
        assert (folder / "report.json").read_text() == "b"
    assert os.stat(own).st_ino != inodes[own]  # the one atomic exchange
    assert os.stat(shared).st_ino == inodes[shared] and (shared / "other.sock").is_file()
    assert os.stat(shared).st_mode & 0o7777 == 0o1777
    assert sorted(p.name for p in tmp_path.iterdir()) == ["own", "shared"]


def test_a_mount_point_output_folder_is_written_on_its_own_file_system(tmp_path):
    # e.g. a container's bind-mounted --out: its parent is another file system, so the files are staged
    # inside it (they were staged in the parent and could not be renamed across: EXDEV)
    mount = tmp_path / "mnt"
    mount.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                                           capture_output=True).returncode != 0:
        pytest.skip("needs root to mount a tmpfs")
    try:
        (mount / "earlier.txt").write_text("kept")
        write_outputs(mount, {"trajectory.csv": "a", "report.json": "b"})
        write_outputs(mount, {"trajectory.csv": "c", "report.json": "d"})
        assert (mount / "report.json").read_text() == "d" and (mount / "earlier.txt").read_text() == "kept"
        assert sorted(p.name for p in mount.iterdir()) == ["earlier.txt", "report.json", "trajectory.csv"]
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_an_output_set_never_keeps_files_of_an_earlier_set(tmp_path):
    """A run without a time law after one with it: the old timed.csv goes with the switch."""
    for folder, mode in ((tmp_path / "own", 0o755), (tmp_path / "shared", 0o1777)):
        folder.mkdir()
        folder.chmod(mode)
        names = ("trajectory.csv", "report.json", "timed.csv")
        write_outputs(folder, dict.fromkeys(names, "old"), replaces=names)
        (folder / "notes.txt").write_text("mine")
        write_outputs(folder, {"report.json": "new"}, replaces=names)
        assert sorted(p.name for p in folder.iterdir()) == ["notes.txt", "report.json"]


def test_joint_names_with_a_comma_or_a_quote_keep_the_csv_columns(tmp_path):
    # a URDF joint may be named 'j,1' or 'say "hi"': the CSV headers quote such names (csv module rules)
    import csv

    text = PLANAR3R.read_text().replace('"joint1"', '"j,1"').replace('"joint2"', '"say &quot;hi&quot;"')
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    out = tmp_path / "out"
    assert main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", "0.7615,0.5989,0.2234",
                 "--max-joint-acc", "5", "--out", str(out), "--quiet"]) == 0
    for name in ("trajectory.csv", "timed.csv"):
        rows = list(csv.reader((out / name).open()))
        assert {len(r) for r in rows} == {len(rows[0])}, name
        assert "j,1" in rows[0] and 'say "hi"' in rows[0]

"""Issue #11, classes 4-6: nothing outside the robot's folder reaches a replay, input text in the page
is inert, and the live viewer listens on loopback only."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
from importlib.metadata import distribution
from pathlib import Path as FilePath

import pytest
from conftest import PAPER_PATH, PLANAR3R

from kinsmooth.cli import main
from kinsmooth.meshes import Refused, resolve
from kinsmooth.path import Path
from kinsmooth.robot import Robot
from kinsmooth.show.replay import LiveReplay, html
from kinsmooth.tracker import track

TABLE5 = [0.7615, 0.5989, 0.2234]
SHARE = FilePath(str(distribution("example-robot-data").locate_file("cmeel.prefix/share")))
STL = SHARE / "example-robot-data/robots/panda_description/meshes/collision/link4.stl"
COLLADA = "http://www.collada.org/2005/11/COLLADASchema"
SPHERE = '<geometry><sphere radius="0.1"/></geometry>'


def _decoded_commands(page: str) -> bytes:
    """The scene commands of a page, base64-decoded (the bytes the viewer receives)."""
    commands = json.loads(re.search(r"var commands = (\[.*?\]);", page, re.S).group(1))
    return b"".join(base64.b64decode(c) for c in commands)


def _dae(texture: str) -> str:
    return (f'<?xml version="1.0"?><COLLADA xmlns="{COLLADA}" version="1.4.1"><library_images>'
            f'<image id="t"><init_from>{texture}</init_from></image></library_images></COLLADA>')


def _robot_with_meshes(tmp_path, meshes: list[str], name: str = "planar3r") -> Robot:
    """The paper's arm in its own folder, with one mesh visual per entry of ``meshes`` on link3."""
    folder = tmp_path / "robot"
    (folder / "meshes").mkdir(parents=True)
    visuals = "".join(f'<visual><geometry><mesh filename="{m}"/></geometry></visual>' for m in meshes)
    text = PLANAR3R.read_text().replace('<robot name="planar3r">', f'<robot name="{name}">')
    text = text.replace('<link name="link3">', f'<link name="link3">{visuals}')
    (folder / "arm.urdf").write_text(text)
    return Robot.from_urdf(folder / "arm.urdf")


def _run(robot: Robot):
    return track(robot, Path.from_csv(PAPER_PATH), TABLE5)


def test_no_file_outside_the_robot_folder_reaches_the_html(tmp_path, capsys):
    secret = tmp_path / "secret"
    secret.mkdir()
    marker = b"KINSMOOTH-SECRET-" * 64
    for name in ("outside.stl", "texture.png"):
        (secret / name).write_bytes(marker)
    robot_dir = tmp_path / "robot" / "meshes"
    meshes = [str(secret / "outside.stl"),                    # absolute path
              f"file://{secret / 'outside.stl'}",             # file:// URL
              "../secret/outside.stl",                        # .. escape from the URDF's folder
              "meshes/abs_texture.dae",                       # a .dae inside whose texture is absolute
              "meshes/up_texture.dae",                        # ... or escapes with ..
              "meshes/link.stl"]                              # inside: kept
    robot = _robot_with_meshes(tmp_path, meshes)
    (robot_dir / "abs_texture.dae").write_text(_dae(str(secret / "texture.png")))
    (robot_dir / "up_texture.dae").write_text(_dae("../../../secret/texture.png"))
    shutil.copy(STL, robot_dir / "link.stl")
    page = html(robot, _run(robot))
    err = capsys.readouterr().err
    sent = _decoded_commands(page)
    for form in (marker[:60], base64.b64encode(marker)[:60]):
        assert form not in sent and form.decode() not in page
    for m in meshes[:5]:
        assert f"mesh {m} left out of the replay" in err
    assert "texture" in err and err.count("warning") == 5
    assert STL.read_bytes()[:80] in sent  # the mesh inside the folder is embedded


def test_symlink_out_of_the_folder_is_refused(tmp_path, capsys):
    (tmp_path / "secret.stl").write_bytes(b"KINSMOOTH-SECRET-" * 64)
    robot = _robot_with_meshes(tmp_path, ["meshes/escape.stl"])
    (tmp_path / "robot" / "meshes" / "escape.stl").symlink_to(tmp_path / "secret.stl")
    page = html(robot, _run(robot))
    assert b"KINSMOOTH-SECRET-" not in _decoded_commands(page)
    assert "mesh meshes/escape.stl left out" in capsys.readouterr().err


def test_robot_name_and_link_names_are_inert(tmp_path):
    name = "&lt;/title&gt;&lt;script&gt;alert(1)&lt;/script&gt;"  # XML-escaped </title><script>...
    robot = _robot_with_meshes(tmp_path, [], name=name)
    assert robot.name == "</title><script>alert(1)</script>"
    urdf = tmp_path / "robot" / "arm.urdf"
    urdf.write_text(urdf.read_text().replace('"link3"', '"&lt;img src=x onerror=alert(2)&gt;"'))
    robot = Robot.from_urdf(urdf)
    page = html(robot, _run(robot))
    head = page[:page.index("<body>")]
    assert "<script>alert(1)" not in page and "&lt;/title&gt;&lt;script&gt;alert(1)" in head
    assert head.count("<title>") == 1 and head.count("</title>") == 1
    assert b"<img" not in _decoded_commands(page)  # scene node names show as HTML in the viewer's menu


def _listening(pid_inodes: set[str]) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of the listening sockets whose inodes are given."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as fh:
            for line in fh.readlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and fields[9] in pid_inodes:  # 0A: LISTEN
                    found.append(fields[1])
    return found


def _socket_inodes() -> set[str]:
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    return inodes


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="needs Linux /proc/net/tcp")
def test_live_viewer_listens_on_loopback_only():
    before = _socket_inodes()
    with LiveReplay() as live:
        addresses = _listening(_socket_inodes() - before)
        port = int(live.url.rsplit(":", 1)[1].split("/")[0])
    assert len(addresses) >= 2, addresses  # the ZeroMQ socket and the HTTP server
    assert all(a.startswith("0100007F:") for a in addresses), addresses  # 127.0.0.1, nothing on ::
    assert f"0100007F:{port:04X}" in addresses


def test_host_option_is_documented():
    from kinsmooth.cli import build_parser

    text = build_parser().format_help()
    assert "--host" in text and "127.0.0.1" in text


@pytest.mark.parametrize("host", ["no.such.host.invalid", "8.8.8.8"])
def test_a_host_the_viewer_cannot_listen_on_is_refused_before_the_run(tmp_path, capsys, host):
    out = tmp_path / "out"
    status = main(["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--start", ",".join(map(str, TABLE5)),
                   "--out", str(out), "--replay", "--host", host])
    captured = capsys.readouterr()
    assert status == 2 and captured.err.startswith(f"kinsmooth: error: cannot listen on host '{host}'")
    assert captured.err.count("\n") == 1 and captured.out == "" and not out.exists()


def test_a_mesh_that_does_not_load_is_found_before_the_run_and_nothing_is_written(tmp_path, capsys):
    (tmp_path / "tip.stl").write_bytes(b"\x00garbage" * 128)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(PLANAR3R.read_text().replace(SPHERE, '<geometry><mesh filename="tip.stl"/></geometry>'))
    out, html = tmp_path / "out", tmp_path / "replay.html"
    status = main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", ",".join(map(str, TABLE5)),
                   "--out", str(out), "--html", str(html)])
    captured = capsys.readouterr()
    assert status == 2 and captured.err == (f"kinsmooth: error: {urdf}: cannot load the visual meshes (Could "
                                            f"not load resource {tmp_path / 'tip.stl'})\n")
    assert captured.out == "" and not out.exists() and not html.exists()


def test_missing_mesh_is_found_before_the_run_and_nothing_is_written(tmp_path, capsys):
    urdf = tmp_path / "arm.urdf"
    mesh = '<geometry><mesh filename="meshes/tip.stl"/></geometry>'
    urdf.write_text(PLANAR3R.read_text().replace(SPHERE, mesh))
    out = tmp_path / "out"
    status = main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", ",".join(map(str, TABLE5)),
                   "--out", str(out), "--html", str(tmp_path / "replay.html")])
    captured = capsys.readouterr()
    assert status == 2 and "meshes/tip.stl not found" in captured.err
    assert captured.out == "" and not out.exists() and not (tmp_path / "replay.html").exists()


@pytest.mark.parametrize("package", ["..", ".", ""])
def test_a_package_name_that_is_no_folder_name_is_refused(tmp_path, package):
    # package://../x under a package folder d would be d/../x: anything beside every package
    (tmp_path / "pkgs" / "arm").mkdir(parents=True)
    (tmp_path / "outside.stl").write_bytes(STL.read_bytes())
    with pytest.raises(Refused, match="a package:// name is a folder's own name"):
        resolve(f"package://{package}/outside.stl", tmp_path / "pkgs" / "arm" / "arm.urdf",
                [str(tmp_path / "pkgs")])

"""Collision on the command line: the shipped UR5 weld cell, --scene/--srdf/--clearance, bad scene files."""

import base64
import csv
import json
import re

import pytest
import umsgpack
from conftest import ROOT

from kinsmooth.cli import main
from kinsmooth.errors import SceneFileError
from kinsmooth.scene import load_scene

CELL = str(ROOT / "scenes" / "ur5_weld_cell.yaml")
SEAM = str(ROOT / "paths" / "ur5_weld_seam.csv")
PAPER = ["--urdf", str(ROOT / "robots" / "planar3r.urdf"), "--path", str(ROOT / "paths" / "paper_line.csv"),
         "--start", "0.7615,0.5989,0.2234"]
#: Two IK starts of the search on the cell (seed 0): the chosen one, and one whose wrist meets the clamp.
CHOSEN = "3.006536,-1.632246,-1.987381,5.15436,1.830156,-1.710556"
INTO_CLAMP = "-0.592405,-1.081735,1.470958,-4.953102,1.354395,-5.320956"


def _commands(page) -> list[dict]:
    text = page.read_text(encoding="utf-8")
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", text).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]


def _run(tmp_path, start, *extra):
    out = tmp_path / "out"
    code = main(["--robot", "ur5", "--path", SEAM, "--task", "pose", "--scene", CELL, "--start", start,
                 "--step", "0.002", "--out", str(out), "--quiet", *extra])
    return code, json.loads((out / "report.json").read_text()), out


def test_weld_cell_is_planned_with_the_obstacles_in_the_replay(tmp_path, capsys):
    html = tmp_path / "cell.html"
    code, report, out = _run(tmp_path, CHOSEN, "--html", str(html))
    assert code == 0, capsys.readouterr()
    assert report["collision"]["scene"] == CELL and report["collision"]["srdf"].endswith("ur5.srdf")
    assert ["wrist_1_link", "clamp"] in report["collision"]["pairs"]
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert all(float(r["min_distance"]) > 0 for r in rows)
    assert report["monitors"]["min_distance"] == pytest.approx(min(float(r["min_distance"]) for r in rows))
    names = {o.name for o in load_scene(CELL).obstacles}
    drawn = [c["path"] for c in _commands(html) if c["type"] == "set_object" and "/obstacles/" in c["path"]]
    assert {p.split("/obstacles/")[1].split("_", 1)[1] for p in drawn} == names


def test_a_start_whose_wrist_meets_the_clamp_stops_with_the_pair(tmp_path, capsys):
    html = tmp_path / "stop.html"
    code, report, out = _run(tmp_path, INTO_CLAMP, "--html", str(html))
    assert code == 1
    assert report["status"] == "collision"
    assert report["event"]["bodies"] == ["wrist_1_link", "clamp"]
    assert 0 < report["event"]["t_star"] < 1
    last = list(csv.DictReader((out / "trajectory.csv").open()))[-1]
    assert float(last["min_distance"]) <= 0
    contact = [c for c in _commands(html) if c["type"] == "set_object" and "/events/contact/" in c["path"]]
    assert len(contact) == 3  # the two closest points and the line between them
    assert "NOT SMOOTH: stopped at step" in capsys.readouterr().out


def test_clearance_stops_earlier(tmp_path):
    _, contact, _ = _run(tmp_path / "contact", INTO_CLAMP)
    code, report, _ = _run(tmp_path / "clear", INTO_CLAMP, "--clearance", "0.01")
    assert code == 1 and report["status"] == "collision" and report["collision"]["clearance"] == 0.01
    assert report["event"]["t_star"] < contact["event"]["t_star"]


@pytest.mark.parametrize("text, message", [
    ("obstacles: [{type: box, size_x: 1, size_y: 1}]", "obstacle 0: key 'size_z': missing"),
    ("obstacles:\n  - {type: sphere, radius: 0.1}\n  - {name: post, type: cone, radius: 1}",
     "obstacle 1 ('post'): key 'type': must be one of box, sphere, cylinder, mesh"),
    ("obstacles: [{type: sphere, radius: -1}]", "obstacle 0: key 'radius': must be a positive number"),
    ("obstacles: [{type: sphere, radius: 1, x: abc}]", "obstacle 0: key 'x': must be a finite number"),
    ("obstacles: [{type: sphere, radius: 1, sizex: 2}]", "obstacle 0: key 'sizex': unknown for a sphere"),
    ("obstacles: [{type: mesh, file: ../../etc/passwd.stl}]",
     "obstacle 0: key 'file': '../../etc/passwd.stl' is outside the scene file's folder"),
    ("obstacles: [{type: mesh, file: part.stl}]", "obstacle 0: key 'file': no such mesh file"),
    ("obstacles: [{name: a, type: sphere, radius: 1}, {name: a, type: sphere, radius: 1}]",
     "obstacle 1 ('a'): key 'name': the name is used twice"),
    ("boxes: []", "a scene file is a mapping with one key 'obstacles'"),
    ("obstacles: [unclosed", "not a YAML file"),
    ("obstacles: [{type: [box], radius: 1}]", "obstacle 0: key 'type': must be one of box, sphere, cylinder, "
     "mesh, got ['box']"),
    ("obstacles: [{type: sphere, radius: 1" + "0" * 400 + "}]",
     "obstacle 0: key 'radius': must be a finite number within +-1e+06, got 1000000000"),
    ("obstacles: [{type: sphere, radius: 0.1, x: 1.0e+300}]",
     "obstacle 0: key 'x': must be a finite number within +-1e+06, got 1e+300"),
    ("obstacles: [" + ", ".join(["{type: sphere, radius: 0.1}"] * 1001) + "]",
     "1001 obstacles, more than 1000"),
    ("obstacles: " + "[" * 20000 + "]" * 20000, "not a YAML file (nested too deep)"),
])
def test_bad_scene_files_are_one_line_errors(tmp_path, capsys, text, message):
    scene = tmp_path / "scene.yaml"
    scene.write_text(text)
    with pytest.raises(SceneFileError, match=re.escape(message)):
        load_scene(scene)
    code = main([*PAPER, "--scene", str(scene), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and str(scene) in err and message in err
    assert not (tmp_path / "out").exists()


def test_a_mesh_larger_than_the_bound_is_refused_before_coal_reads_it(tmp_path, monkeypatch):
    monkeypatch.setattr("kinsmooth.scene.MAX_MESH_BYTES", 1000)
    (tmp_path / "part.stl").write_bytes(b"solid a\n" + b" " * 1000 + b"endsolid a\n")
    scene = tmp_path / "scene.yaml"
    scene.write_text("obstacles: [{type: mesh, file: part.stl}]")
    with pytest.raises(SceneFileError, match="'part.stl' is 1019 bytes; a mesh of at most 1000 bytes"):
        load_scene(scene)


@pytest.mark.parametrize("content", [b"", b"\x00garbage" * 100, b"solid a\nfacet normal 0 0 1\nendsolid a\n"])
def test_unusable_mesh_obstacle_is_a_one_line_error(tmp_path, capsys, content):
    (tmp_path / "part.stl").write_bytes(content)
    scene = tmp_path / "scene.yaml"
    scene.write_text("obstacles: [{type: mesh, file: part.stl, x: 3}]")
    code = main([*PAPER, "--scene", str(scene), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "part.stl: obstacle 'mesh0': not a mesh coal can use" in err
    assert not (tmp_path / "out").exists()


def test_a_relative_collision_mesh_resolves_next_to_the_urdf(tmp_path, monkeypatch, capsys):
    corners = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]  # a tetrahedron

    def facet(face):
        vertices = "".join("vertex {} {} {}\n".format(*corners[i]) for i in face)
        return f"facet normal 0 0 0\nouter loop\n{vertices}endloop\nendfacet\n"

    facets = "".join(facet(face) for face in ((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)))
    (tmp_path / "tip.stl").write_text(f"solid tip\n{facets}endsolid tip\n")
    collision = '<link name="link3"><collision><geometry><mesh filename="tip.stl"/></geometry></collision>'
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((ROOT / "robots" / "planar3r.urdf").read_text().replace('<link name="link3">', collision))
    monkeypatch.chdir(ROOT)  # elsewhere than the URDF's folder
    code = main(["--urdf", str(urdf), *PAPER[2:], "--self-collision", "--quiet"])
    assert code == 0, capsys.readouterr().err


def test_robot_without_collision_geometry_says_so_in_one_line(tmp_path, capsys):
    base = [*PAPER, "--quiet"]
    code = main([*base, "--self-collision"])
    err = capsys.readouterr().err
    assert err == "kinsmooth: robot planar3r: the URDF has no <collision> geometry: self-collision is off\n"
    assert code == main(base)  # the run is the same without it


def test_bad_clearance_and_srdf(tmp_path, capsys):
    base = ["--robot", "ur5", "--path", SEAM, "--start", CHOSEN, "--quiet"]
    assert main([*base, "--clearance", "-0.1"]) == 2
    assert "--clearance: must be a number >= 0" in capsys.readouterr().err
    assert main([*base, "--srdf", str(tmp_path / "none.srdf")]) == 2
    assert "no such SRDF file" in capsys.readouterr().err


def test_an_srdf_for_another_robot_is_named(tmp_path, capsys):
    srdf = tmp_path / "other.srdf"
    srdf.write_text('<robot name="x"><disable_collisions link1="nolink" link2="base_link"/></robot>')
    assert main(["--robot", "ur5", "--path", SEAM, "--task", "pose", "--start", CHOSEN, "--srdf", str(srdf),
                 "--quiet", "--step", "0.01"]) == 0
    assert f"SRDF {srdf} names 1 link the robot does not have: nolink" in capsys.readouterr().err


def test_obstacle_names_reach_the_replay_as_safe_node_names(tmp_path, capsys):
    # scene node names show as HTML in the viewer's menu: an obstacle's name is reduced as link names are
    scene = tmp_path / "cell.yaml"
    scene.write_text(open(CELL).read().replace("name: clamp", "name: \"<img src=x onerror=alert(9)>/c\""))
    html = tmp_path / "cell.html"
    out = tmp_path / "out"
    status = main(["--robot", "ur5", "--path", SEAM, "--task", "pose", "--scene", str(scene), "--start",
                   CHOSEN, "--step", "0.002", "--out", str(out), "--quiet", "--html", str(html)])
    assert status == 0, capsys.readouterr()
    drawn = [c["path"] for c in _commands(html) if c["type"] == "set_object" and "/obstacles/" in c["path"]]
    assert "/meshcat/obstacles/2__img_src_x_onerror_alert_9___c" in drawn
    assert not any(set(p) & set("<>\"'&= ") for p in drawn)

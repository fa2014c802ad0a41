"""The MeshCat replay: the self-contained HTML in a real headless Chromium, and the live server over HTTP.

Browser tests need Debian's Chromium (``apt-get install -y chromium``); without it they are skipped.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import urllib.error
import urllib.request
import xml.etree.ElementTree as ET
from pathlib import Path as FilePath

import numpy as np
import pytest
import yourdfpy
import zmq
from conftest import PAPER_PATH, PLANAR3R, ROOT

from kinsmooth.cli import main
from kinsmooth.path import Path
from kinsmooth.robot import Robot
from kinsmooth.show.replay import replay, to_html
from kinsmooth.show.text import describe
from kinsmooth.tracker import track

PLANAR = PLANAR3R
CHOSEN, TABLE1 = [0.7615, 0.5989, 0.2234], [0.8030, 0.7816, -0.5946]
B = np.array([2.9, np.sqrt(3) * 2.9])  # the paper path's end point p(2.9)
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: Seconds one headless Chromium run may take, and how many runs a page gets (it sometimes hangs).
CHROMIUM_TIMEOUT, CHROMIUM_TRIES = 30, 4  # a normal run takes under 15 s; about 1 in 8 hangs
#: Headless Chromium with no background traffic (the network is not needed and may be closed).
HEADLESS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"]
needs_chromium = pytest.mark.skipif(CHROMIUM is None,
                                    reason="needs Debian's Chromium: apt-get install -y chromium")

#: Appended to a copy of the page: reports the robot's visual nodes, the animation, and where the
#: end-effector visual is (in the robot's world frame) once the animation is scrubbed to its end.
PROBE = """<script>
setTimeout(function () {
  var root = viewer.scene_tree.find(["meshcat"]);
  var visuals = viewer.scene_tree.find(["meshcat", "robot", "visuals"]);
  var out = {visuals: Object.keys(visuals.children), meshes: 0,
             actions: viewer.animator.actions.length, duration: viewer.animator.duration};
  visuals.object.traverse(function (o) { if (o.isMesh) out.meshes++; });
  ["events/run", "events/intersection", "trials/0/event"].forEach(function (name) {
    var node = viewer.scene_tree.find(["meshcat"].concat(name.split("/")));
    out[name] = Object.keys(node.children).length;
  });
  viewer.animator.seek(viewer.animator.duration);
  viewer.scene.updateMatrixWorld(true);
  var tip = visuals.children[TIP].object;
  var p = root.object.worldToLocal(tip.getWorldPosition(new viewer.scene.position.constructor()));
  out.tip = [p.x, p.y, p.z];
  var pre = document.createElement("pre"); pre.id = "kinsmooth-probe";
  pre.textContent = JSON.stringify(out); document.body.appendChild(pre);
}, 1500);
</script>"""

#: Appended to a copy of the page: the same scene without the robot, to see the robot's pixels.
HIDE_ROBOT = '<script>viewer.set_property(["meshcat", "robot"], "visible", false);</script>'


def _ur5() -> Robot:
    share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
    urdf = FilePath(str(share)) / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
    return Robot.from_urdf(urdf, package_dirs=[str(share)])


def _urdf_visuals(urdf: str) -> int:
    """Number of <visual> elements of a URDF, read with the standard XML parser."""
    return sum(1 for _ in ET.parse(urdf).getroot().iter("visual"))


@pytest.fixture(scope="module")
def paper():
    robot, path = Robot.from_urdf(PLANAR), Path.from_csv(PAPER_PATH)
    return robot, path, track(robot, path, CHOSEN), track(robot, path, TABLE1)


@pytest.fixture(scope="module")
def ur5_run(tmp_path_factory):
    """A UR5 start, and a 16 cm straight line (CSV) from its end-effector position."""
    robot = _ur5()
    start = [0.3, -1.2, 1.5, -1.8, -1.57, 0.2]
    p0 = robot.placement(robot.to_q(start)).translation
    csv = tmp_path_factory.mktemp("ur5") / "line.csv"
    t = np.linspace(0.0, 1.0, 11)
    rows = p0 + np.outer(t, [0.0, 0.15, 0.05])
    csv.write_text("t,x,y,z\n" + "".join(f"{a:g},{x:.9f},{y:.9f},{z:.9f}\n" for a, (x, y, z) in zip(t, rows,
                                                                                                   strict=True)))
    path = Path.from_csv(csv)
    result = track(robot, path, start, step=0.01)
    assert result.reached, describe(result, robot)
    return robot, path, result


def _chromium(tmp_path: FilePath, *args: str) -> str:
    """Run headless Chromium and return its stdout.

    The output goes to a file, not a pipe: a helper process Chromium leaves behind may hold a pipe open.
    Chromium now and then hangs after its work is done; its whole process group is then killed and the
    run is tried once more.
    """
    for _ in range(CHROMIUM_TRIES):
        n = len(list(tmp_path.iterdir()))
        out = tmp_path / f"chromium-{n}.out"
        cmd = [CHROMIUM, *HEADLESS, f"--user-data-dir={tmp_path / f'profile-{n}'}", *args]
        with out.open("w") as fh:
            proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.DEVNULL, start_new_session=True)
            try:
                proc.wait(timeout=CHROMIUM_TIMEOUT)
                return out.read_text()
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    raise AssertionError(f"Chromium did not finish within {CHROMIUM_TIMEOUT} s, {CHROMIUM_TRIES} times")


def _probe(page: FilePath, tmp_path: FilePath, tip: str) -> dict:
    probed = _with_script(page, tmp_path, "probed", PROBE.replace("TIP", json.dumps(tip)))
    dom = _chromium(tmp_path, "--virtual-time-budget=4000", "--dump-dom", probed.as_uri())
    match = re.search(r'<pre id="kinsmooth-probe">(.*?)</pre>', dom)
    assert match, "the viewer did not come up (no probe output in the page)"
    return json.loads(match.group(1))


def _with_script(page: FilePath, tmp_path: FilePath, name: str, script: str) -> FilePath:
    """A copy of the page with ``script`` appended to its body."""
    text = page.read_text(encoding="utf-8")
    end = text.rindex("</body>")
    copy = tmp_path / f"{name}-{page.name}"
    copy.write_text(text[:end] + script + text[end:], encoding="utf-8")
    return copy


def _screenshot(page: FilePath, tmp_path: FilePath) -> np.ndarray:
    """RGB pixels [0-255] of the page rendered at 900 x 650 after 3 s of virtual time."""
    shot = tmp_path / f"{page.stem}.png"
    _chromium(tmp_path, "--window-size=900,650", "--virtual-time-budget=3000", f"--screenshot={shot}",
              page.as_uri())
    assert shot.is_file(), "Chromium wrote no screenshot"
    return (pytest.importorskip("matplotlib.image").imread(shot)[..., :3] * 255).astype(np.uint8)


def _check_page(page: FilePath, tmp_path: FilePath, urdf: str, tip: str, expected_tip: np.ndarray) -> dict:
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", text), "the page must not load anything"
    seen = _probe(page, tmp_path, tip)
    assert len(seen["visuals"]) == _urdf_visuals(urdf)
    assert seen["meshes"] >= len(seen["visuals"])
    assert seen["actions"] >= len(seen["visuals"]) and seen["duration"] > 1.0
    np.testing.assert_allclose(seen["tip"], expected_tip, atol=2e-3)
    shown = _screenshot(page, tmp_path)
    assert len(np.unique(shown.reshape(-1, 3), axis=0)) > 200, "the screenshot is blank"
    hidden = _screenshot(_with_script(page, tmp_path, "hidden", HIDE_ROBOT), tmp_path)
    robot_pixels = np.count_nonzero(np.any(shown != hidden, axis=2))
    assert robot_pixels > 0.001 * shown.shape[0] * shown.shape[1], "the robot is not in the screenshot"
    return seen


@needs_chromium
def test_html_of_the_paper_example_in_chromium(paper, tmp_path):
    robot, path, chosen, table1 = paper
    c = (3.1225, 5.4083)  # the paper's intersection point C of the path with the non-crossable curve
    page = to_html(robot, chosen, tmp_path / "paper.html", trials=[table1], path=path, intersections=[c])
    seen = _check_page(page, tmp_path, str(PLANAR), "ee_0", [*B, 0.0])
    assert seen["actions"] == len(seen["visuals"]) + 1  # the robot's visuals and the trial's moving tip
    assert (seen["events/run"], seen["events/intersection"], seen["trials/0/event"]) == (0, 1, 1)


@needs_chromium
def test_html_of_a_ur5_line_in_chromium(ur5_run, tmp_path):
    robot, path, result = ur5_run
    page = to_html(robot, result, tmp_path / "ur5.html", path=path)
    # where the wrist_3 mesh (no visual origin offset) must be at the end: FK by yourdfpy, not Pinocchio
    urdf = yourdfpy.URDF.load(robot.source, load_meshes=False, load_collision_meshes=False)
    urdf.update_cfg(result.joints[-1])
    _check_page(page, tmp_path, robot.source, "wrist_3_link_0", urdf.get_transform("wrist_3_link")[:3, 3])


def test_html_is_written_atomically(paper, tmp_path):
    robot, path, chosen, _ = paper
    page = to_html(robot, chosen, tmp_path / "sub" / "replay.html", path=path)
    assert page.is_file() and [p.name for p in page.parent.iterdir()] == ["replay.html"]
    assert "MeshCat.Viewer" in page.read_text(encoding="utf-8")


def test_missing_meshes_are_a_one_line_error(tmp_path, capsys):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(PLANAR.read_text().replace('<geometry><sphere radius="0.1"/></geometry>',
                                               '<geometry><mesh filename="package://nowhere/tip.stl"/></geometry>'))
    status = main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", ",".join(map(str, CHOSEN)),
                   "--quiet", "--html", str(tmp_path / "replay.html")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "cannot load the visual meshes" in err
    assert not (tmp_path / "replay.html").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_server_serves_the_viewer_and_shuts_down(paper):
    robot, path, chosen, table1 = paper
    port = _free_port()
    with replay(robot, chosen, trials=[table1], path=path, port=port) as live:
        assert live.url == f"http://127.0.0.1:{port}/static/"
        page = urllib.request.urlopen(live.url, timeout=5).read().decode()
        assert "meshcat-pane" in page and "main.min.js" in page
        assert len(urllib.request.urlopen(live.url + "main.min.js", timeout=5).read()) > 100_000
        scene = live.visualizer.static_html()  # the scene as the server holds it
        assert scene.count("handle_command_bytearray") >= _urdf_visuals(str(PLANAR))
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(live.url, timeout=2)


@needs_chromium
def test_live_viewer_connects_from_chromium(paper, tmp_path):
    robot, path, chosen, _ = paper
    with replay(robot, chosen, path=path, port=_free_port()) as live:
        window = live.visualizer.window
        window.zmq_socket.setsockopt(zmq.RCVTIMEO, 30_000)
        browser = subprocess.Popen([CHROMIUM, *HEADLESS, f"--user-data-dir={tmp_path / 'profile'}",
                                    "--virtual-time-budget=3000", "--dump-dom", live.url],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            assert window.wait() == "ok"  # the server saw the page open its websocket
        finally:
            browser.kill()
            browser.wait()


def test_cli_replay_serves_until_ctrl_c():
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "kinsmooth.cli", "--urdf", str(PLANAR), "--path",
                             str(PAPER_PATH), "--start", ",".join(map(str, CHOSEN)), "--quiet", "--replay",
                             "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        assert lines[0].startswith("OK: ")
        assert lines[1].strip() == f"replay at http://127.0.0.1:{port}/static/ (Ctrl-C to stop)"
        # generous bounds: on a loaded machine the server's start and shutdown can take many seconds
        page = urllib.request.urlopen(f"http://127.0.0.1:{port}/static/", timeout=30).read()
        assert b"meshcat-pane" in page
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _scene_commands(page: FilePath) -> list[dict]:
    """The MeshCat commands inlined in an HTML replay, decoded."""
    import base64

    import umsgpack
    text = page.read_text(encoding="utf-8")
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", text).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]


def test_html_of_a_reduced_model_keeps_every_mesh(tmp_path):
    """A mid-chain end-effector frame locks the wrist joints; their links still show, at the locked pose."""
    robot = _ur5()
    arm = Robot.from_urdf(robot.source, frame="forearm_link", package_dirs=robot.package_dirs)
    assert arm.nv == 3
    start = [0.3, -1.2, 1.5]
    # the frame sits on the elbow's axis, which moves it in x,y (and z) with the shoulder only: the xy task
    p0 = arm.placement(arm.to_q(start)).translation[:2]
    line = Path([0.0, 1.0], [p0, p0 + [0.0, 0.05]], ("x", "y"))
    result = track(arm, line, start, step=0.02)
    commands = _scene_commands(to_html(arm, result, tmp_path / "forearm.html"))
    meshes = [c for c in commands if c["type"] == "set_object" and "/robot/visuals/" in c["path"]]
    assert len(meshes) == _urdf_visuals(robot.source)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert len(animation["animations"]) == len(meshes)
    assert len(animation["animations"][0]["clip"]["tracks"][0]["keys"]) == len(result.t)

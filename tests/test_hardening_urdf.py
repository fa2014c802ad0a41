"""Issue #11, class 3: URDFs that were accepted wrongly, gave misleading messages or flooded stderr."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_PATH, PLANAR3R

from kinsmooth import urdf_check
from kinsmooth.bounds import MAX_JOINTS, MAX_LINKS
from kinsmooth.cli import main
from kinsmooth.errors import URDFError
from kinsmooth.robot import SAMPLING_TURNS, Robot

TABLE1 = "0.8030,0.7816,-0.5946"


def _mutated(tmp_path, old: str, new: str):
    text = PLANAR3R.read_text()
    assert old in text
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text.replace(old, new, 1))
    return urdf


def _chain(tmp_path, n: int):
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                     '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
                     '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>' for i in range(n))
    urdf = tmp_path / f"chain{n}.urdf"
    urdf.write_text(f'<robot name="chain">{links}{joints}</robot>')
    return urdf


def test_zero_length_axis_names_the_joint(tmp_path):
    urdf = _mutated(tmp_path, '<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>')
    with pytest.raises(URDFError, match="joint 'joint1': <axis xyz='0 0 0'> has zero length"):
        Robot.from_urdf(urdf)


@pytest.mark.parametrize("value, expected", [
    ("nan 0 0", "xyz='nan 0 0' is not finite"),
    ("inf 0 0", "xyz='inf 0 0' is not finite"),
    ("1e300 0 0", "xyz='1e300 0 0' is beyond 1e\\+06"),
    ("4 0", "xyz='4 0' must be 3 numbers"),
])
def test_bad_origins_say_so(tmp_path, value, expected):
    urdf = _mutated(tmp_path, '<origin xyz="4 0 0"', f'<origin xyz="{value}"')
    with pytest.raises(URDFError, match=f"<origin> of joint 'joint2': attribute {expected}"):
        Robot.from_urdf(urdf)


def test_urdfdom_rejection_is_one_line_with_its_reason(tmp_path, capfd):
    """Two root links pass the XML checks; urdfdom rejects the file. Its own lines (written by C++ to
    file descriptor 2) are silenced; ours gives its reason."""
    urdf = _mutated(tmp_path, '<link name="base">', '<link name="orphan"/><link name="base">')
    status = main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", TABLE1, "--quiet"])
    err = capfd.readouterr().err
    assert status == 2 and err.count("\n") == 1, err
    assert "Two root links found" in err and "at line" not in err


@pytest.mark.parametrize("old, new, expected", [
    ('type="revolute"', 'type="bogus"', "joint 'joint1': type 'bogus' is not a URDF joint type"),
    ('<child link="link2"/>', '<child link="nolink"/>', "joint 'joint2': <child> names link 'nolink'"),
    ('<robot name="planar3r">', "<robot>", "<robot> has no name attribute"),
    ('<box size="4 0.24 0.12"/>', '<box size="4 x 0.12"/>', "<box> of link 'link1': attribute size"),
    ('velocity="1"/>', 'velocity="-1"/>', "joint 'joint1': <limit velocity='-1'> is negative"),
])
def test_malformed_elements_are_named(tmp_path, capfd, old, new, expected):
    urdf = _mutated(tmp_path, old, new)
    status = main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--start", TABLE1, "--quiet"])
    err = capfd.readouterr().err
    assert status == 2 and err.count("\n") == 1 and expected in err, err


def test_joint_count_bound(tmp_path):
    assert Robot.from_urdf(_chain(tmp_path, 20)).nv == 20
    with pytest.raises(URDFError, match=f"{MAX_JOINTS + 1} movable joints; at most {MAX_JOINTS}"):
        Robot.from_urdf(_chain(tmp_path, MAX_JOINTS + 1))


def test_link_count_bound(tmp_path):
    # fixed links count too: Pinocchio's model build grows with their square (60,000 took a minute)
    extra = "".join(f'<link name="f{i}"/><joint name="fj{i}" type="fixed"><parent link="ee"/>'
                    f'<child link="f{i}"/></joint>' for i in range(MAX_LINKS))
    urdf = _mutated(tmp_path, "</robot>", extra + "</robot>")
    with pytest.raises(URDFError, match=f"robot has {MAX_LINKS + 5} links; at most {MAX_LINKS}"):
        Robot.from_urdf(urdf)


def test_urdf_file_size_bound(tmp_path, monkeypatch):
    monkeypatch.setattr(urdf_check, "MAX_URDF_BYTES", 1000)
    with pytest.raises(URDFError, match="at most 1000 bytes"):
        Robot.from_urdf(PLANAR3R)


def test_ik_seeds_of_a_revolute_joint_with_vast_limits_are_drawn_within_a_few_turns(tmp_path):
    # +-1e9 rad: an angle keeps 1e-7 rad of precision there, and every posture lies within a turn modulo 2 pi
    urdf = _mutated(tmp_path, 'lower="-1.0471975511965976" upper="1.0471975511965976"',
                    'lower="-1e9" upper="1e9"')
    robot = Robot.from_urdf(urdf)
    lo, up = robot.sampling_box()
    window = 2 * np.pi * SAMPLING_TURNS
    assert lo[0] == -window and up[0] == window and robot.lower[0] == -1e9
    assert np.array_equal(lo[1:], robot.lower[1:]) and np.array_equal(up[1:], robot.upper[1:])
    status = main(["--urdf", str(urdf), "--path", str(PAPER_PATH), "--candidates", "8", "--quiet"])
    assert status == 0
    # both limits far from 0: the window starts at the lower one (and spans 8 turns: every posture)
    far = Robot.from_urdf(_mutated(tmp_path, 'lower="-1.0471975511965976" upper="1.0471975511965976"',
                                   'lower="100" upper="1e9"'))
    assert far.sampling_box()[0][0] == 100 and far.sampling_box()[1][0] == 100 + 2 * window

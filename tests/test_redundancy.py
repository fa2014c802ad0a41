"""Redundancy resolutions: the self-motion term ``P w`` stays in the task's null space and leaves the paper's
structure (constraint, ``z``, events, order 2) intact; the shipped planar 4R sweep needs it."""

import json

import numpy as np
import pytest
from conftest import ROOT, random_coordinates

from kinsmooth import Path, Robot
from kinsmooth.cli import main
from kinsmooth.dae import LOBATTO_IIIA_2, IndexTwoDAE, LobattoIIIA, StepStatus
from kinsmooth.errors import OptionError
from kinsmooth.options import TrackOptions
from kinsmooth.redundancy import (
    LIMITS_GAIN,
    JointLimits,
    Manipulability,
    WeightedSum,
    make_self_motion,
    name_of,
    project,
)
from kinsmooth.search import sample_starts, search
from kinsmooth.show.json_report import search_summary
from kinsmooth.tasks import make_task
from kinsmooth.tracker import track

PLANAR4R = ROOT / "robots" / "planar4r.urdf"
PLANAR4R_TIGHT = ROOT / "robots" / "planar4r_tight.urdf"
SWEEP = ROOT / "paths" / "planar4r_sweep.csv"
PATHS = ROOT / "paths"


def track_with(robot, path, start, self_motion, task=None, **kw):
    """The one place the tests pass a resolution to the tracker (``TrackOptions.self_motion``)."""
    return track(robot, path, start, task=task, options=TrackOptions(self_motion=self_motion, **kw))


def test_projection_is_in_the_null_space(robots):
    robot, rng = robots("panda"), np.random.default_rng(1)
    for _ in range(20):
        q = robot.to_q(random_coordinates(robot, rng))
        J = robot.placement_and_jacobian(q)[1]
        w = rng.normal(size=robot.nv)
        for rows in ([0, 1, 2], list(range(6))):
            Pw = project(J[rows], w)
            assert np.abs(J[rows] @ Pw).max() <= 1e-12
            np.testing.assert_allclose(project(J[rows], Pw), Pw, atol=1e-12)  # a projector
        square = J[:, :6]  # 6 x 6: no null space, P = 0
        assert np.abs(project(square, w[:6])).max() <= 1e-12


@pytest.mark.parametrize("kind", ["xyz", "pose"])
def test_manipulability_gradient_matches_finite_differences(robots, kind):
    robot, rng = robots("panda"), np.random.default_rng(2)
    term = Manipulability(robot, kind)
    for _ in range(5):
        q = robot.to_q(random_coordinates(robot, rng))
        grad, eps = term.gradient(q), 1e-5
        log_m = [np.log([term.measure(robot.integrate(q, s * eps * e)) for s in (1, -1)])
                 for e in np.eye(robot.nv)]
        fd = [(plus - minus) / (2 * eps) for plus, minus in log_m]
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * np.abs(grad).max())


@pytest.mark.parametrize("barrier", [False, True])
def test_limit_potential_gradient_matches_finite_differences(robots, barrier):
    robot, rng = robots("kinova"), np.random.default_rng(3)  # joints 1, 4, 6 continuous: left free
    term = JointLimits(robot, barrier=barrier)
    for _ in range(5):
        mid = robot.neutral_coordinates()
        q = robot.to_q(mid + 0.8 * (random_coordinates(robot, rng) - mid))  # |s| <= 0.8
        eps = 1e-6
        fd = [(term.potential(robot.integrate(q, eps * e)) - term.potential(robot.integrate(q, -eps * e)))
              / (2 * eps) for e in np.eye(robot.nv)]
        np.testing.assert_allclose(term.gradient(q), fd, rtol=1e-5, atol=1e-8)
        continuous = [j.idx_v for j in robot.joints if j.continuous]
        assert np.all(term(q, None)[continuous] == 0)


def test_specs(planar3r):
    assert make_self_motion(None, planar3r, "xy") is None
    assert make_self_motion("min-norm", planar3r, "xy") is None
    assert name_of(None) == "min-norm"
    limits = make_self_motion("limits", planar3r, "xy", span=0.4)
    assert isinstance(limits, JointLimits) and limits.name == "limits"
    assert limits.gain == pytest.approx(JointLimits(planar3r).gain / 0.4)  # gains are per traversal
    mixed = make_self_motion("limits=1,manipulability=0.5", planar3r, "xy")
    assert isinstance(mixed, WeightedSum) and mixed.name == "limits=1,manipulability=0.5"
    q = planar3r.to_q([0.3, -0.2, 0.5])
    J = planar3r.placement_and_jacobian(q)[1][:2]
    np.testing.assert_allclose(mixed(q, J), mixed.terms[0][1](q, J) + 0.5 * mixed.terms[1][1](q, J))
    for bad in ("limit", "limits=0", "limits=x", "limits,limits", "limits=nan", "limits=1e308"):
        with pytest.raises(OptionError, match="^redundancy: "):
            make_self_motion(bad, planar3r, "xy")


def _min_norm_z(task, q, t):
    G = task.evaluate(q, t)[1]
    return -np.linalg.solve(G @ G.T, task.g_t(q, t))


@pytest.mark.parametrize("spec", ["limits", "manipulability"])
def test_self_motion_keeps_the_constraint_and_z(robots, spec):
    """Residual <= 1e-9 after every step, z that of the minimum-norm flow at the same (t, q) (to 1e-9 of
    its size: a step's point takes its Jacobians from the last Newton iterate, within the Newton tolerance
    of q), J P w = 0."""
    robot, path = robots("panda"), Path.from_csv(PATHS / "panda_circle.csv")
    task = make_task(robot, path, "xyz")
    start = sample_starts(robot, path, task, count=1)[0]
    motion = make_self_motion(spec, robot, task.kind)
    run = track_with(robot, path, start, motion, task=task, step=0.002)
    plain = track_with(robot, path, start, None, task=task, step=0.002)
    assert run.steps > 100 and run.max_residual <= 1e-9
    common = np.intersect1d(run.t, plain.t)  # the grid points both reached (a run may halve steps)
    steered = run.joints[np.searchsorted(run.t, common)] - plain.joints[np.searchsorted(plain.t, common)]
    assert len(common) > 100 and np.abs(steered).max() > 1e-3  # it steers
    for k in range(1, run.steps + 1, 7):
        q, t = run.q[k], run.t[k]
        z = _min_norm_z(task, q, t)
        np.testing.assert_allclose(run.z[k], z, rtol=0, atol=1e-9 * np.abs(z).max())
        J = task.evaluate(q, t)[1]
        assert np.abs(J @ project(J, motion(q, J))).max() <= 1e-12


def test_not_redundant_ur5_seam_is_unchanged(robots):
    robot, path = robots("ur5"), Path.from_csv(PATHS / "ur5_weld_seam.csv")
    task = make_task(robot, path, "pose")
    start = sample_starts(robot, path, task, count=1)[0]
    plain = track_with(robot, path, start, None, task=task, step=0.002)
    steered = track_with(robot, path, start, make_self_motion("limits=1,manipulability=1", robot, "pose"),
                         task=task, step=0.002)
    assert steered.status == plain.status and steered.steps == plain.steps > 100
    np.testing.assert_allclose(steered.q, plain.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(steered.z, plain.z, rtol=0, atol=1e-12)


def test_joint_limit_event_is_located_with_self_motion(planar3r, paper_path):
    """With w != 0 a run still stops at a joint limit, located within the step to the step's accuracy
    (w here ascends the limit potential, driving the joints towards their limits)."""
    starts = sample_starts(planar3r, paper_path, "xy", count=4)
    motion = JointLimits(planar3r, gain=-LIMITS_GAIN / 0.4)
    coarse = [track_with(planar3r, paper_path, s, motion, step=0.001) for s in starts]
    run, start = next((r, s) for r, s in zip(coarse, starts, strict=True) if r.status.value == "joint_limit")
    fine = track_with(planar3r, paper_path, start, motion, step=0.0005)
    e, f = run.event, fine.event
    assert f.kind == e.kind == "joint_limit" and f.joint == e.joint
    assert min(run.t[-2], run.t[-1]) <= e.t_star <= max(run.t[-2], run.t[-1])
    joint = planar3r.joints[e.joint_index]
    assert min(abs(e.q_star[e.joint_index] - joint.lower), abs(e.q_star[e.joint_index] - joint.upper)) < 1e-9
    assert abs(e.t_star - f.t_star) < 1e-5


def test_singularity_event_is_located_with_self_motion():
    """With w != 0 a run stops where the task Jacobian's smallest singular value reaches singular_tol:
    the planar 4R pulled out to 3.999 m of its 4 m reach must stretch out whatever its self-motion."""
    robot, t = Robot.from_urdf(PLANAR4R), np.linspace(0.0, 1.0, 5)
    path = Path(t, np.c_[3.6 + 0.399 * t, 0.2 * t], ["x", "y"])
    task = make_task(robot, path, "xy")
    start = sample_starts(robot, path, task, count=1)[0]
    for spec in ("limits", "manipulability"):
        motion = make_self_motion(spec, robot, "xy")
        coarse, fine = (track_with(robot, path, start, motion, task=task, step=h) for h in (0.004, 0.002))
        e, f = coarse.event, fine.event
        assert coarse.status.value == fine.status.value == "singularity" and coarse.fraction < 1
        assert coarse.max_residual <= 1e-9
        assert min(coarse.t[-2], coarse.t[-1]) <= e.t_star <= max(coarse.t[-2], coarse.t[-1])
        G = task.evaluate(robot.to_q(e.q_star), e.t_star)[1]
        assert np.linalg.svd(G, compute_uv=False)[-1] == pytest.approx(TrackOptions().singular_tol, abs=1e-8)
        assert abs(e.t_star - f.t_star) < 1e-6
        np.testing.assert_allclose(e.point, path.value(e.t_star), atol=1e-8)


class SphereWithSpin(IndexTwoDAE):
    """``y' = G^T z + P w``, ``0 = |y|^2 - r(t)^2`` in R^3 with ``w = a x y + c y`` (``P`` drops ``c y``).

    Solution: ``y = r(t) exp(t [a]x) y0`` (|y0| = 1), ``z = r'/(2 r)`` with ``r = exp(sin t)``.
    """

    n_v, n_z, linear_in_z = 3, 1, True  # as the tracker: the consistent z is -S^-1 g_t since G P w = 0
    a, c = np.array([0.3, -0.5, 1.0]), 0.7

    def evaluate(self, t, y, z):
        G = 2 * y.reshape(1, 3)
        w = np.cross(self.a, y) + self.c * y
        return G.T @ z + project(G, w), np.array([y @ y - np.exp(2 * np.sin(t))])

    def jacobians(self, t, y, z):
        G = 2 * y.reshape(1, 3)
        return G.T, G

    def g_t(self, t, y):
        return np.array([-2 * np.cos(t) * np.exp(2 * np.sin(t))])


def _exact(t):
    a = SphereWithSpin.a
    theta, k = np.linalg.norm(a) * t, a / np.linalg.norm(a)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
    return np.exp(np.sin(t)) * R @ np.array([1.0, 0.0, 0.0])


def test_dae_order_two_with_a_null_space_term():
    hs = np.array([0.04, 0.02, 0.01, 0.005])
    errors = []
    for h in hs:
        solver = LobattoIIIA(SphereWithSpin(), 0.0, _exact(0.0), 1.0, h, tableau=LOBATTO_IIIA_2)
        err = 0.0
        while solver.status is StepStatus.RUNNING:
            solver.step()
            err = max(err, np.abs(solver.y - _exact(solver.t)).max())
            assert solver.residual < 1e-9
            G, g_t = 2 * solver.y, SphereWithSpin().g_t(solver.t, solver.y)[0]
            # z is the minimum-norm flow's at the same (t, y) (G P w = 0), hence exact to the residual
            assert solver.z[0] == pytest.approx(-g_t / (G @ G), abs=1e-12)
            assert solver.z[0] == pytest.approx(np.cos(solver.t) / 2, abs=1e-8)
        assert solver.status is StepStatus.FINISHED
        errors.append(err)
    slope = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    assert 1.9 < slope < 2.1, slope  # measured: 1.99


@pytest.mark.parametrize("urdf, starts", [(PLANAR4R, 8), (PLANAR4R_TIGHT, 24)])
def test_planar4r_sweep_needs_the_self_motion(urdf, starts):
    """The shipped example: no start tracks it with the minimum-norm flow; with limits some do, and the
    default search falls back to limits and reports the resolution of every trial (planar4r.urdf: of 8
    sampled starts; planar4r_tight.urdf, joints +-110 degrees: of every sampled start, 64 measured)."""
    robot, path = Robot.from_urdf(urdf), Path.from_csv(SWEEP)
    found = search(robot, path, candidates=starts, refine_evaluations=0, step=0.002)
    plain, steered = found.trials[:starts], found.trials[starts:]
    assert [tr.redundancy for tr in found.trials] == ["min-norm"] * starts + ["limits"] * starts
    assert all(tr.run.status.value == "joint_limit" for tr in plain)
    assert [tr.q0.tolist() for tr in plain] == [tr.q0.tolist() for tr in steered]  # the same starts
    assert sum(tr.reached for tr in steered) >= 3 and found.chosen.redundancy == "limits"
    assert found.chosen.run.max_residual <= 1e-9
    summary = search_summary(found, robot)
    assert summary["chosen"]["redundancy"] == "limits"
    assert {t["redundancy"] for t in summary["trials"]} == {"min-norm", "limits"}


def test_cli_redundancy(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["--urdf", str(PLANAR4R), "--path", str(SWEEP), "--candidates", "4", "--step", "0.002",
                 "--refine-evaluations", "0", "--barrier-check", "off", "--redundancy", "limits",
                 "--redundancy", "min-norm", "--out", str(out), "--quiet"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["chosen"]["redundancy"] == "limits"
    assert [t["redundancy"] for t in report["trials"]] == ["limits"] * 4 + ["min-norm"] * 4
    code = main(["--urdf", str(PLANAR4R), "--path", str(SWEEP), "--redundancy", "limits=-1"])
    assert code == 2 and "--redundancy: the weight of 'limits'" in capsys.readouterr().err

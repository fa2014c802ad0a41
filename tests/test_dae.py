"""The generic index-2 DAE solver on a problem with a closed-form solution.

    y' = z y + (-y2, y1),   0 = |y|^2 - r(t)^2,   r(t) = exp(sin t)

has the solution y = r(t) (cos t, sin t), z = cos t (differentiate |y|^2 = r^2: 2 z r^2 = 2 r r').
"""

import numpy as np
import pytest

from kinsmooth.dae import LOBATTO_IIIA_2, LOBATTO_IIIA_3, NEWTON_MAXITER, IndexTwoDAE, LobattoIIIA, StepStatus


class Spiral(IndexTwoDAE):
    n_v, n_z = 2, 1  # f is affine in z, not linear: the consistent z takes Newton iterations

    def evaluate(self, t, y, z):
        f = z[0] * y + np.array([-y[1], y[0]])
        return f, np.array([y @ y - np.exp(2 * np.sin(t))])

    def jacobians(self, t, y, z):
        return y.reshape(2, 1), 2 * y.reshape(1, 2)

    def g_t(self, t, y):
        return np.array([-2 * np.cos(t) * np.exp(2 * np.sin(t))])


def exact_y(t):
    return np.exp(np.sin(t)) * np.array([np.cos(t), np.sin(t)])


def global_error(h, tableau, z_correction=True, t_end=1.0):
    solver = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), t_end, h, tableau=tableau, z_correction=z_correction)
    err = 0.0
    while solver.status is StepStatus.RUNNING:
        solver.step()
        err = max(err, np.max(np.abs(solver.y - exact_y(solver.t))))
    assert solver.status is StepStatus.FINISHED and solver.t == t_end
    return err, solver


@pytest.mark.parametrize("z_correction", [True, False])
def test_trapezoidal_rule_is_second_order_in_y(z_correction):
    hs = np.array([0.04, 0.02, 0.01, 0.005])
    errors = np.array([global_error(h, LOBATTO_IIIA_2, z_correction)[0] for h in hs])
    slope = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    # measured: 2.03 with z correction, 2.00 without
    assert 1.9 < slope < 2.1, slope


def test_three_stage_lobatto_iiia_is_fourth_order_in_y():
    hs = np.array([0.04, 0.02, 0.01])
    errors = np.array([global_error(h, LOBATTO_IIIA_3)[0] for h in hs])
    slope = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    assert 3.8 < slope < 4.3, slope  # measured: 3.95


def test_initial_z_solves_the_hidden_constraint_and_z_corrected_is_exact():
    _, solver = global_error(0.01, LOBATTO_IIIA_2)
    assert abs(solver.z[0] - np.cos(solver.t)) < 1e-3
    fresh = LobattoIIIA(Spiral(), 0.3, exact_y(0.3), 1.0, 0.01)
    assert fresh.z[0] == pytest.approx(np.cos(0.3), abs=1e-12)


def test_constraint_holds_after_every_step_and_counters_add_up():
    solver = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 1.0, 0.01)
    steps = 0
    while solver.status is StepStatus.RUNNING:
        solver.step()
        steps += 1
        assert solver.residual < 1e-9
        assert 1 <= solver.newton_iterations < NEWTON_MAXITER
    assert solver.n_steps == steps == 100
    # one factorisation per step, two at the start (at z = 0, then at the consistent z: f is not linear in z)
    assert solver.njev == solver.nlu == steps + 2


def test_backward_steps_and_shortened_last_step():
    solver = LobattoIIIA(Spiral(), 1.0, exact_y(1.0), 0.0, -0.03)
    while solver.status is StepStatus.RUNNING:
        solver.step()
    assert solver.t == 0.0 and solver.n_steps == 34
    assert np.max(np.abs(solver.y - exact_y(0.0))) < 1e-3


class Singular(Spiral):
    def jacobians(self, t, y, z):
        return np.zeros((2, 1)), 2 * y.reshape(1, 2)


def test_failure_status_when_newton_matrix_is_singular():
    solver = LobattoIIIA(Singular(), 0.0, exact_y(0.0), 1.0, 0.01, z0=np.zeros(1))
    solver.step()
    assert solver.status is StepStatus.FAILED and "singular" in solver.message


def test_failure_status_when_newton_does_not_converge():
    solver = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 1.0, 0.5, newton_maxiter=1, newton_tol=1e-14)
    solver.step()
    assert solver.status is StepStatus.FAILED and "did not converge" in solver.message
    with pytest.raises(RuntimeError):
        solver.step()


def test_step_pointing_away_is_rejected():
    with pytest.raises(ValueError):
        LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 1.0, -0.01)


def test_dense_output_interpolates_within_the_integration_error():
    """Between steps the cubic Hermite interpolant is as accurate as the steps (order 2 overall)."""
    errors = []
    for h in (0.02, 0.01):
        solver = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 1.0, h)
        err = node = 0.0
        while solver.status is StepStatus.RUNNING:
            solver.step()
            interp = solver.dense_output()
            assert np.allclose(interp(interp.t_new), solver.y, atol=1e-14)
            for s in (0.25, 0.5, 0.75):
                t = interp.t_old + s * (interp.t_new - interp.t_old)
                err = max(err, np.max(np.abs(interp(t) - exact_y(t))))
            node = max(node, np.max(np.abs(solver.y - exact_y(solver.t))))
        assert err < 1.01 * node
        errors.append(err)
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.1)


class CubicSpiral(Spiral):
    """The same solution with f nonlinear in z: y' = (z + z^3 - cos^3 t) y + (-y2, y1), z = cos t."""

    linear_in_z = False

    def evaluate(self, t, y, z):
        f = (z[0] + z[0] ** 3 - np.cos(t) ** 3) * y + np.array([-y[1], y[0]])
        return f, np.array([y @ y - np.exp(2 * np.sin(t))])

    def jacobians(self, t, y, z):
        return (1 + 3 * z[0] ** 2) * y.reshape(2, 1), 2 * y.reshape(1, 2)


def test_nonlinear_in_z_problem_second_order_and_consistent_start():
    fresh = LobattoIIIA(CubicSpiral(), 0.3, exact_y(0.3), 1.0, 0.01)
    assert fresh.z[0] == pytest.approx(np.cos(0.3), abs=1e-9)
    errors = []
    hs = np.array([0.01, 0.005, 0.0025])
    for h in hs:
        solver = LobattoIIIA(CubicSpiral(), 0.0, exact_y(0.0), 1.0, h)
        while solver.status is StepStatus.RUNNING:
            solver.step()
        assert solver.status is StepStatus.FINISHED
        errors.append(np.max(np.abs(solver.y - exact_y(1.0))))
    slope = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    assert 1.9 < slope < 2.1, slope


class AffineSpiral(Spiral):
    """The spiral declared affine in z: ``f = y z + f_0`` with ``f_0 = (-y2, y1)`` (a w-like term, as the
    tracker's self-motion ``P w``), so the consistent z is one linear solve with the offset."""

    linear_in_z = True

    def offset(self, t, y):
        return np.array([-y[1], y[0]])


def affine_error(h):
    solver = LobattoIIIA(AffineSpiral(), 0.0, exact_y(0.0), 1.0, h)
    reference = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 1.0, h)
    err, z_gap = 0.0, abs(solver.z[0] - reference.z[0])
    while solver.status is StepStatus.RUNNING:
        solver.step()
        reference.step()
        err = max(err, np.max(np.abs(solver.y - exact_y(solver.t))))
        z_gap = max(z_gap, abs(solver.z[0] - reference.z[0]))
    return err, z_gap


def test_affine_shortcut_is_exact_and_second_order():
    hs = np.array([0.04, 0.02, 0.01, 0.005])
    results = [affine_error(h) for h in hs]
    slope = np.polyfit(np.log(hs), np.log([e for e, _ in results]), 1)[0]
    assert 1.9 < slope < 2.1, slope
    # the one-solve z equals the Newton-iterated z of the same DAE
    assert max(gap for _, gap in results) < 1e-10


def test_a_failed_step_is_halved_and_the_grid_resumes():
    # h = 1.2 fails (Newton diverges on the spiral); halved steps reach t = 1.2, then full steps again
    solver = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 2.4, 1.2, max_halvings=8, newton_maxiter=4)
    ts = [solver.t]
    while solver.status is StepStatus.RUNNING:
        solver.step()
        ts.append(solver.t)
    assert solver.status is StepStatus.FINISHED and solver.n_halvings > 0
    assert 1.2 in ts and ts[-1] == 2.4
    assert abs(np.linalg.norm(solver.y) - np.exp(np.sin(2.4))) < 1e-9
    no_halving = LobattoIIIA(Spiral(), 0.0, exact_y(0.0), 2.4, 1.2, newton_maxiter=4)
    no_halving.step()
    assert no_halving.status is StepStatus.FAILED

"""Fixed-step Lobatto IIIA integration of index-2 DAEs with modified Newton iterations.

The arrays of one step are small (a few joints and constraints): their products use ``ndarray.dot``,
about half the per-call cost of ``@`` there, and their largest entries Python's ``max``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv as _gesv

from .problem import IndexTwoDAE
from .tableau import LOBATTO_IIIA_2, Tableau

#: Newton stops when the largest correction of y is at most this [units of y]; without ``z_correction``
#: that of h*z too (with it, the step's z is solved anew from the hidden constraint at the new point: the
#: stage Z matters only through y, whose correction the test bounds).
NEWTON_TOL = 1e-10
#: Newton iterations allowed per step before the step fails.
NEWTON_MAXITER = 10
#: A correction growing by more than this factor between iterations means Newton diverges.
NEWTON_DIVERGENCE = 2.0
#: Weights of the last 1 to 5 increments (latest first) extrapolating the next one (a polynomial through
#: them, up to quartic: on a smooth path the first Newton correction is then mostly within the tolerance;
#: a higher degree gains less than the increments' own Newton errors, amplified by the weights, cost).
_EXTRAPOLATION = {1: np.array([1.0]), 2: np.array([2.0, -1.0]), 3: np.array([3.0, -3.0, 1.0]),
                  4: np.array([4.0, -6.0, 4.0, -1.0]), 5: np.array([5.0, -10.0, 10.0, -5.0, 1.0])}
#: Steps whose sizes differ by less than this fraction count as equal (for the predictor).
SAME_STEP = 1e-9
#: Steps closer than this fraction of |h| to ``t_bound`` land on it exactly.
T_BOUND_SNAP = 1e-9


def _max_abs(a: np.ndarray) -> float:
    """The largest ``|a_i|`` of a small array, ``inf`` when an entry is not finite or the entries' sum
    overflows (on the few entries of one configuration Python's ``max`` costs a third of a NumPy
    reduction)."""
    values = a.ravel().tolist()
    if not math.isfinite(sum(values)):  # an entry inf or NaN (max would lose a NaN)
        return math.inf
    return max(map(abs, values), default=0.0)


class StepStatus(enum.Enum):
    """State of a :class:`LobattoIIIA` solver."""

    RUNNING = "running"
    FINISHED = "finished"
    FAILED = "failed"


@dataclass(frozen=True)
class SolverState:
    """Where a solver on a step grid stands after an accepted step: enough for another solver on the same
    grid (same ``t0`` and ``h``) to make its next steps (:meth:`LobattoIIIA.restore`).

    Attributes:
        t, y, z, f: the point, its algebraic variables and ``f`` there.
        stage_z: the last step's last stage ``Z`` (``None`` before the first step).
        residual, newton_iterations: of the last step.
        n_steps: steps taken (halved ones included); ``grid_steps``: grid points reached.
        dy_history, dZ_history, n_increments, last_h: the predictor's increments (latest first), how many
            are of the last step's size, and that size.
        counts: work so far (problem evaluations, Jacobian evaluations, factorizations).
    """

    t: float
    y: np.ndarray
    z: np.ndarray
    f: np.ndarray
    stage_z: np.ndarray | None
    residual: float
    newton_iterations: int
    n_steps: int
    grid_steps: int
    dy_history: np.ndarray
    dZ_history: np.ndarray
    n_increments: int
    last_h: float
    counts: tuple[int, int, int]


class StepInterpolant:
    """Cubic Hermite interpolant of ``y`` over one step, in tangent coordinates at the step's start.

    Matches ``y`` and ``y' = f`` at both ends: ``y(t) = integrate(y_old, d(s))`` with ``s = (t - t_old) / h``
    and ``d`` the cubic through ``0`` and ``difference(y_old, y_new)`` with slopes ``h f_old``, ``h f_new``
    (on a manifold ``f_new`` is read in the tangent space at ``y_old``, which is exact to first order in h).

    Attributes:
        t_old, t_new: the step's ends.
    """

    def __init__(self, problem: IndexTwoDAE, t_old: float, y_old: np.ndarray, f_old: np.ndarray,
                 t_new: float, y_new: np.ndarray, f_new: np.ndarray):
        self.problem, self.t_old, self.t_new, self.y_old = problem, t_old, t_new, y_old
        h = t_new - t_old
        self._h = h
        self._d, self._f0, self._f1 = problem.difference(y_old, y_new), h * f_old, h * f_new

    def __call__(self, t: float) -> np.ndarray:
        """``y`` at ``t`` (within the step)."""
        s = (t - self.t_old) / self._h
        s2, s3 = s * s, s * s * s
        d = (s3 - 2 * s2 + s) * self._f0 + (3 * s2 - 2 * s3) * self._d + (s3 - s2) * self._f1
        return self.problem.integrate(self.y_old, d)


class LobattoIIIA:
    """Step ``y' = f(t, y, z), 0 = g(t, y)`` from ``t0`` to ``t_bound`` with a fixed step ``h``.

    Each step solves the stage equations of the tableau (paper Eq. 10 for two stages) by modified Newton
    iterations whose matrix is frozen at the start of the step (paper Eq. 11): ``f_y`` is neglected and
    ``f_z``, ``g_y`` are taken at ``(t_n, y_n, z_n)``. The linear solves reduce to the n_z x n_z matrix
    ``g_y f_z``, factored once per step. After a step, ``z`` is either the last stage value ``Z_s`` or,
    with ``z_correction``, re-solved from the hidden constraint ``g_y f + g_t = 0`` (paper Eq. 7).

    Args:
        problem: the DAE.
        t0: initial time.
        y0: initial point (``g(t0, y0)`` should be zero; the first step projects it otherwise).
        t_bound: final time; the last step is shortened to land on it.
        h: step; its sign must point from ``t0`` to ``t_bound``.
        z0: initial algebraic variables; ``None`` solves them from the hidden constraint.
        tableau: a Lobatto IIIA tableau.
        z_correction: re-solve ``z`` from the hidden constraint after every step.
        newton_tol: see :data:`NEWTON_TOL`.
        newton_maxiter: see :data:`NEWTON_MAXITER`.
        max_halvings: a step whose Newton iteration fails is retried with half the size, down to the grid
            step halved this many times; the halved steps then go on to the next grid point ``t0 + k h``
            (halved again where one fails, down to that smallest step: the halvings between two grid
            points add up) and the full step resumes there.

    Attributes:
        t, y, z: current point; ``f``: ``y'`` there; :meth:`dense_output` interpolates the last step.
        stage_z: last stage ``Z_s`` of the last step (``None`` before).
        status, message: solver state and the reason of a failure.
        newton_iterations: iterations of the last step. residual: ``||g(t, y)||`` at the current point.
        n_steps, nfev, njev, nlu: accepted steps, problem evaluations, Jacobian evaluations, factorizations
            (terms the problem carried to an accepted point are no evaluation).
        n_halvings: step halvings done after Newton failures.
    """

    def __init__(self, problem: IndexTwoDAE, t0: float, y0: np.ndarray, t_bound: float, h: float,
                 z0: np.ndarray | None = None, tableau: Tableau = LOBATTO_IIIA_2,
                 z_correction: bool = True, newton_tol: float = NEWTON_TOL,
                 newton_maxiter: int = NEWTON_MAXITER, max_halvings: int = 0):
        tableau.check()
        if h == 0 or not np.isfinite(h):
            raise ValueError(f"step h must be finite and non-zero, got {h}")
        if (t_bound - t0) * h < 0:
            raise ValueError(f"step h = {h} points away from t_bound = {t_bound} (t0 = {t0})")
        self.problem, self.tableau = problem, tableau
        self.t0, self.t_bound, self.h = float(t0), float(t_bound), float(h)
        self.z_correction, self.newton_tol, self.newton_maxiter = z_correction, newton_tol, newton_maxiter
        self.max_halvings = max_halvings
        self.n_halvings = self._grid = 0  # halvings done; grid points t0 + k h reached
        self._sub_h: float | None = None  # size of the halved steps towards the next grid point
        self._a1 = tableau.A[1:, 0][:, None]  # column: the weights of f(t_n, y_n, z_n) in stages 2..s
        self._At = tableau.A[1:, 1:]
        self._At_inv = np.linalg.inv(self._At)
        self._c = tableau.c[1:][:, None]  # column: the stage times of stages 2..s
        self._c_list = tableau.c[1:].tolist()
        self.n_steps = self.nfev = self.njev = self.nlu = 0
        self.newton_iterations = 0
        self.status, self.message = StepStatus.RUNNING, ""
        self.stage_z: np.ndarray | None = None
        self.t, self.y = self.t0, np.asarray(y0, dtype=float).copy()
        self._eye = np.eye(problem.n_z)
        # increments of y and of the last stage Z over the last steps of equal size, latest first
        self._dy_history = np.zeros((len(_EXTRAPOLATION), problem.n_v))
        self._dZ_history = np.zeros((len(_EXTRAPOLATION), problem.n_z))
        self._n_increments = 0
        self._last_h = 0.0
        self._step_start: tuple[float, np.ndarray, np.ndarray] | None = None
        self._carried_from: tuple = (None, None)  # the last stage's evaluation and correction (converged)
        self.z = np.zeros(problem.n_z) if z0 is None else np.asarray(z0, dtype=float).copy()
        self._linearize()
        if z0 is None:
            self.z = self._consistent_z(self.z)
            if not problem.linear_in_z:
                self._linearize()
        self.f, g = problem.evaluate(self.t, self.y, self.z)
        self.nfev += 1
        self.residual = math.sqrt(g.dot(g))
        if self.t == self.t_bound:
            self.status = StepStatus.FINISHED

    # -- public ------------------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one step; sets :attr:`status` (and :attr:`message` on failure)."""
        if self.status is not StepStatus.RUNNING:
            raise RuntimeError(f"solver is {self.status.value}; cannot step")
        t_grid = self.t0 + (self._grid + 1) * self.h
        if (self.t_bound - t_grid) * math.copysign(1.0, self.h) <= T_BOUND_SNAP * abs(self.h):
            t_grid = self.t_bound
        t_new = t_grid if self._sub_h is None else self._towards(t_grid, self._sub_h)
        success, message = self._step_impl(t_new)
        halvings = 0
        # the steps from the last grid point to the next halve down to that interval halved max_halvings times
        smallest = abs(t_grid - (self.t0 + self._grid * self.h)) / 2 ** self.max_halvings
        while not success and not self._singular and abs(t_new - self.t) / 2 >= smallest * (1 - SAME_STEP):
            halvings += 1
            self._sub_h = (t_new - self.t) / 2
            t_new = self.t + self._sub_h
            success, message = self._step_impl(t_new)
        self.n_halvings += halvings
        if not success:
            if halvings:
                message += f" (the step was halved {halvings} times, to {t_new - self.t:.3g})"
            self.status, self.message = StepStatus.FAILED, message
            return
        if self.t == t_grid:
            self._grid, self._sub_h = self._grid + 1, None
        if self.t == self.t_bound:
            self.status = StepStatus.FINISHED

    @property
    def newton_matrix(self) -> np.ndarray:
        """``g_y f_z`` at the current point: the next step's reduced Newton matrix."""
        return self._S

    @property
    def newton_inverse(self) -> np.ndarray:
        """``(g_y f_z)^-1`` at the current point (NaN where singular): the next step's reduced Newton
        matrix, inverted."""
        return self._S_inv

    @property
    def steady(self) -> bool:
        """On a grid point with a predictor of full grid steps only (its state fits a batched solver on the
        same grid whose last steps were full: :meth:`kinsmooth.dae.BatchLobattoIIIA.admit`)."""
        return (self._sub_h is None and self._n_increments == len(_EXTRAPOLATION)
                and self._last_h == self.t - (self.t0 + (self._grid - 1) * self.h))

    def state(self) -> SolverState:
        """Where the solver stands (:class:`SolverState`)."""
        return SolverState(self.t, self.y.copy(), self.z.copy(), self.f.copy(),
                           None if self.stage_z is None else self.stage_z.copy(), self.residual,
                           self.newton_iterations, self.n_steps, self._grid, self._dy_history.copy(),
                           self._dZ_history.copy(), self._n_increments, self._last_h,
                           (self.nfev, self.njev, self.nlu))

    def restore(self, state: SolverState) -> None:
        """Continue from a state taken on the same step grid (``t0`` and ``h`` as this solver's), e.g.
        :meth:`kinsmooth.dae.BatchLobattoIIIA.row_state`: the point, the predictor's history, the step
        count and the work counters; the Newton matrix is formed anew there."""
        self.t, self.y, self.z, self.f = state.t, state.y.copy(), state.z.copy(), state.f.copy()
        self.stage_z = None if state.stage_z is None else state.stage_z.copy()
        self.residual, self.newton_iterations = state.residual, state.newton_iterations
        self.n_steps, self._grid = state.n_steps, state.grid_steps
        self._sub_h, self._step_start, self.status = None, None, StepStatus.RUNNING
        self._dy_history, self._dZ_history = state.dy_history.copy(), state.dZ_history.copy()
        self._n_increments, self._last_h = state.n_increments, state.last_h
        self._linearize()
        self.nfev, self.njev, self.nlu = state.counts

    def _towards(self, t_grid: float, h: float) -> float:
        """``t + h``, or ``t_grid`` when that lands on it or beyond it."""
        t_new = self.t + h
        if (t_grid - t_new) * math.copysign(1.0, h) <= SAME_STEP * abs(h):
            return t_grid
        return t_new

    def dense_output(self) -> StepInterpolant:
        """Interpolant of ``y`` over the last accepted step.

        Raises:
            RuntimeError: no step has been taken yet.
        """
        if self._step_start is None:
            raise RuntimeError("no step taken yet; nothing to interpolate")
        t_old, y_old, f_old = self._step_start
        return StepInterpolant(self.problem, t_old, y_old, f_old, self.t, self.y, self.f)

    # -- internals ---------------------------------------------------------------------------------
    def _linearize(self, evaluated: bool = True) -> None:
        """Evaluate and factor the frozen Newton matrix at the current point (``evaluated``: the Jacobians
        are evaluated there, not carried to it by the problem)."""
        f_z, g_y = self.problem.jacobians(self.t, self.y, self.z)
        self.njev += evaluated
        m = len(g_y)
        self._S = g_y.dot(f_z)
        S_inv, info = _gesv(self._S, self._eye)[2:]
        self._singular = info != 0 or not math.isfinite(_max_abs(S_inv))
        self._S_inv = np.full((m, m), np.nan) if self._singular else S_inv
        self.nlu += 1
        self._f_z, self._g_y = f_z, g_y

    def _consistent_z(self, z: np.ndarray) -> np.ndarray:
        """Solve the hidden constraint ``g_y f(t, y, z) + g_t = 0`` for ``z`` at the current point: one
        linear solve when ``f`` is linear in ``z``, else Newton iterations from ``z``."""
        problem, gt = self.problem, self.problem.g_t(self.t, self.y)
        if problem.linear_in_z:
            offset = problem.offset(self.t, self.y)
            if offset is not None:
                gt = gt + self._g_y.dot(offset)
            return -self._S_inv.dot(gt)
        for _ in range(self.newton_maxiter):
            f, _ = problem.evaluate(self.t, self.y, z)
            f_z, g_y = problem.jacobians(self.t, self.y, z)
            dz = np.linalg.solve(g_y.dot(f_z), g_y.dot(f) + gt)
            z = z - dz
            if abs(dz).max() <= self.newton_tol:
                break
        return z

    def _step_impl(self, t_new: float) -> tuple[bool, str]:
        """Attempt one step to ``t_new``: predict the stages, solve them by frozen Newton, accept.
        Returns ``(success, message)``; the state is changed only on success."""
        if self._singular:
            return False, f"g_y f_z is singular at t = {self.t:.6g}"
        h = t_new - self.t
        dY, Z = self._predict(h)
        message = self._solve_stages(t_new, h, dY, Z)
        if message:
            return False, message
        self._accept(t_new, h, dY, Z)
        return True, ""

    def _predict(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Stage predictors ``(dY, Z)`` for a step of size ``h``: y's increments and the last stage Z of
        the previous steps of this size extrapolated by a polynomial through up to five of them, or an
        Euler step with Z = z at the start."""
        c, k = self._c, self._n_increments
        if k == 0:
            return c * (h * self.f), np.tile(self.z, (len(c), 1))
        w, ratio = _EXTRAPOLATION[k], h / self._last_h
        dY = c * (ratio * w.dot(self._dy_history[:k]))
        Z = self.stage_z + c * (ratio * w.dot(self._dZ_history[:k]))
        return dY, Z

    def _solve_stages(self, t_new: float, h: float, dY: np.ndarray, Z: np.ndarray) -> str:
        """Frozen-Newton iterations on the stage equations, updating ``dY`` and ``Z`` in place; sets
        ``newton_iterations``. Returns ``""`` on convergence, else why the step failed."""
        problem, y = self.problem, self.y
        ts = [self.t + ci * h for ci in self._c_list]
        F, G = np.empty_like(dY), np.empty_like(Z)
        hf1 = (h * self._a1) * self.f
        S_inv_T, g_y_T, f_z_T, At = self._S_inv.T, self._g_y.T, self._f_z.T, self._At
        previous = np.inf
        for iteration in range(1, self.newton_maxiter + 1):
            for i, ti in enumerate(ts):
                F[i], G[i] = problem.evaluate(ti, problem.integrate(y, dY[i]), Z[i])
            self.nfev += len(ts)
            # Stage residuals r_i = dY_i - h sum_j a_ij f_j; the frozen system (Eq. 11) reduces to
            # h (A~ (x) g_y f_z) dZ = g_y r - g, then dY += X f_z^T - r with X = (g_y r - g) (g_y f_z)^-T.
            r = dY - hf1 - h * At.dot(F)
            X = (r.dot(g_y_T) - G).dot(S_inv_T)
            dZ = self._At_inv.dot(X) / h
            ddY = X.dot(f_z_T) - r
            dY += ddY
            Z += dZ
            size = _max_abs(ddY) if self.z_correction else max(_max_abs(ddY), abs(h) * _max_abs(dZ))
            if not math.isfinite(size) or size > NEWTON_DIVERGENCE * previous:
                return (f"Newton diverged in the step to t = {t_new:.6g} "
                        f"(correction {size:.3g} after {iteration} iterations)")
            if size <= self.newton_tol:
                self.newton_iterations = iteration
                self._carried_from = problem.evaluated(), ddY[-1:]  # the last stage's: at t_new
                return ""
            previous = size
        return (f"Newton did not converge in {self.newton_maxiter} iterations in the step to "
                f"t = {t_new:.6g} (last correction {size:.3g})")

    def _accept(self, t_new: float, h: float, dY: np.ndarray, Z: np.ndarray) -> None:
        """Move to ``t_new`` with the converged stages: new state (the problem's terms there carried from
        the last stage's evaluation where the problem can, :meth:`~kinsmooth.dae.DAEProblem.carry`), Newton
        matrix, consistent ``z`` and the predictor histories."""
        problem, y = self.problem, self.y
        dZ_s = Z[-1] - (self.z if self.stage_z is None else self.stage_z)
        self.stage_z = Z[-1].copy()
        self._step_start = self.t, y, self.f
        self.t, self.y = t_new, problem.integrate(y, dY[-1])
        token, correction = self._carried_from
        carried = problem.carry(t_new, self.y, correction, [(token, None, None)])
        self._linearize(evaluated=not carried)
        z_new = self._consistent_z(self.stage_z) if self.z_correction else self.stage_z
        self.f, g = problem.evaluate(t_new, self.y, z_new)
        self.nfev += not carried
        self._push_history(h, dY[-1], dZ_s)
        self.z = z_new
        self.residual = math.sqrt(g.dot(g))
        self.n_steps += 1

    def _push_history(self, h: float, dy: np.ndarray, dZ: np.ndarray) -> None:
        """Record the step's increments for the next predictors (reset when the step size changed)."""
        if abs(h - self._last_h) > SAME_STEP * abs(h):
            self._n_increments = 0
        self._dy_history[1:] = self._dy_history[:-1]
        self._dZ_history[1:] = self._dZ_history[:-1]
        self._dy_history[0], self._dZ_history[0] = dy, dZ
        self._n_increments = min(self._n_increments + 1, len(_EXTRAPOLATION))
        self._last_h = h

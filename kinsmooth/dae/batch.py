"""Many lanes of one index-2 DAE through the same step grid: :class:`BatchLobattoIIIA`.

K initial points are stepped together as (K x n) arrays, so each NumPy operation of a step serves every
lane; a lane is evaluated only while its Newton iteration runs, and a lane whose iteration fails, or that
the caller drops, leaves the batch while the others go on. Lane by lane the arithmetic is that of
:class:`kinsmooth.dae.LobattoIIIA` (same predictor, same frozen Newton matrix, same stopping test), so a
lane's trace is the single-lane trace up to rounding (the products of rows are stacked matmuls, row by row
bitwise the single-lane solver's ``ndarray.dot``, where ``einsum`` rounds apart).
"""

from __future__ import annotations

import math
from abc import abstractmethod

import numpy as np

from .problem import DAEProblem, IndexTwoDAE
from .solver import (
    _EXTRAPOLATION,
    NEWTON_DIVERGENCE,
    NEWTON_MAXITER,
    NEWTON_TOL,
    SAME_STEP,
    T_BOUND_SNAP,
    SolverState,
    StepInterpolant,
)
from .tableau import LOBATTO_IIIA_2, Tableau


class BatchDAE(DAEProblem):
    """``y' = f_z(t, y) z + f_0(t, y)``, ``0 = g(t, y)`` evaluated for a stack of points (rows): every
    method of :class:`DAEProblem` row by row (``evaluate``: rows ``f`` (K, n_v) and ``g`` (K, n_z)).

    Attributes:
        lane: a single-lane :class:`IndexTwoDAE` of the same problem (for the interpolants).
    """

    lane: IndexTwoDAE

    @abstractmethod
    def jacobians(self, t: float, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f_z, g_y)`` per row: shapes (K, n_v, n_z) and (K, n_z, n_v)."""


class BatchLobattoIIIA:
    """Step K lanes of ``y' = f(t, y, z), 0 = g(t, y)`` (linear in ``z``) from ``t0`` to ``t_bound``.

    Args:
        problem: the batched DAE.
        t0, t_bound, h: as :class:`kinsmooth.dae.LobattoIIIA`.
        Y0: initial points, one row per lane (consistent ``z`` is solved from the hidden constraint).
        tableau, z_correction, newton_tol, newton_maxiter: as :class:`kinsmooth.dae.LobattoIIIA`.

    Attributes:
        lanes: original index of each row still in the batch.
        t, y, z, f, residual, stage_z, newton_iterations: per row, as the single-lane solver's.
        failed: ``(lane, message)`` of the lanes whose last step failed (they have left the batch);
            ``failed_states``: their states before that step (:meth:`row_state`), by lane.
        finished: the batch reached ``t_bound``. n_steps: steps taken.
        counts: per row, the work done for it as the single-lane solver counts it: problem evaluations,
            Jacobian evaluations, factorizations (columns ``nfev, njev, nlu``).
    """

    def __init__(self, problem: BatchDAE, t0: float, Y0: np.ndarray, t_bound: float, h: float,
                 tableau: Tableau = LOBATTO_IIIA_2, z_correction: bool = True,
                 newton_tol: float = NEWTON_TOL, newton_maxiter: int = NEWTON_MAXITER):
        tableau.check()
        if h == 0 or not np.isfinite(h) or (t_bound - t0) * h < 0:
            raise ValueError(f"step h = {h} must be finite, non-zero and point from {t0} to {t_bound}")
        self.problem = problem
        self.t0, self.t_bound, self.h = float(t0), float(t_bound), float(h)
        self.z_correction, self.newton_tol, self.newton_maxiter = z_correction, newton_tol, newton_maxiter
        self._a1 = tableau.A[1:, 0][:, None]
        self._At = tableau.A[1:, 1:]
        self._At_inv = np.linalg.inv(self._At)
        self._c = tableau.c[1:][:, None]
        self._c_list = tableau.c[1:].tolist()
        self._stages = len(self._c_list)  # the stages solved for (evaluated per Newton iteration)
        self.y = np.array(Y0, dtype=float)
        K = len(self.y)
        self.lanes = np.arange(K)
        self.t, self.n_steps = self.t0, 0
        self.counts = np.zeros((K, 3), dtype=int)
        self.halved = np.zeros(K, dtype=int)  # per row, the halved steps it took alone (see admit)
        self.failed: list[tuple[int, str]] = []
        self.failed_states: dict[int, SolverState] = {}
        self.stage_z: np.ndarray | None = None
        self.newton_iterations = np.zeros(K, dtype=int)
        self._dy_history = np.zeros((K, len(_EXTRAPOLATION), problem.n_v))
        self._dZ_history = np.zeros((K, len(_EXTRAPOLATION), problem.n_z))
        self._n_increments, self._last_h = 0, 0.0
        self._step_start: tuple[float, np.ndarray, np.ndarray] | None = None
        self._linearize()
        self.z = self._consistent_z()
        self.f, g = problem.evaluate(self.t, self.y, self.z)
        self.counts[:, 0] += 1
        self.residual = _row_norms(g)
        self.finished = self.t == self.t_bound

    @property
    def newton_matrix(self) -> np.ndarray:
        """``g_y f_z`` at the current point, per row: the next step's reduced Newton matrix."""
        return self._S

    @property
    def newton_inverse(self) -> np.ndarray:
        """``(g_y f_z)^-1`` at the current point, per row (NaN where singular): the next step's reduced
        Newton matrix, inverted."""
        return self._S_inv

    @property
    def running(self) -> bool:
        return not self.finished and len(self.lanes) > 0

    def drop(self, keep: np.ndarray) -> None:
        """Keep only the rows where ``keep`` is true (the other lanes leave the batch)."""
        for name in ("y", "z", "f", "residual", "newton_iterations", "stage_z", "_dy_history", "_dZ_history",
                     "_S", "_S_inv", "_f_z", "_g_y", "_singular", "lanes", "counts", "halved"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, value[keep])
        if self._step_start is not None:
            t_old, y_old, f_old = self._step_start
            self._step_start = t_old, y_old[keep], f_old[keep]

    def row_state(self, row: int) -> SolverState:
        """The state of row ``row``: a single-lane solver restored from it
        (:meth:`kinsmooth.dae.LobattoIIIA.restore`) makes the row's next steps (its work so far counted)."""
        work = self.counts[row]
        return SolverState(self.t, self.y[row].copy(), self.z[row].copy(), self.f[row].copy(),
                           None if self.stage_z is None else self.stage_z[row].copy(),
                           float(self.residual[row]), int(self.newton_iterations[row]),
                           self.n_steps + int(self.halved[row]), self.n_steps, self._dy_history[row].copy(),
                           self._dZ_history[row].copy(), self._n_increments, self._last_h,
                           tuple(int(c) for c in work))

    def fits(self, state: SolverState) -> bool:
        """Whether a single-lane state can join the batch now: at its point, with its predictor's state
        (a steady state, :attr:`kinsmooth.dae.LobattoIIIA.steady`, after the same steps)."""
        return (self.running and self.stage_z is not None and state.grid_steps == self.n_steps
                and state.t == self.t and state.n_increments == self._n_increments
                and state.last_h == self._last_h)

    def admit(self, lane: int, state: SolverState) -> None:
        """Take lane ``lane`` back from a state that :meth:`fits`; its Newton matrix is formed anew (that work
        not counted), the other rows' kept."""
        if not self.fits(state):
            raise ValueError(f"state at t = {state.t} (step {state.grid_steps}) does not fit the batch at "
                             f"t = {self.t} (step {self.n_steps})")
        k = int(np.searchsorted(self.lanes, lane))
        rows = {"y": state.y, "z": state.z, "f": state.f, "residual": state.residual,
                "newton_iterations": state.newton_iterations, "stage_z": state.stage_z,
                "_dy_history": state.dy_history, "_dZ_history": state.dZ_history, "lanes": lane,
                "counts": np.array(state.counts), "halved": state.n_steps - state.grid_steps}
        matrices = dict(zip(("_S", "_S_inv", "_singular", "_f_z", "_g_y"), self._linearized(state.y[None]),
                            strict=True))
        for name, value in {**rows, **matrices}.items():
            setattr(self, name, np.insert(getattr(self, name), k, value, axis=0))
        self._step_start = None  # the last step's interpolants are of the rows before

    def dense_output(self, row: int) -> StepInterpolant:
        """Interpolant of row ``row``'s last step (in the single-lane problem's coordinates)."""
        t_old, y_old, f_old = self._step_start
        return StepInterpolant(self.problem.lane, t_old, y_old[row], f_old[row], self.t, self.y[row],
                               self.f[row])

    # -- internals ---------------------------------------------------------------------------------
    def _linearize(self, evaluated: bool = True) -> None:
        """The rows' Newton matrices at the current point (``evaluated``: the Jacobians evaluated there, not
        carried to it by the problem)."""
        self._S, self._S_inv, self._singular, self._f_z, self._g_y = self._linearized(self.y)
        self.counts[:, 1] += evaluated
        self.counts[:, 2] += 1

    def _linearized(self, Y: np.ndarray) -> tuple[np.ndarray, ...]:
        """``g_y f_z`` at the rows ``Y`` (at the current ``t``), its inverse (NaN where singular), which rows
        are singular, and ``f_z``, ``g_y``."""
        f_z, g_y = self.problem.jacobians(self.t, Y)
        # in one memory layout, whatever the problem's (rows taken out or put back are copies in C order):
        # NumPy's products over it round the same then, so that a row's steps do not depend on the others'
        f_z = np.ascontiguousarray(f_z)
        S = g_y @ f_z
        # inv sets its own floating-point error handling: a singular matrix raises, a NaN one comes back NaN
        try:
            S_inv = np.linalg.inv(S)
        except np.linalg.LinAlgError:
            S_inv, bad = self._invert_each(S)
        else:
            finite = np.isfinite(S_inv)
            if finite.all():  # the common case: no row to mark
                return S, S_inv, np.zeros(len(S), dtype=bool), f_z, g_y
            bad = ~finite.all(axis=(1, 2))
        S_inv[bad] = np.nan
        return S, S_inv, bad, f_z, g_y

    @staticmethod
    def _invert_each(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out, bad = np.full_like(S, np.nan), np.zeros(len(S), dtype=bool)
        for k, s in enumerate(S):
            try:
                out[k] = np.linalg.inv(s)
            except np.linalg.LinAlgError:
                bad[k] = True
        return out, bad | ~np.isfinite(out).all(axis=(1, 2))

    def _consistent_z(self) -> np.ndarray:
        gt = self.problem.g_t(self.t, self.y)
        offset = self.problem.offset(self.t, self.y)
        if offset is not None:
            gt = gt + (self._g_y @ offset[:, :, None])[:, :, 0]
        return -(self._S_inv @ gt[:, :, None])[:, :, 0]

    def step(self) -> None:
        """Advance every lane one step; lanes whose Newton iteration fails leave the batch (``failed``)."""
        self.failed, self.failed_states = [], {}
        t_new = self.t0 + (self.n_steps + 1) * self.h
        if (self.t_bound - t_new) * math.copysign(1.0, self.h) <= T_BOUND_SNAP * abs(self.h):
            t_new = self.t_bound
        dY, Z, ok, iterations, evaluations, correction = self._newton(t_new)
        if not ok.all():  # their states before the step (its work not counted: they make it again alone)
            self.failed_states = {int(self.lanes[k]): self.row_state(k) for k in np.flatnonzero(~ok)}
            self.drop(ok)
            dY, Z, iterations = dY[ok], Z[ok], iterations[ok]
            evaluations, correction = _kept(evaluations, ok), correction[ok]
        if not len(self.lanes):
            return
        self.counts[:, 0] += self._stages * iterations  # the evaluations of the iterations it took part in
        self._accept(t_new, dY, Z, iterations, evaluations, correction)

    def _predict(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        c, k = self._c, self._n_increments
        if k == 0:
            return c * (h * self.f)[:, None, :], np.repeat(self.z[:, None, :], len(c), axis=1)
        w, ratio = _EXTRAPOLATION[k], h / self._last_h
        dY = c * (ratio * (w @ self._dy_history[:, :k]))[:, None, :]
        dZ = ratio * (w @ self._dZ_history[:, :k])
        Z = self.stage_z[:, None, :] + c * dZ[:, None, :]
        return dY, Z

    def _newton(self, t_new: float) -> tuple:
        """Stage increments and stage ``Z`` of every row, which rows converged, their iterations, and where
        their last stage was last evaluated: ``(token, rows, None)`` per iteration (``rows``: those it
        evaluated, ``None``: all; :meth:`~kinsmooth.dae.DAEProblem.carry`) and each row's last correction
        of it."""
        problem, y, h = self.problem, self.y, t_new - self.t
        ts = [self.t + ci * h for ci in self._c_list]
        dY, Z = self._predict(h)
        K = len(y)
        hf1 = (h * self._a1) * self.f[:, None, :]
        ok = ~self._singular
        rows = None if ok.all() else ok.nonzero()[0]  # the rows iterating (None: every row)
        previous = None  # their last corrections (None: the first iteration)
        iterations = np.zeros(K, dtype=int)
        g_y_T, f_z_T, S_inv_T = (a.transpose(0, 2, 1) for a in (self._g_y, self._f_z, self._S_inv))
        evaluations, correction = [], np.empty((K, problem.n_v))
        for iteration in range(1, self.newton_maxiter + 1):
            if rows is not None and not len(rows):
                break
            sel = slice(None) if rows is None else rows  # views while every row iterates
            dY_s, Z_s, y_s = dY[sel], Z[sel], y[sel]
            F, G = np.empty_like(dY_s), np.empty_like(Z_s)
            for i, ti in enumerate(ts):
                F[:, i], G[:, i] = problem.evaluate(ti, problem.integrate(y_s, dY_s[:, i]), Z_s[:, i])
            evaluations.append((problem.evaluated(), rows, None))
            r = dY_s - hf1[sel] - h * (self._At @ F)
            X = (r @ g_y_T[sel] - G) @ S_inv_T[sel]
            dZ = (self._At_inv @ X) / h
            ddY = X @ f_z_T[sel] - r
            dY_s += ddY
            Z_s += dZ
            if rows is not None:  # copies of the rows: back into the stacks
                dY[rows], Z[rows] = dY_s, Z_s
            correction[sel] = ddY[:, -1]
            size = np.abs(ddY).max(axis=(1, 2))
            if not self.z_correction:
                size = np.maximum(size, abs(h) * np.abs(dZ).max(axis=(1, 2)))
            iterations[sel] = iteration
            done = size <= self.newton_tol  # (a row within it has not diverged: it was above it before)
            if done.all():  # the common case: every row iterating converged
                rows = _NO_ROWS
                break
            diverged = ~np.isfinite(size)
            if previous is not None:
                diverged |= size > NEWTON_DIVERGENCE * previous
            at = np.arange(K) if rows is None else rows
            ok[at[diverged]] = False
            going = ~(diverged | done)
            if going.all():
                previous = size
            else:
                rows, previous = at[going], size[going]
        if rows is None or len(rows):  # not converged within the iterations allowed
            ok[slice(None) if rows is None else rows] = False
        if not ok.all():
            self.failed.extend((int(self.lanes[k]), self._failure(t_new, k)) for k in np.flatnonzero(~ok))
        return dY, Z, ok, iterations, evaluations, correction

    def _failure(self, t_new: float, k: int) -> str:
        if self._singular[k]:
            return f"g_y f_z is singular at t = {self.t:.6g}"
        return f"Newton failed in the step to t = {t_new:.6g}"

    def _accept(self, t_new: float, dY: np.ndarray, Z: np.ndarray, iterations: np.ndarray,
                evaluations: list[tuple], correction: np.ndarray) -> None:
        """Move every row to ``t_new`` as the single-lane solver's ``_accept`` does (the problem's terms there
        carried from each row's last evaluation where the problem can)."""
        problem, y, h = self.problem, self.y, t_new - self.t
        self.newton_iterations = iterations
        dZ_s = Z[:, -1] - (self.z if self.stage_z is None else self.stage_z)
        self.stage_z = Z[:, -1].copy()
        self._step_start = self.t, y, self.f
        self.t, self.y = t_new, problem.integrate(y, dY[:, -1])
        carried = problem.carry(t_new, self.y, correction, evaluations)
        self._linearize(evaluated=not carried)
        z_new = self._consistent_z() if self.z_correction else self.stage_z
        self.f, g = problem.evaluate(t_new, self.y, z_new)
        if not carried:
            self.counts[:, 0] += 1
        if abs(h - self._last_h) > SAME_STEP * abs(h):
            self._n_increments = 0
        # the latest increments first, the oldest dropped
        self._dy_history = np.concatenate([dY[:, -1:], self._dy_history[:, :-1]], axis=1)
        self._dZ_history = np.concatenate([dZ_s[:, None], self._dZ_history[:, :-1]], axis=1)
        self._n_increments = min(self._n_increments + 1, len(_EXTRAPOLATION))
        self._last_h = h
        self.z = z_new
        self.residual = _row_norms(g)
        self.n_steps += 1
        self.finished = self.t == self.t_bound


_NO_ROWS = np.empty(0, dtype=int)


def _row_norms(A: np.ndarray) -> np.ndarray:
    """The Euclidean norm of each row of ``A`` (K, n)."""
    return np.sqrt((A[:, None, :] @ A[:, :, None])[:, 0, 0])


def _kept(evaluations: list[tuple], keep: np.ndarray) -> list[tuple]:
    """``evaluations`` of :meth:`BatchLobattoIIIA._newton` for the rows ``keep`` (a mask) only, renumbered."""
    renumbered = np.cumsum(keep) - 1
    out = []
    for token, rows, at in evaluations:
        rows = np.arange(len(keep)) if rows is None else rows
        at = np.arange(len(rows)) if at is None else at
        kept = keep[rows]
        out.append((token, renumbered[rows[kept]], at[kept]))
    return out

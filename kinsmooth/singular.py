"""Smallest singular values of Jacobians, one or a stack (the singularity monitor and its bound).

NumPy and LAPACK only: a run record (:class:`kinsmooth.records.TrackResult`) keeps the lower triangles of
its Gram matrices ``G G^T`` (:func:`lower_triangles`) and computes its monitor from them on demand
(:func:`sigma_min_lower`); the tracker tests the singular tolerance against :func:`sigma_min_bound_rows`.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.linalg.lapack import dsyev as _dsyev


def sigma_min(G: np.ndarray) -> float:
    """Smallest singular value of an m x k Jacobian (0 when k < m), from the eigenvalues of ``G G^T``."""
    m, k = G.shape
    if k < m:
        return 0.0
    A = G.dot(G.T)  # ndarray.dot: about half the per-call cost of @ on small arrays
    if m == 1:
        lam = float(A[0, 0])
    elif m == 2:
        (a, b), (_, c) = A.tolist()
        lam = 0.5 * (a + c) - math.hypot(0.5 * (a - c), b)
    else:  # LAPACK's dsyev directly: a third of numpy's eigvalsh's per-call cost on one small matrix
        w, _, info = _dsyev(A, compute_v=0)
        lam = float(w[0]) if info == 0 else math.nan  # info != 0: no convergence (a NaN entry)
    return math.sqrt(max(lam, 0.0))  # NaN stays NaN


def sigma_min_rows(G: np.ndarray) -> np.ndarray:
    """:func:`sigma_min` of each Jacobian of a stack (K, m, k), batched (K,)."""
    K, m, k = G.shape
    if K == 1:
        return np.array([sigma_min(G[0])])
    if m == 1 or k < m:
        return np.array([sigma_min(g) for g in G], dtype=float)
    return sigma_min_grams(G @ np.swapaxes(G, 1, 2))


def sigma_min_grams(A: np.ndarray) -> np.ndarray:
    """The smallest singular value of each Jacobian ``G`` of a stack from its Gram matrix ``G G^T``
    (K, m, m; only the lower triangle is read): the root of its smallest eigenvalue (closed form for m <= 2),
    NaN where that does not converge (a NaN entry)."""
    m = A.shape[1]
    if m == 1:
        lam = A[:, 0, 0]
    elif m == 2:  # the closed form, row by row
        a, b, c = A[:, 0, 0], A[:, 1, 0], A[:, 1, 1]
        lam = 0.5 * (a + c) - np.hypot(0.5 * (a - c), b)
    else:
        try:
            lam = np.linalg.eigvalsh(A)[:, 0]
        except np.linalg.LinAlgError:  # a matrix with a NaN entry: NaN for it, as sigma_min gives
            lam = np.array([_lowest_eigenvalue(a) for a in A])
    return np.sqrt(np.maximum(lam, 0.0))


def _lowest_eigenvalue(A: np.ndarray) -> float:
    try:
        return float(np.linalg.eigvalsh(A)[0])
    except np.linalg.LinAlgError:
        return math.nan


def lower_triangles(A: np.ndarray) -> np.ndarray:
    """The lower triangles (row by row, the diagonal included) of a stack of m x m matrices, e.g. the Gram
    matrices ``G G^T`` of Jacobians: (K, m (m + 1) / 2), fewer entries than ``G`` to keep per step."""
    K, m, _ = A.shape
    return A.reshape(K, m * m)[:, _lower_entries(m)]


def sigma_min_lower(L: np.ndarray) -> np.ndarray:
    """:func:`sigma_min_grams` of the Gram matrices whose lower triangles are the rows of ``L``
    (:func:`lower_triangles`)."""
    K, n = L.shape
    m = round((math.sqrt(8 * n + 1) - 1) / 2)
    A = np.zeros((K, m * m))
    A[:, _lower_entries(m)] = L
    return sigma_min_grams(A.reshape(K, m, m))


@functools.cache
def _lower_entries(m: int) -> np.ndarray:
    """The flat indices of a row-major m x m matrix's lower triangle, the diagonal included."""
    return np.flatnonzero(np.tri(m, dtype=bool))


def sigma_min_bound_rows(S_inv: np.ndarray) -> np.ndarray:
    """A lower bound of the smallest singular value of each Jacobian ``G`` of a stack, from the inverses
    of ``G G^T`` (K, m, m): one over the root of the largest absolute row sum (the largest eigenvalue of
    ``(G G^T)^-1`` is at most that norm), at least the value divided by ``m ** 0.25``; NaN where an inverse
    has a NaN entry (a singular ``G G^T``; an inverse is never 0, so nothing divides by 0)."""
    return 1.0 / np.sqrt(np.abs(S_inv).sum(axis=2).max(axis=1))

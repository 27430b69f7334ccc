"""Non-negative least squares by the Lawson–Hanson active-set method.

Solves ``min ||A w - b||_2^2  subject to  w >= 0`` (paper §3, eq. 3), the algorithm of
Lawson & Hanson, *Solving Least Squares Problems* (1974), ch. 23 — the one behind
:func:`scipy.optimize.nnls`. Written out here so the fit is inspectable (which constraints
are active, how many iterations) and tested against scipy as an independent oracle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from stimuli.errors import ShapeError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class NnlsSolution:
    """Result of :func:`nnls`.

    Attributes
    ----------
    w
        ``(n,)`` the solution, all entries ``>= 0``.
    residual
        ``||A w - b||_2``.
    active
        ``(n,)`` bool: ``True`` where the constraint ``w_k >= 0`` is active (``w_k = 0``).
    iterations
        Number of outer iterations (variables moved into the passive set).
    """

    w: FloatArray
    residual: float
    active: npt.NDArray[np.bool_]
    iterations: int


def nnls(
    a: npt.ArrayLike, b: npt.ArrayLike, *, tol: float | None = None, max_iter: int | None = None
) -> NnlsSolution:
    """Solve ``min ||A w - b||^2`` s.t. ``w >= 0`` by Lawson–Hanson's active-set method.

    Parameters
    ----------
    a
        ``(m, n)`` design matrix.
    b
        ``(m,)`` right-hand side.
    tol
        Tolerance on the dual (gradient) for optimality; default ``10 * eps * ||A||_1 * max(m, n)``.
    max_iter
        Outer iteration cap; default ``3 * n``.

    Returns
    -------
    NnlsSolution

    Examples
    --------
    >>> sol = nnls([[1.0, 0.0], [0.0, 1.0]], [1.0, -1.0])
    >>> sol.w.tolist(), sol.active.tolist()
    ([1.0, 0.0], [False, True])
    """
    A = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if A.ndim != 2 or y.ndim != 1 or A.shape[0] != y.shape[0]:
        raise ShapeError(f"nnls needs A (m, n) and b (m,), got A {A.shape} and b {y.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(y))):
        raise ShapeError("nnls needs finite A and b")
    m, n = A.shape
    if tol is None:
        tol = 10.0 * np.finfo(np.float64).eps * float(np.abs(A).sum(axis=0).max(initial=0.0))
        tol *= max(m, n)
    if max_iter is None:
        max_iter = 3 * max(n, 1)

    w = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    grad = A.T @ (y - A @ w)
    iterations = 0
    while (~passive).any() and (grad[~passive] > tol).any():
        if iterations >= max_iter:
            break
        iterations += 1
        # move the most promising active variable into the passive set
        candidates = np.where(~passive, grad, -np.inf)
        passive[int(np.argmax(candidates))] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(A[:, passive], y, rcond=None)[0]
            if np.all(z[passive] > 0.0):
                w = z
                break
            # step back towards w until a passive variable hits zero, then drop it
            blocking = passive & (z <= 0.0)
            alpha = float(np.min(w[blocking] / (w[blocking] - z[blocking])))
            w = w + alpha * (z - w)
            passive &= w > tol
            w[~passive] = 0.0
        grad = A.T @ (y - A @ w)
    residual = float(np.linalg.norm(A @ w - y))
    return NnlsSolution(w=w, residual=residual, active=~passive, iterations=iterations)

"""Multiplicity adjustment (Holm 1979 step-down)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from analysis.errors import AnalysisError

__all__ = ["holm"]


def holm(pvalues: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Holm step-down adjusted p-values (family-wise error control, any dependence).

    Parameters
    ----------
    pvalues : array_like, shape (m,)
        Unadjusted p-values in [0, 1]; NaN entries are passed through and not counted.

    Returns
    -------
    ndarray, shape (m,)
        ``min(1, max_{j<=i} (m - j + 1) p_(j))`` in the original order.

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03]).round(3).tolist()
    [0.03, 0.06, 0.06]
    """
    p = np.asarray(pvalues, dtype=np.float64)
    if p.ndim != 1:
        raise AnalysisError(f"pvalues must be one-dimensional, got shape {p.shape}")
    ok = ~np.isnan(p)
    if ((p[ok] < 0) | (p[ok] > 1)).any():
        raise AnalysisError(
            f"p-values must lie in [0, 1], got {sorted(p[ok][(p[ok] < 0) | (p[ok] > 1)].tolist())}"
        )
    out = np.full_like(p, np.nan)
    q = p[ok]
    m = q.size
    if m == 0:
        return out
    order = np.argsort(q, kind="stable")
    scaled = (m - np.arange(m)) * q[order]
    adj = np.minimum(1.0, np.maximum.accumulate(scaled))
    res = np.empty(m)
    res[order] = adj
    out[ok] = res
    return out

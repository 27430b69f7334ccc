"""Lawson–Hanson NNLS against scipy's nnls and lsq_linear (independent oracles)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import lsq_linear
from scipy.optimize import nnls as scipy_nnls

from stimuli.errors import ShapeError
from stimuli.nnls import nnls


@pytest.mark.parametrize("seed", range(40))
def test_matches_scipy_nnls_and_lsq_linear(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 14))
    m = int(rng.integers(n, 60))
    a = rng.normal(size=(m, n)) * rng.uniform(0.01, 100.0, size=n)
    b = rng.normal(size=m)
    ours = nnls(a, b)
    w_ref, res_ref = scipy_nnls(a, b)
    assert_allclose(ours.w, w_ref, rtol=1e-8, atol=1e-10)
    assert_allclose(ours.residual, res_ref, rtol=1e-10, atol=1e-12)
    bounded = lsq_linear(a, b, bounds=(0.0, np.inf), method="bvls", tol=1e-14)
    assert_allclose(ours.w, bounded.x, rtol=1e-6, atol=1e-8)
    assert np.all(ours.w >= 0.0)
    assert np.array_equal(ours.active, ours.w == 0.0)


def test_kkt_conditions_hold() -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(size=(30, 8))
    b = rng.normal(size=30)
    sol = nnls(a, b)
    grad = a.T @ (b - a @ sol.w)
    # free variables: zero gradient; clamped variables: non-positive gradient
    assert_allclose(grad[~sol.active], 0.0, atol=1e-10)
    assert np.all(grad[sol.active] <= 1e-10)
    assert sol.active.any(), "this seed is chosen to have at least one active constraint"


def test_unconstrained_optimum_is_returned_when_positive() -> None:
    a = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    w_true = np.array([0.5, 1.5])
    sol = nnls(a, a @ w_true)
    assert_allclose(sol.w, w_true, rtol=1e-12, atol=1e-12)
    assert sol.residual == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("a", "b", "match"),
    [
        (np.ones((3, 2)), np.ones(4), r"A \(m, n\) and b \(m,\)"),
        (np.ones(3), np.ones(3), r"A \(m, n\)"),
        (np.array([[np.nan, 1.0]]), np.ones(1), "finite"),
    ],
)
def test_bad_shapes_are_refused(a: np.ndarray, b: np.ndarray, match: str) -> None:
    with pytest.raises(ShapeError, match=match):
        nnls(a, b)

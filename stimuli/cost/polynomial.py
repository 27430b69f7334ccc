"""The squared geodesic angle from the squared quaternion chord as a polynomial (no sqrt, asin
or acos, so the cost kernels vectorise): coefficients, their fit and the plain-Python forms
that :mod:`stimuli.cost.kernels` compiles with numba."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

"""prange iterations (tiles of 4 rows, or rows for float64) handed to a thread at a time."""

# theta^2 = (2 asin(sqrt(m) / 2))^2 = m G(m) for the squared chord m = min(|q_i - q_j|^2,
# |q_i + q_j|^2) in [0, 2]; G of degree 16 (Chebyshev least squares, highest degree first):
# relative error < 2e-14 on [0, 2], so the float64 kernel keeps full relative accuracy for tiny
# angles without sqrt or asin (and vectorises).
CHORD2_COEFFS: tuple[float, ...] = (
    3.4324325170377813e-10,
    -4.205058507957181e-09,
    2.472847812582854e-08,
    -8.81004957902086e-08,
    2.1557049947886375e-07,
    -3.6582322794564964e-07,
    4.93388944898379e-07,
    -3.3362523992847516e-07,
    8.1739450928418e-07,
    2.267256177632544e-06,
    1.195407962468865e-05,
    6.010842289405987e-05,
    0.00031746341764019855,
    0.001785713915055548,
    0.011111111136573221,
    0.083333333332524,
    1.0000000000000078,
)


CHORD2_F32_COEFFS: tuple[float, ...] = (
    5.617674283330828e-06,
    -2.524469968929047e-05,
    7.979473395540798e-05,
    -3.127165030342304e-05,
    0.00038816001402027146,
    0.0017549457380182604,
    0.011118012580772468,
    0.0833326825850956,
    1.000000014900988,
)
"""The float32 kernel's G, degree 8 (``fit_chord2(8)``): relative error < 2e-8 on [0, 2] in
exact arithmetic, about 1e-7 evaluated in float32. Relative accuracy matters: a motion that
barely moves has tiny costs, and a fit for absolute error (as of ``arccos(x)^2``) would be
off by more than 1e-6 of such a matrix's maximum."""


def fit_chord2(degree: int = 16) -> tuple[float, ...]:
    """Coefficients (highest first) of G with (2 asin(sqrt(m)/2))^2 ~ m G(m) on [0, 2]."""
    m = np.linspace(0.0, 2.0, 400001)[1:]
    g = 4.0 * np.arcsin(np.sqrt(m) / 2.0) ** 2 / m
    c = np.polynomial.chebyshev.chebfit(m - 1.0, g, degree)
    p = np.polynomial.Polynomial(np.polynomial.chebyshev.cheb2poly(c))
    return tuple(float(a) for a in p(np.polynomial.Polynomial([-1.0, 1.0])).coef[::-1])


def chord2_poly(m: npt.ArrayLike) -> FloatArray:
    """The float64 kernel's squared geodesic angle from the squared chord ``m`` in [0, 2]."""
    mm = np.clip(np.asarray(m, dtype=np.float64), 0.0, 2.0)
    acc = np.full_like(mm, CHORD2_COEFFS[0])
    for c in CHORD2_COEFFS[1:]:
        acc = acc * mm + c
    out: FloatArray = mm * acc
    return out


# -- per-frame features ------------------------------------------------------------------------


def _acos2_poly_py(m: Any, c: Any) -> Any:
    # the squared geodesic angle m G(m) from the squared chord m, G of degree 8 (c[0..8],
    # highest first): float32, relative accuracy about 1e-7 (CHORD2_F32_COEFFS)
    p = c[0]
    p = p * m + c[1]
    p = p * m + c[2]
    p = p * m + c[3]
    p = p * m + c[4]
    p = p * m + c[5]
    p = p * m + c[6]
    p = p * m + c[7]
    p = p * m + c[8]
    return m * p


def _chord2_poly_py(m: Any, c: Any) -> Any:
    # m G(m) with G's 17 coefficients c[0..16] (highest first)
    p = c[0]
    p = p * m + c[1]
    p = p * m + c[2]
    p = p * m + c[3]
    p = p * m + c[4]
    p = p * m + c[5]
    p = p * m + c[6]
    p = p * m + c[7]
    p = p * m + c[8]
    p = p * m + c[9]
    p = p * m + c[10]
    p = p * m + c[11]
    p = p * m + c[12]
    p = p * m + c[13]
    p = p * m + c[14]
    p = p * m + c[15]
    p = p * m + c[16]
    return m * p

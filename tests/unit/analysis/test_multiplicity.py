"""analysis.multiplicity.holm against statsmodels."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from analysis.errors import AnalysisError
from analysis.multiplicity import holm


def test_holm_matches_statsmodels() -> None:
    from statsmodels.stats.multitest import multipletests

    p = np.random.default_rng(1).uniform(0, 0.2, 12)
    ref = multipletests(p, method="holm")[1]
    assert_allclose(holm(p), ref, rtol=1e-12, atol=0)


def test_holm_nan_passthrough() -> None:
    out = holm([0.01, np.nan, 0.04])
    assert np.isnan(out[1])
    assert_allclose(out[[0, 2]], [0.02, 0.04], rtol=1e-12, atol=0)


def test_holm_errors() -> None:
    with pytest.raises(AnalysisError, match=r"p-values must lie in \[0, 1\], got \[1.5\]"):
        holm([0.1, 1.5])
    with pytest.raises(AnalysisError, match="one-dimensional"):
        holm([[0.1]])

"""Data without variance give undefined (NaN) statistics, never a crash or a fake F."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import analysis


def test_constant_ratings_give_nan_f_not_an_exception(tmp_path: Path) -> None:
    df = analysis.simulate_responses(26, seed=1)
    df["rating"] = 2
    df["rating_raw"] = 2
    result = analysis.analyze(df)
    table = result.mixed["realistic"].table
    effects = table[~table["source"].str.startswith("Residual")]
    assert np.all(effects["ss"] == 0.0)
    assert effects["F"].isna().all()
    assert effects["p"].isna().all()
    assert effects["ng2"].isna().all()
    files = analysis.render_report(result, tmp_path / "r.html", json_path=tmp_path / "r.json")
    assert files.html_path.exists()


def test_effect_without_error_variance_is_infinite() -> None:
    import pandas as pd

    data = pd.DataFrame({"g": ["a", "a", "b", "b"], "y": [1.0, 1.0, 2.0, 2.0]})
    table = analysis.anova(data, dv="y", between=["g"])
    row = table[table["source"] == "g"].iloc[0]
    assert row["ss"] == pytest.approx(1.0, rel=1e-12)  # 4 values, each 0.5 from the mean
    assert np.isinf(row["F"])
    assert row["p"] == 0.0

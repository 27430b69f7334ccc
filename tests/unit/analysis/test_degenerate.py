"""Data without variance give undefined (NaN) statistics, never a crash or a fake F."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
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


def test_constant_ratings_read_no_variance_not_nan(tmp_path: Path) -> None:
    """The text and the HTML report say "no variance" where F, t and p are undefined."""
    df = analysis.simulate_responses(26, seed=1)
    df["rating"] = 2
    df["rating_raw"] = 2
    result = analysis.analyze(df)
    text = analysis.main_tables_text(result)
    assert "no variance" in text
    assert "nan" not in text.lower()
    files = analysis.render_report(result, tmp_path / "r.html")
    html = files.html_path.read_text(encoding="utf-8")
    assert "F(1, 48) = no variance" in html
    assert "<td>no variance</td>" in html
    for bad in (">nan<", ">NaN<", "= nan", "p = nan"):
        assert bad not in html, bad


def _without_order_effect(seed: int) -> pd.DataFrame:
    """Simulated responses whose optimized-first participants give, item by item and cost
    function by cost function, exactly the ratings of the original-first ones: the order
    effect and the interaction are exactly zero."""
    df = analysis.simulate_responses(26, seed=seed)
    ratings = df[df["item_kind"] == "rating"]
    first = sorted(ratings.loc[ratings["order"] == "original_first", "participant_id"].unique())
    second = sorted(ratings.loc[ratings["order"] == "optimized_first", "participant_id"].unique())
    key = ["item_id", "cost_function"]
    for p1, p2 in zip(first, second, strict=True):
        source = ratings[ratings["participant_id"] == p1].set_index(key)["rating"]
        rows = df.index[(df["participant_id"] == p2) & (df["item_kind"] == "rating")]
        for row in rows:
            value = source.loc[(df.at[row, "item_id"], df.at[row, "cost_function"])]
            df.at[row, "rating"] = value
            df.at[row, "rating_raw"] = value
    return df


def test_exactly_zero_effects_print_as_zero() -> None:
    result = analysis.analyze(_without_order_effect(4))
    table = result.mixed["realistic"].table.set_index("source")
    assert table.loc["order", "ss"] == 0.0
    assert table.loc["order:cost_function", "ss"] == 0.0
    assert table.loc["order", "F"] == 0.0
    assert table.loc["order", "p"] == 1.0
    assert table.loc["cost_function", "ss"] > 0.0
    text = result.mixed["realistic"].summary()
    order_line = next(line for line in text.splitlines() if line.strip().startswith("order "))
    assert order_line.split()[1:3] == ["0", "1"]  # ss 0, df1 1
    assert not re.search(r"e-(1[3-9]|[2-9]\d)", text), text  # no 4.93e-32-like noise

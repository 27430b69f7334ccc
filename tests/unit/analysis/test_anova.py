"""analysis.anova against certified values, published tables, statsmodels and t-test identities."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from analysis.anova import anova, helmert_contrasts, two_pass_mean
from analysis.errors import AnalysisError, DesignError
from analysis.simulate import simulate_responses


def _decimals(text: str) -> int:
    return len(text.split(".")[1]) if "." in text else 0


def _printed_tolerance(text: str) -> float:
    """Half a unit in the last printed digit, plus float slack: a true value of exactly half
    a unit (ToothGrowth's supp SS 205.35, printed 205.4) sits on the boundary."""
    return 0.5 * 10.0 ** (-_decimals(text)) * (1 + 1e-9)


# --- NIST StRD one-way ANOVA (certified values) ---------------------------------------------


@pytest.mark.parametrize("dataset", ["SiRstv", "AtmWtAg"])
def test_nist_certified_values(reference_dir: Path, dataset: str) -> None:
    data = pd.read_csv(reference_dir / f"nist_{dataset}_data.csv")
    cert = pd.read_csv(reference_dir / "nist_certified.csv").set_index(["dataset", "source"])
    between, within = cert.loc[(dataset, "Between")], cert.loc[(dataset, "Within")]
    table = anova(data, "y", between="group").set_index("source")
    effect, resid = table.loc["group"], table.loc["Residual"]
    # two-pass centring + QR projections: the certified values are met to 1e-9 relative
    assert_allclose(effect["ss"], between["SS"], rtol=1e-9, atol=0)
    assert_allclose(effect["ms"], between["MS"], rtol=1e-9, atol=0)
    assert_allclose(effect["F"], between["F"], rtol=1e-9, atol=0)
    assert_allclose(resid["ss"], within["SS"], rtol=1e-9, atol=0)
    assert_allclose(resid["ms"], within["MS"], rtol=1e-9, atol=0)
    assert effect["df1"] == between["df"]
    assert resid["df1"] == within["df"]
    r2 = effect["ss"] / (effect["ss"] + resid["ss"])
    assert_allclose(r2, between["R2"], rtol=1e-9, atol=0)
    assert_allclose(np.sqrt(resid["ms"]), within["resid_sd"], rtol=1e-9, atol=0)


def test_naive_one_pass_fails_atmwtag(reference_dir: Path) -> None:
    """AtmWtAg really needs care: the textbook one-pass SS in float64 is off by about 1%."""
    data = pd.read_csv(reference_dir / "nist_AtmWtAg_data.csv")
    y = data["y"].to_numpy(dtype=np.float64)
    naive_sst = float(np.sum(y * y) - y.sum() ** 2 / y.size)
    certified = 3.638341875e-09 + 1.04951729166667e-08
    assert abs(naive_sst - certified) / certified > 1e-3


# --- ToothGrowth (R's printed table) --------------------------------------------------------


def test_toothgrowth_two_way_matches_r(reference_dir: Path) -> None:
    data = pd.read_csv(reference_dir / "toothgrowth_data.csv")
    data["dose"] = data["dose"].map(lambda d: f"d{d}")
    exp = pd.read_csv(reference_dir / "toothgrowth_expected.csv", dtype=str)
    exp = exp[exp["case"] == "toothgrowth"]
    assert len(exp) == 18
    table = anova(data, "len", between=["supp", "dose"], ss_type=3).set_index("source")
    table = table.rename(index={"Residual": "Residuals"})
    column = {"df": "df1", "SS": "ss", "MS": "ms", "F": "F", "p": "p"}
    for _, row in exp.iterrows():
        ours = float(table.loc[row["term"], column[row["quantity"]]])
        text = row["published"]
        if text.startswith("<"):
            assert ours < float(text[1:])
        else:
            assert_allclose(ours, float(text), rtol=0, atol=_printed_tolerance(text))


def test_toothgrowth_balanced_type2_equals_type3(reference_dir: Path) -> None:
    data = pd.read_csv(reference_dir / "toothgrowth_data.csv").astype({"dose": str})
    t2 = anova(data, "len", between=["supp", "dose"], ss_type=2)
    t3 = anova(data, "len", between=["supp", "dose"], ss_type=3)
    assert_allclose(t2["ss"].to_numpy(), t3["ss"].to_numpy(), rtol=1e-12, atol=0)


# --- pingouin mixed_anova docstring example --------------------------------------------------


def test_pingouin_mixed_anova_example(reference_dir: Path) -> None:
    data = pd.read_csv(reference_dir / "pingouin_mixed_anova_data.csv")
    exp = pd.read_csv(reference_dir / "pingouin_mixed_anova_expected.csv", dtype=str)
    table = anova(data, "Scores", between="Group", within="Time", subject="Subject")
    table = table.set_index("source").rename(index={"Group:Time": "Interaction"})
    column = {
        "SS": "ss",
        "DF1": "df1",
        "DF2": "df2",
        "MS": "ms",
        "F": "F",
        "p": "p",
        "np2": "np2",
        "ng2": "ng2",
        "eps": "eps",
    }
    assert len(exp) == 25
    for _, row in exp.iterrows():
        ours = float(table.loc[row["term"], column[row["quantity"]]])
        text = row["published"]
        assert_allclose(ours, float(text), rtol=0, atol=_printed_tolerance(text))


# --- statsmodels agreement on unbalanced between designs -------------------------------------


def _unbalanced(seed: int, factors: int = 2) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    levels = {"a": ["a1", "a2", "a3"], "b": ["b1", "b2"], "c": ["c1", "c2"]}
    names = list(levels)[:factors]
    rows = []
    for idx in np.ndindex(*(len(levels[n]) for n in names)):
        n_cell = int(rng.integers(2, 9))
        for _ in range(n_cell):
            rows.append({n: levels[n][i] for n, i in zip(names, idx, strict=True)})
    df = pd.DataFrame(rows)
    effect = sum(df[n].map(lambda v: rng.normal(0, 1) if v.endswith("1") else 0.0) for n in names)
    df["y"] = 10.0 + effect + rng.normal(0, 1.0, len(df))
    return df


@pytest.mark.parametrize("ss_type", [2, 3])
@pytest.mark.parametrize(("seed", "factors"), [(1, 2), (2, 2), (3, 3)])
def test_unbalanced_between_matches_statsmodels(ss_type: int, seed: int, factors: int) -> None:
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    df = _unbalanced(seed, factors)
    names = ["a", "b", "c"][:factors]
    assert df.groupby(names).size().nunique() > 1  # really unbalanced
    formula = "y ~ " + " * ".join(f"C({n}, Sum)" for n in names)
    ref = anova_lm(smf.ols(formula, data=df).fit(), typ=ss_type)
    ref.index = [
        "Residual" if i == "Residual" else i.replace(", Sum)", "").replace("C(", "")
        for i in ref.index
    ]
    ours = anova(df, "y", between=names, ss_type=ss_type).set_index("source")
    for source in ours.index:
        assert_allclose(ours.loc[source, "ss"], ref.loc[source, "sum_sq"], rtol=1e-9, atol=1e-12)
        assert ours.loc[source, "df1"] == ref.loc[source, "df"]
        if source != "Residual":
            assert_allclose(ours.loc[source, "F"], ref.loc[source, "F"], rtol=1e-9, atol=0)
            assert_allclose(ours.loc[source, "p"], ref.loc[source, "PR(>F)"], rtol=1e-7, atol=1e-15)


def test_type3_differs_from_statsmodels_treatment_coding_on_unbalanced() -> None:
    """The documented pitfall: anova_lm(typ=3) with treatment coding is not Type III."""
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    df = _unbalanced(1)
    wrong = anova_lm(smf.ols("y ~ C(a) * C(b)", data=df).fit(), typ=3)
    ours = anova(df, "y", between=["a", "b"], ss_type=3).set_index("source")
    assert abs(ours.loc["a", "ss"] - wrong.loc["C(a)", "sum_sq"]) > 1e-3 * ours.loc["a", "ss"]


def test_between_table_columns_and_partition() -> None:
    df = _unbalanced(4)
    table = anova(df, "y", between=["a", "b"], ss_type=3)
    assert list(table.columns) == ["source", "ss", "df1", "df2", "ms", "F", "p", "np2"]
    assert list(table["source"]) == ["a", "b", "a:b", "Residual"]
    assert table["df1"].sum() == len(df) - 1


# --- mixed design: t-test identities ---------------------------------------------------------


def _wide(df: pd.DataFrame) -> pd.DataFrame:
    item = df[(df.item_kind == "rating") & (df.item_id == "realistic")]
    wide = item.pivot(index="participant_id", columns="cost_function", values="rating")
    wide["order"] = item.groupby("participant_id")["order"].first()
    return wide


def _item_long(df: pd.DataFrame) -> pd.DataFrame:
    out = df[(df.item_kind == "rating") & (df.item_id == "realistic")].copy()
    out["rating"] = out["rating"].astype(float)
    return out


@pytest.mark.parametrize("n", [26, 25])
@pytest.mark.parametrize("continuous", [True, False])
def test_mixed_2x2_t_identities(n: int, continuous: bool) -> None:
    df = simulate_responses(
        n, effect=0.4, order_effect=0.3, interaction=0.2, seed=n, continuous=continuous
    )
    long = _item_long(df)
    wide = _wide(df)
    d = wide["optimized"] - wide["original"]
    mean = (wide["optimized"] + wide["original"]) / 2
    g1, g2 = (wide["order"] == "original_first"), (wide["order"] == "optimized_first")
    n1, n2 = int(g1.sum()), int(g2.sum())
    sp2 = ((n1 - 1) * d[g1].var() + (n2 - 1) * d[g2].var()) / (n1 + n2 - 2)

    for ss_type in (2, 3):
        t = anova(
            long,
            "rating",
            between="order",
            within="cost_function",
            subject="participant_id",
            ss_type=ss_type,
        ).set_index("source")
        t_inter = stats.ttest_ind(d[g1], d[g2], equal_var=True).statistic
        assert_allclose(t.loc["order:cost_function", "F"], t_inter**2, rtol=1e-10, atol=0)
        t_order = stats.ttest_ind(mean[g1], mean[g2], equal_var=True).statistic
        assert_allclose(t.loc["order", "F"], t_order**2, rtol=1e-10, atol=0)
        if ss_type == 3:  # unweighted mean of the two order groups' mean differences
            est = (d[g1].mean() + d[g2].mean()) / 2
            se2 = sp2 / 4 * (1 / n1 + 1 / n2)
        else:  # weighted (grand) mean difference, pooled within-order variance
            est = d.mean()
            se2 = sp2 / (n1 + n2)
        assert_allclose(t.loc["cost_function", "F"], est**2 / se2, rtol=1e-10, atol=0)
        assert t.loc["cost_function", "df2"] == n1 + n2 - 2
        assert t.loc["cost_function", "eps"] == 1.0


def test_mixed_partition_of_total_ss_balanced() -> None:
    df = simulate_responses(26, effect=0.4, seed=11, continuous=True)
    long = _item_long(df)
    t = anova(long, "rating", between="order", within="cost_function", subject="participant_id")
    total = float(np.sum((long["rating"] - long["rating"].mean()) ** 2))
    assert_allclose(t["ss"].sum(), total, rtol=1e-12, atol=0)
    assert t["df1"].sum() == len(long) - 1
    assert list(t.columns) == [
        "source",
        "ss",
        "df1",
        "df2",
        "ms",
        "F",
        "p",
        "np2",
        "ng2",
        "eps",
        "p_gg",
    ]


def test_within_only_equals_paired_t() -> None:
    df = simulate_responses(20, effect=0.5, seed=5, continuous=True)
    long = _item_long(df)
    wide = _wide(df)
    t = anova(long, "rating", within="cost_function", subject="participant_id").set_index("source")
    paired = stats.ttest_rel(wide["optimized"], wide["original"])
    assert_allclose(t.loc["cost_function", "F"], paired.statistic**2, rtol=1e-10, atol=0)
    assert_allclose(t.loc["cost_function", "p"], paired.pvalue, rtol=1e-8, atol=0)


def test_helmert_contrasts_orthonormal() -> None:
    c = helmert_contrasts(4)
    assert_allclose(c.T @ c, np.eye(3), rtol=0, atol=1e-14)
    assert_allclose(c.sum(axis=0), np.zeros(3), rtol=0, atol=1e-14)


def test_two_pass_mean_offset() -> None:
    x = 1e12 + np.array([0.1, 0.2, 0.3, 0.4])
    assert_allclose(two_pass_mean(x) - 1e12, 0.25, rtol=0, atol=1e-3)


# --- errors ------------------------------------------------------------------------------------


def _simple() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "y": [1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 6.0, 9.0],
            "a": ["x", "x", "y", "y", "x", "x", "y", "y"],
            "b": ["u", "v", "u", "v", "u", "v", "u", "v"],
            "s": ["1", "1", "2", "2", "3", "3", "4", "4"],
        }
    )


def test_error_bad_ss_type() -> None:
    with pytest.raises(AnalysisError, match="ss_type must be 2 or 3, got 1"):
        anova(_simple(), "y", between="a", ss_type=1)


def test_error_unknown_column() -> None:
    with pytest.raises(AnalysisError, match=r"column\(s\) \['nope'\] not in the data"):
        anova(_simple(), "y", between="nope")


def test_error_single_level_factor() -> None:
    df = _simple().assign(a="x")
    with pytest.raises(DesignError, match="factor 'a' has 1 level"):
        anova(df, "y", between="a")


def test_error_empty_cell() -> None:
    df = _simple()
    df = df[~((df.a == "y") & (df.b == "v"))]
    with pytest.raises(DesignError, match=r"empty cell.*a='y', b='v'"):
        anova(df, "y", between=["a", "b"])


def test_error_subject_missing_within_level() -> None:
    df = _simple().iloc[1:]
    with pytest.raises(DesignError, match=r"1 subject\(s\) do not have exactly one 'y' value"):
        anova(df, "y", within="b", subject="s")


def test_error_between_varies_within_subject() -> None:
    df = _simple().assign(s=["1", "1", "1", "1", "3", "3", "4", "4"])
    df.loc[:3, "b"] = ["u", "v", "w", "z"]
    with pytest.raises(DesignError):
        anova(df, "y", within="b", between="a", subject="s")
    df2 = _simple()
    df2.loc[1, "a"] = "y"
    with pytest.raises(DesignError, match="between factor 'a' varies within subject"):
        anova(df2, "y", within="b", between="a", subject="s")


def test_error_within_needs_subject() -> None:
    with pytest.raises(AnalysisError, match="needs subject="):
        anova(_simple(), "y", within="b")


def test_error_two_within_factors() -> None:
    with pytest.raises(AnalysisError, match="at most one within-subject factor"):
        anova(_simple(), "y", within=["a", "b"], subject="s")


def test_error_missing_dv() -> None:
    df = _simple()
    df.loc[2, "y"] = np.nan
    with pytest.raises(DesignError, match=r"'y' has missing or non-finite values in rows \[2\]"):
        anova(df, "y", between="a")


def test_error_non_numeric_dv() -> None:
    df = _simple().astype({"y": object})
    df.loc[0, "y"] = "high"
    with pytest.raises(DesignError, match="dependent variable 'y' must be numeric"):
        anova(df, "y", between="a")


def test_error_no_factor() -> None:
    with pytest.raises(AnalysisError, match="at least one factor"):
        anova(_simple(), "y")

"""analysis.schema: the SPEC §6 responses contract and its error messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.errors import AnalysisError, SchemaError
from analysis.schema import COLUMNS, load_responses, validate_responses
from analysis.simulate import simulate_responses


def test_valid_table_round_trips_through_csv(tmp_path: Path, responses: pd.DataFrame) -> None:
    path = tmp_path / "responses.csv"
    responses.to_csv(path, index=False)
    loaded = load_responses(path)
    assert list(loaded.columns) == list(COLUMNS)
    assert len(loaded) == len(responses)
    assert loaded["rating"].dtype == np.int64
    comp = loaded[loaded.item_kind == "comparison"]
    assert (comp["cost_function"] == "").all()
    assert comp["position"].isna().all()


def test_json_records(tmp_path: Path, responses: pd.DataFrame) -> None:
    path = tmp_path / "responses.json"
    responses.to_json(path, orient="records")
    assert len(load_responses(path)) == len(responses)


def test_empty_strings_count_as_empty(responses: pd.DataFrame) -> None:
    df = responses.copy()
    comp = df.item_kind == "comparison"
    df[["position", "stimulus_id", "cost_function"]] = df[
        ["position", "stimulus_id", "cost_function"]
    ].astype(object)
    df.loc[comp, ["position", "stimulus_id", "cost_function"]] = ""
    assert len(validate_responses(df)) == len(df)


def test_schema_error_is_value_error() -> None:
    assert issubclass(SchemaError, AnalysisError)
    assert issubclass(AnalysisError, ValueError)


def test_missing_column(responses: pd.DataFrame) -> None:
    with pytest.raises(SchemaError, match=r"missing column\(s\) \['rating'\]"):
        validate_responses(responses.drop(columns="rating"))


def test_unknown_extra_column(responses: pd.DataFrame) -> None:
    with pytest.raises(SchemaError, match=r"unknown column\(s\) \['email'\]"):
        validate_responses(responses.assign(email="x@example.org"))


def test_rating_out_of_range(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[3, "rating"] = 5
    with pytest.raises(SchemaError, match=r"column 'rating' has values outside 0..4: \[5\]"):
        validate_responses(df)


def test_rating_not_integer(responses: pd.DataFrame) -> None:
    df = responses.astype({"rating": float})
    df.loc[0, "rating"] = 2.5
    with pytest.raises(SchemaError, match="column 'rating' has non-integer values"):
        validate_responses(df)


def test_rating_missing(responses: pd.DataFrame) -> None:
    df = responses.astype({"rating": float})
    df.loc[7, "rating"] = np.nan
    with pytest.raises(SchemaError, match=r"column 'rating' has missing values in rows \[7\]"):
        validate_responses(df)


def test_one_order_group_empty(responses: pd.DataFrame) -> None:
    df = responses[responses.group == 1]
    with pytest.raises(SchemaError, match=r"order group\(s\) \['optimized_first'\] have no"):
        validate_responses(df)


def test_participant_with_one_rating(responses: pd.DataFrame) -> None:
    drop = (
        (responses.participant_id == "p004")
        & (responses.item_id == "realistic")
        & (responses.cost_function == "optimized")
    )
    df = responses[~drop]
    with pytest.raises(SchemaError, match=r"participant 'p004' item 'realistic' rated only"):
        validate_responses(df)
    assert len(validate_responses(df, require_complete=False)) == len(df)


def test_bad_order_value(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "order"] = "random"
    with pytest.raises(SchemaError, match=r"column 'order' has values \['random'\]"):
        validate_responses(df)


def test_group_order_disagree(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[df.participant_id == "p001", "group"] = 2
    with pytest.raises(SchemaError, match="columns 'group' and 'order' disagree"):
        validate_responses(df)


def test_bad_group_value(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "group"] = 3
    with pytest.raises(SchemaError, match=r"column 'group' has values \['3'\]"):
        validate_responses(df)


def test_cost_function_inconsistent_with_position(responses: pd.DataFrame) -> None:
    df = responses.copy()
    row = df.index[(df.item_kind == "rating") & (df.position == 1)][0]
    df.loc[row, "position"] = 2
    with pytest.raises(SchemaError, match="does not follow from order and position"):
        validate_responses(df)


def test_bad_cost_function(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "cost_function"] = "kovar"
    with pytest.raises(SchemaError, match=r"column 'cost_function' has values \['kovar'\]"):
        validate_responses(df)


def test_comparison_with_cost_function(responses: pd.DataFrame) -> None:
    df = responses.copy()
    row = df.index[df.item_kind == "comparison"][0]
    df.loc[row, "cost_function"] = "optimized"
    with pytest.raises(SchemaError, match="'cost_function' must be empty on comparison rows"):
        validate_responses(df)


def test_duplicate_answer(responses: pd.DataFrame) -> None:
    df = pd.concat([responses, responses.iloc[[0]]], ignore_index=True)
    with pytest.raises(SchemaError, match="duplicate answers"):
        validate_responses(df)


def test_bad_timestamp(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "answered_at"] = "yesterday"
    with pytest.raises(SchemaError, match=r"'answered_at'.*not ISO 8601.*\['yesterday'\]"):
        validate_responses(df)


def test_two_studies(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "study_id"] = "other"
    with pytest.raises(SchemaError, match="several study_id values"):
        validate_responses(df)


def test_bad_item_kind(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "item_kind"] = "free_text"
    with pytest.raises(SchemaError, match=r"column 'item_kind' has values \['free_text'\]"):
        validate_responses(df)


def test_negative_rt(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "rt_ms"] = -1
    with pytest.raises(SchemaError, match=r"'rt_ms' has negative values: \[-1\]"):
        validate_responses(df)


def test_participant_in_both_groups() -> None:
    df = simulate_responses(6, seed=2)
    df.loc[df.participant_id == "p002", "participant_id"] = "p001"
    with pytest.raises(SchemaError, match=r"participant\(s\) \['p001'\] appear in both order"):
        validate_responses(df)


def test_empty_table(responses: pd.DataFrame) -> None:
    with pytest.raises(SchemaError, match="no rows"):
        validate_responses(responses.iloc[:0])


def test_unreadable_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text("{not json", encoding="utf-8")
    with pytest.raises(SchemaError, match="cannot read responses file"):
        load_responses(path)


def test_not_a_dataframe() -> None:
    with pytest.raises(SchemaError, match="must be a pandas DataFrame, got list"):
        validate_responses([1, 2])  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("col", "value"),
    [
        ("rt_ms", "inf"),
        ("rating", "1e400"),
        ("group", "-inf"),
        ("rt_ms", "1e30"),
        ("rt_ms", 10**30),
    ],
)
def test_infinite_or_huge_integers_are_refused(
    responses: pd.DataFrame, col: str, value: object
) -> None:
    df = responses.astype({col: object})
    df.loc[0, col] = value
    with pytest.raises(AnalysisError, match=rf"column '{col}' has values out of range: \['"):
        validate_responses(df)


def test_largest_exact_integer_is_accepted(responses: pd.DataFrame) -> None:
    df = responses.copy()
    df.loc[0, "rt_ms"] = 2**53
    assert validate_responses(df).loc[0, "rt_ms"] == 2**53


@pytest.mark.parametrize(
    ("text", "got"),
    [
        ("5", r"got number \(5\)"),
        ("null", r"got null"),
        ("[1, 2]", r"got an array whose item 0 is number \(1\)"),
        ('[{"a": 1}, 3]', r"got an array whose item 1 is number \(3\)"),
        ('{"responses": "x"}', r'got string \("x"\)'),
    ],
)
def test_json_that_is_not_a_list_of_objects(tmp_path: Path, text: str, got: str) -> None:
    path = tmp_path / "r.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(AnalysisError, match=r"r\.json' must hold a JSON array of objects.*" + got):
        load_responses(path)


def test_comparisons_must_be_recoded_for_the_optimized_first_group(
    responses: pd.DataFrame,
) -> None:
    comp = (responses["item_kind"] == "comparison") & (responses["order"] == "optimized_first")
    asymmetric = comp & (responses["rating_raw"] != 2)  # 4 - 2 == 2 would hide the mistake
    assert asymmetric.any()
    forgot = responses.copy()
    forgot.loc[comp, "rating"] = forgot.loc[comp, "rating_raw"]  # the recoding left out
    with pytest.raises(SchemaError, match=r"rating does not follow from rating_raw"):
        validate_responses(forgot)
    # a per-sequence rating whose coded value differs from the raw answer is refused too
    rating_rows = responses.index[responses["item_kind"] == "rating"]
    altered = responses.copy()
    row = rating_rows[0]
    altered.loc[row, "rating"] = (int(altered.loc[row, "rating_raw"]) + 1) % 5
    with pytest.raises(SchemaError, match=r"1 row\(s\) whose rating does not follow"):
        validate_responses(altered)
    validate_responses(responses)  # the simulator codes them right

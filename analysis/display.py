"""Tables and numbers as people read them: fixed significant digits, blanks where a value does
not apply, and "no variance" where a statistic is undefined because the data do not vary (an
F of 0/0, a t with a standard deviation of 0) instead of ``nan``."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

NO_VARIANCE = "no variance"
"""What the text and HTML report print for a statistic undefined for lack of variance."""


def number(value: Any, spec: str = ".4g") -> str:
    """``value`` (a number) formatted with ``spec``; "no variance" for NaN, and no "-0"."""
    v = float(value)
    if math.isnan(v):
        return NO_VARIANCE
    text = format(v, spec)
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def display_table(
    df: pd.DataFrame,
    *,
    undefined: Iterable[str] = (),
    rows: pd.Series | None = None,
    spec: str = ".4g",
) -> pd.DataFrame:
    """``df`` with every float column as text: NaN in the ``undefined`` columns of ``rows``
    (default: every row) is "no variance", any other NaN is blank."""
    out = df.copy().astype(object)
    where = pd.Series(True, index=df.index) if rows is None else rows.reindex(df.index)
    flags = where.fillna(False).astype(bool).to_numpy()
    undefined = set(undefined)
    for col in df.columns:
        if not pd.api.types.is_float_dtype(df[col]):
            continue
        texts = []
        for k, value in enumerate(df[col].to_numpy(dtype=np.float64)):
            if not np.isnan(value):
                texts.append(number(value, spec))
            elif col in undefined and flags[k]:
                texts.append(NO_VARIANCE)
            else:
                texts.append("")
        out[col] = texts
    return out


def effect_rows(table: pd.DataFrame) -> pd.Series:
    """The rows of an ANOVA table that test an effect (not the residual rows)."""
    return ~table["source"].astype(str).str.startswith("Residual")

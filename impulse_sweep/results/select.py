"""The one selection language of results, used by every reader (table, contour, compare, ...).

Names resolve the same way everywhere (`resolve_column`): a column of cases.parquet, a metric,
or a config path ('damping.K', 'simulation.sampling_time').

- where ``COL=VALUE``: keep the cases equal to a value (`parse_where`, `select`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
import yaml

from .. import config as cfg
from ..errors import SelectionError
from .columns import (
    ATOL,
    RTOL,
    is_numeric,
    numeric_column,
    resolve_column,
    values_text,
)

__all__ = ["numeric_column", "parse_where", "resolve_column", "select"]

# --- where COL=VALUE -------------------------------------------------------------------------


def parse_where(text: str) -> tuple[str, Any]:
    """'payload.force=0' -> ('payload.force', 0); the value parsed as YAML."""
    column, sep, value = text.partition("=")
    if not sep or not column:
        raise SelectionError(f"where {text!r}: expected COL=VALUE (a column or config path)")
    try:
        return column, cfg.load_yaml(value)
    except yaml.YAMLError:
        raise SelectionError(f"where {text!r}: the value is not valid YAML") from None


def _matches(series: pd.Series, value: Any, text: str) -> np.ndarray:
    if pd.api.types.is_bool_dtype(series):
        if not isinstance(value, bool):
            raise SelectionError(f"where {text!r}: the column is true/false, got {value!r}")
        return (series == value).to_numpy()
    if is_numeric(series):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SelectionError(f"where {text!r}: the column is numeric, got {value!r}")
        return np.isclose(series.to_numpy(float), float(value), rtol=RTOL, atol=ATOL)
    if isinstance(value, list):
        target = np.asarray(value, dtype=float)
        return np.array(
            [np.shape(v) == target.shape and np.allclose(v, target, rtol=RTOL, atol=ATOL)
             for v in series]
        )  # fmt: skip
    return (series.astype(str) == str(value)).to_numpy()


def select(cases: pd.DataFrame, where: Sequence[str] = ()) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The cases matching every ``COL=VALUE`` (floats matched with np.isclose).

    Returns the rows and the pinned values by column. SelectionError when an expression is
    malformed, a column is unknown or no case matches.
    """
    pinned: dict[str, Any] = {}
    mask = np.ones(len(cases), dtype=bool)
    for text in where:
        name, value = parse_where(text)
        column = resolve_column(cases, name, "where")
        hit = _matches(cases[column], value, text)
        if not hit.any():
            raise SelectionError(
                f"where {text!r}: no case has {column} = {value!r}; "
                f"values present: {values_text(cases[column])}"
            )
        mask &= hit
        pinned[column] = value
    if not mask.any():
        shown = " ".join(repr(t) for t in where)
        raise SelectionError(f"where {shown}: no case matches all of these together")
    return cases[mask].reset_index(drop=True), pinned

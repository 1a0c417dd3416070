"""Results of a sweep, apart from figures: loading them, their columns, selecting from them.

- `load`: `load_results` (a results directory of `impulse-sweep run`, or a cases table) and
  `read_table`.
- `columns`: units and readable names of the columns, name and config-path resolution.
- `select`: the one selection language (where, constraints, by and stats) of every reader.
"""

from .columns import (
    ATOL,
    META_COLUMNS,
    RTOL,
    axis_label,
    describe,
    format_value,
    hashable,
    is_numeric,
    numeric_column,
    resolve_column,
    same_values,
    unit_of,
    values_text,
)
from .load import Results, load_results, read_table
from .select import (
    OPERATORS,
    STAT_FORMS,
    Constraint,
    aggregate,
    by_columns,
    group_by,
    parse_constraint,
    parse_stats,
    parse_where,
    select,
)

__all__ = [
    "ATOL",
    "META_COLUMNS",
    "OPERATORS",
    "RTOL",
    "STAT_FORMS",
    "Constraint",
    "Results",
    "aggregate",
    "axis_label",
    "by_columns",
    "describe",
    "format_value",
    "group_by",
    "hashable",
    "is_numeric",
    "load_results",
    "numeric_column",
    "parse_constraint",
    "parse_stats",
    "parse_where",
    "read_table",
    "resolve_column",
    "same_values",
    "select",
    "unit_of",
    "values_text",
]

"""Decisions over results: the best case under constraints (`best`, `best_by`) and the exact
Pareto front of several objectives (`pareto_mask`, `pareto_front`).

Both rank a *frame of candidates*: the cases of a sweep after a where slice, or (issue 12) a
frame already aggregated per design point. A frame needs the objective and constraint columns;
``status`` and ``case_id`` are used when present: only rows whose status is ok compete (all
rows when there is no status column), and ties go to the lowest case_id (to the first row
without one). Rows whose objective is not finite never compete.

Names resolve as everywhere else (`resolve_column`: a column, a metric or a config path) and
constraints are those of `select` (``COLUMN OP NUMBER``), so best, pareto, table and contour
speak one selection language.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
import pandas as pd

from ..cases import label_column
from ..core.layout import METRIC_NAMES
from ..errors import SelectionError
from .columns import META_COLUMNS, format_value, hashable, numeric_column, unit_of
from .load import Results
from .select import Constraint, by_columns, group_by, parse_constraint, select

__all__ = [
    "Choice",
    "Front",
    "Objective",
    "Sense",
    "best",
    "best_by",
    "best_cases",
    "choice_record",
    "choice_text",
    "competing",
    "constraints_of",
    "design_columns",
    "objectives_of",
    "pareto_cases",
    "pareto_front",
    "pareto_mask",
    "short_names",
]


class Sense(StrEnum):
    """Which way an objective is better."""

    minimize = "minimize"
    maximize = "maximize"


@dataclass(frozen=True)
class Objective:
    """A numeric column to minimize or maximize, e.g. ``Objective('peak_err_x')``."""

    column: str
    sense: Sense = Sense.minimize

    def __str__(self) -> str:
        return f"{self.sense} {self.column}"

    def key(self, frame: pd.DataFrame) -> np.ndarray:
        """The column as floats, negated when maximized: smaller is better (NaN stays NaN)."""
        values = frame[self.column].to_numpy(float)
        return values if self.sense == Sense.minimize else -values


def objectives_of(
    cases: pd.DataFrame, minimize: Sequence[str] = (), maximize: Sequence[str] = ()
) -> tuple[Objective, ...]:
    """The objectives named by `minimize` then `maximize`, each resolved to a numeric column.

    SelectionError naming the objective ("minimize 'x': ...") when a name is not a numeric
    column or config path of `cases`, or when a column is named twice.
    """
    objectives: list[Objective] = []
    for sense, names in ((Sense.minimize, minimize), (Sense.maximize, maximize)):
        for name in names:
            column = numeric_column(cases, name, sense.value)
            if any(o.column == column for o in objectives):
                raise SelectionError(f"{sense.value} {name!r}: column {column} is named twice")
            objectives.append(Objective(column, sense))
    return tuple(objectives)


def constraints_of(
    cases: pd.DataFrame, subject_to: Sequence[str | Constraint] = (), what: str = "subject_to"
) -> tuple[Constraint, ...]:
    """Constraints from their text (`parse_constraint`) with their columns resolved in `cases`;
    `what` names them in a SelectionError ("subject_to 'x <': ...")."""
    constraints = []
    for c in subject_to:
        if isinstance(c, Constraint):
            column = numeric_column(cases, c.column, f"{what} '{c}': column")
            constraints.append(Constraint(column, c.op, c.bound))
        else:
            constraints.append(parse_constraint(c, cases, what))
    return tuple(constraints)


def competing(frame: pd.DataFrame, objectives: Sequence[Objective]) -> pd.DataFrame:
    """The rows that compete: status ok (when there is a status column), objectives finite."""
    keep = np.ones(len(frame), dtype=bool)
    if "status" in frame.columns:
        keep &= (frame["status"].astype(str) == "ok").to_numpy()
    for objective in objectives:
        keep &= np.isfinite(objective.key(frame))
    return frame[keep]


def _order(frame: pd.DataFrame) -> np.ndarray:
    """The tie-break key: case_id, or the row position without one."""
    if "case_id" in frame.columns:
        return frame["case_id"].to_numpy()
    return np.arange(len(frame))


def _feasibility(
    frame: pd.DataFrame, constraints: Sequence[Constraint]
) -> tuple[np.ndarray, np.ndarray]:
    """Per row: whether every constraint holds, and the sum of the relative violations (inf
    where a constrained value is NaN: no amount is known)."""
    satisfied = np.ones(len(frame), dtype=bool)
    violation = np.zeros(len(frame))
    for constraint in constraints:
        satisfied &= constraint.satisfied(frame).to_numpy(bool)
        violation += constraint.violation(frame).to_numpy(float)
    return satisfied, np.where(np.isnan(violation), np.inf, violation)


# --- best ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Choice:
    """The best row of a frame (of a group, with `best_by`), or the least infeasible one.

    feasible : whether `row` meets every constraint; when False it is the least-infeasible
        candidate (the smallest sum of relative violations), not a solution.
    row : the chosen row, every column; None when no row of the group competes.
    violation : the sum of the row's relative constraint violations (0 when feasible).
    n_candidates, n_feasible : the rows that competed (ok, finite objective), those feasible.
    n_rows : the rows of the frame or group, competing or not (diverged cases count here).
    group : the ``by`` values of the group ({} without by).
    """

    feasible: bool
    row: pd.Series | None
    objective: Objective
    constraints: tuple[Constraint, ...]
    violation: float
    n_candidates: int
    n_feasible: int
    n_rows: int
    group: dict[str, Any] = field(default_factory=dict)

    @property
    def case_id(self) -> int | None:
        if self.row is None or "case_id" not in self.row.index:
            return None
        return int(self.row["case_id"])

    @property
    def value(self) -> float:
        """The objective's value of the chosen row (NaN without one)."""
        return math.nan if self.row is None else float(self.row[self.objective.column])

    def margins(self) -> dict[str, tuple[float, float]]:
        """Each constraint's text -> (the row's value, its margin in the column's unit: how far
        inside the bound, negative when violated)."""
        out = {}
        for c in self.constraints:
            value = math.nan if self.row is None else float(self.row[c.column])
            margin = c.bound - value if c.op in ("<=", "<") else value - c.bound
            out[str(c)] = (value, margin)
        return out


def best(
    frame: pd.DataFrame,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    group: dict[str, Any] | None = None,
) -> Choice:
    """The competing row with the best objective among those meeting every constraint.

    Ties go to the lowest case_id. When no competing row meets the constraints the choice is
    the least-infeasible row (the smallest sum of `Constraint.violation`, ties to the lowest
    case_id) with ``feasible=False``; when no row competes at all, ``row=None``.
    """
    constraints = tuple(constraints)
    candidates = competing(frame, [objective])
    satisfied, violation = _feasibility(candidates, constraints)
    order = _order(candidates)
    n_feasible = int(satisfied.sum())
    if len(candidates) == 0:
        row, lost = None, math.nan
    elif n_feasible:
        inside = np.flatnonzero(satisfied)
        key = objective.key(candidates)[inside]
        i = inside[np.lexsort((order[inside], key))[0]]
        row, lost = candidates.iloc[i], 0.0
    else:
        i = np.lexsort((order, violation))[0]
        row, lost = candidates.iloc[i], float(violation[i])
    return Choice(
        feasible=bool(n_feasible), row=row, objective=objective, constraints=constraints,
        violation=lost, n_candidates=len(candidates), n_feasible=n_feasible,
        n_rows=len(frame), group=dict(group or {}),
    )  # fmt: skip


def best_by(
    frame: pd.DataFrame,
    objective: Objective,
    constraints: Sequence[Constraint] = (),
    by: Sequence[str] = (),
) -> list[Choice]:
    """`best` in each group of the columns `by` names (groups sorted by their values; a swept
    vector compared as a tuple); one choice for the whole frame when `by` is empty."""
    if not by:
        return [best(frame, objective, constraints)]
    keys = by_columns(frame, by)
    choices = []
    for values, rows in group_by(frame, keys):
        group = dict(zip(keys, values, strict=True))
        choices.append(best(frame.loc[rows.index], objective, constraints, group))
    return choices


def best_cases(
    results: Results,
    *,
    minimize: str | None = None,
    maximize: str | None = None,
    subject_to: Sequence[str] = (),
    where: Sequence[str] = (),
    by: Sequence[str] = (),
) -> list[Choice]:
    """`impulse-sweep best`: the where slice of the results, then `best_by`.

    Exactly one of `minimize` and `maximize` names the objective. (An aggregation per design
    point goes between the slice and the ranking.)
    """
    if (minimize is None) == (maximize is None):
        raise SelectionError("minimize: give exactly one objective, to minimize or to maximize")
    frame, _ = select(results.cases, where)
    (objective,) = objectives_of(
        frame, [minimize] if minimize else [], [maximize] if maximize else []
    )
    return best_by(frame, objective, constraints_of(frame, subject_to), by)


# --- Pareto front ----------------------------------------------------------------------------


def _front_of_two(keys: np.ndarray) -> np.ndarray:
    """Non-dominated rows of (n, 2) keys (both minimized), by one sort on the first column.

    In groups of equal f1, in order of f1, row i is dominated exactly when an earlier group
    (smaller f1) reaches f2 <= f2_i, or its own group reaches f2 < f2_i: it stays when its f2 is
    its group's minimum and below the running minimum of all earlier groups. Equal vectors all
    stay.
    """
    n = len(keys)
    order = np.argsort(keys[:, 0])
    f1, f2 = keys[order, 0], keys[order, 1]
    starts = np.flatnonzero(np.r_[True, f1[1:] != f1[:-1]])  # the first row of each f1 group
    least = np.minimum.reduceat(f2, starts)  # each group's least f2
    before = np.r_[np.inf, np.minimum.accumulate(least)[:-1]]  # of all smaller f1
    group = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n]))
    keep = (f2 < before[group]) & (f2 == least[group])
    mask = np.zeros(n, dtype=bool)
    mask[order[keep]] = True
    return mask


def _front_of_many(keys: np.ndarray) -> np.ndarray:
    """Non-dominated rows of (n, m) keys, m >= 3: visited in order of their sum (a dominator
    has a smaller sum, so each visited survivor is on the front), each visit discarding the
    rows it dominates in one vectorized step; as many steps as the front has points."""
    order = np.argsort(keys.sum(axis=1), kind="stable")
    rest, index = keys[order], order
    i = 0
    while i < len(rest):
        point = rest[i]
        dominated = np.all(rest >= point, axis=1) & np.any(rest > point, axis=1)
        rest, index = rest[~dominated], index[~dominated]
        i = int(np.count_nonzero(~dominated[: i + 1]))  # the survivors up to and with point
    mask = np.zeros(len(keys), dtype=bool)
    mask[index] = True
    return mask


def pareto_mask(keys: np.ndarray) -> np.ndarray:
    """Which rows of `keys` (n, m), every column minimized, are not dominated.

    Row a dominates row b when a is no worse in every column and better in at least one;
    equal rows do not dominate each other, so they all stay. Two columns: one sort, O(n log n);
    more: a sort, then one vectorized pass per front point. Values must be finite
    (ValueError otherwise); one column gives the rows equal to its minimum.
    """
    keys = np.asarray(keys, dtype=float)
    if keys.ndim != 2 or keys.shape[1] < 1:
        raise ValueError(f"keys: expected an (n, m) array, got shape {keys.shape}")
    if not np.isfinite(keys).all():
        raise ValueError("keys: not finite; drop the rows that cannot compete first")
    if len(keys) == 0:
        return np.zeros(0, dtype=bool)
    if keys.shape[1] == 1:
        return keys[:, 0] == keys[:, 0].min()
    if keys.shape[1] == 2:
        return _front_of_two(keys)
    return _front_of_many(keys)


@dataclass(frozen=True)
class Front:
    """The non-dominated rows of a frame, with what competed.

    front : the rows of the front, every column, sorted by the objectives (best first in the
        first objective, then the next, ...) and then case_id.
    candidates : every competing row (ok, objectives finite), with a boolean column
        ``feasible`` (meets every constraint) and ``on_front``.
    n_rows : the rows of the frame, competing or not.
    """

    front: pd.DataFrame
    candidates: pd.DataFrame
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    n_rows: int

    @property
    def feasible(self) -> bool:
        """Whether any competing row meets the constraints (else the front is empty)."""
        return bool(len(self.front))


def pareto_front(
    frame: pd.DataFrame, objectives: Sequence[Objective], constraints: Sequence[Constraint] = ()
) -> Front:
    """The exact non-dominated set of the competing rows that meet every constraint."""
    objectives, constraints = tuple(objectives), tuple(constraints)
    if len(objectives) < 2:
        raise SelectionError(
            f"minimize: a front needs two or more objectives, got {len(objectives)}"
        )
    candidates = competing(frame, objectives)
    satisfied, _ = _feasibility(candidates, constraints)
    keys = np.column_stack([o.key(candidates) for o in objectives])
    on_front = np.zeros(len(candidates), dtype=bool)
    on_front[satisfied] = pareto_mask(keys[satisfied])
    order = _order(candidates)
    rows = np.flatnonzero(on_front)
    sort = np.lexsort((order[rows], *keys[rows].T[::-1]))
    front = candidates.iloc[rows[sort]].reset_index(drop=True)
    marked = candidates.assign(feasible=satisfied, on_front=on_front).reset_index(drop=True)
    return Front(front, marked, objectives, constraints, len(frame))


def pareto_cases(
    results: Results,
    *,
    minimize: Sequence[str] = (),
    maximize: Sequence[str] = (),
    subject_to: Sequence[str] = (),
    where: Sequence[str] = (),
) -> Front:
    """`impulse-sweep pareto`: the where slice of the results, then `pareto_front` over the
    objectives `minimize` then `maximize`."""
    frame, _ = select(results.cases, where)
    objectives = objectives_of(frame, minimize, maximize)
    return pareto_front(frame, objectives, constraints_of(frame, subject_to))


def pareto_fronts_by(
    results: Results,
    by: Sequence[str],
    *,
    minimize: Sequence[str] = (),
    maximize: Sequence[str] = (),
    subject_to: Sequence[str] = (),
    where: Sequence[str] = (),
) -> dict[tuple, Front]:
    """`impulse-sweep pareto --by COLS`: the front of each group of the `by` columns (e.g. one
    per controller law), keyed by the group's values in the order the groups sort."""
    frame, _ = select(results.cases, where)
    objectives = objectives_of(frame, minimize, maximize)
    constraints = constraints_of(frame, subject_to)
    keys = by_columns(frame, by)
    groups = frame.assign(**{c: hashable(frame[c]) for c in keys}).groupby(keys, sort=True)
    return {
        key if isinstance(key, tuple) else (key,): pareto_front(
            frame.loc[part.index], objectives, constraints
        )
        for key, part in groups
    }


# --- What to show of a case ------------------------------------------------------------------


def design_columns(results: Results, frame: pd.DataFrame | None = None) -> list[str]:
    """The columns that say which design a row is: the swept columns of the results or, for a
    table read on its own, the parameter columns that vary in `frame` (default: its cases)."""
    frame = results.cases if frame is None else frame
    if results.swept_columns:
        return [c for c in results.swept_columns if c in frame.columns]
    skip = {*META_COLUMNS, *METRIC_NAMES}
    return [
        c for c in frame.columns
        if c not in skip and hashable(frame[c]).nunique(dropna=False) > 1
    ]  # fmt: skip


def short_names(results: Results, columns: Sequence[str]) -> dict[str, str]:
    """Columns as a label names them: a swept path's last part ('simulation.sampling_time'
    -> 'sampling_time'), any other column as itself."""
    sweep = results.config.get("sweep") or {}
    paths = [*(sweep.get("grid") or {}), *(sweep.get("zip") or {})]
    by_column = {label_column(p): p.rsplit(".", 1)[-1] for p in paths}
    return {c: by_column.get(c, c) for c in columns}


def _plain(value: Any) -> Any:
    """A cell as JSON: NaN and inf as None, numpy scalars and arrays as Python values."""
    if isinstance(value, np.ndarray | list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _holds(constraint: Constraint, value: float) -> bool:
    return bool(constraint.satisfied(pd.DataFrame({constraint.column: [value]})).iloc[0])


def choice_record(choice: Choice, params: Sequence[str]) -> dict[str, Any]:
    """A choice as one JSON object: ``{"feasible", "case_id", "objective", "params",
    "metrics", ...}``.

    objective : the chosen row's value; ``minimize`` or ``maximize`` names its column.
    params : the columns `params` of the row; metrics : every metric of the row.
    constraints : each with its column, op, bound, value, margin and whether it holds.
    violation : the sum of the relative violations (0 when feasible); group : the by values.
    n_candidates, n_feasible : the ok rows that competed and those meeting the constraints.
    """
    row = choice.row
    record: dict[str, Any] = {
        "feasible": choice.feasible,
        "case_id": choice.case_id,
        "objective": _plain(choice.value),
        choice.objective.sense.value: choice.objective.column,
    }
    if choice.group:
        record["group"] = {k: _plain(v) for k, v in choice.group.items()}
    record["params"] = {} if row is None else {c: _plain(row[c]) for c in params}
    metrics = [m for m in METRIC_NAMES if row is not None and m in row.index]
    record["metrics"] = {m: _plain(row[m]) for m in metrics}
    record["constraints"] = [
        {"expression": text, "column": c.column, "op": c.op, "bound": c.bound,
         "value": _plain(value), "margin": _plain(margin),
         "satisfied": _holds(c, value)}
        for c, (text, (value, margin)) in zip(
            choice.constraints, choice.margins().items(), strict=True
        )
    ]  # fmt: skip
    record["violation"] = _plain(choice.violation)
    record["n_candidates"], record["n_feasible"] = choice.n_candidates, choice.n_feasible
    if row is None:
        record["note"] = "no ok case with a finite objective in this group"
    return record


def _with_unit(column: str, value: Any) -> str:
    unit = unit_of(column)
    return format_value(value) + (f" {unit}" if unit else "")


def choice_text(choice: Choice, params: Sequence[str]) -> str:
    """A choice as a few lines for people: the group, the case and its swept parameters, the
    objective, each constraint's value and margin, and how many cases were feasible.

    An infeasible choice starts with ``INFEASIBLE`` and is labelled the least infeasible.
    """
    lines = []
    if choice.group:
        lines.append(", ".join(f"{c} = {format_value(v)}" for c, v in choice.group.items()) + ":")
    not_ok = choice.n_rows - choice.n_candidates
    counted = f"{choice.n_candidates} ok case(s)" + (f", {not_ok} not ok" if not_ok else "")
    if choice.row is None:
        lines.append(f"INFEASIBLE: no ok case with a finite {choice.objective.column} ({counted})")
        return "\n".join(lines)
    row = choice.row
    shown = ", ".join(f"{c} = {format_value(row[c])}" for c in params)
    head = f"case {choice.case_id}" if choice.case_id is not None else f"row {row.name}"
    if not choice.feasible:
        met = " and ".join(str(c) for c in choice.constraints)
        lines.append(f"INFEASIBLE: no ok case meets {met} ({counted})")
        lines.append(
            f"least infeasible (summed relative violation {choice.violation:.4g}), {head}: {shown}"
        )
    else:
        lines.append(f"{head}: {shown}" if shown else head)
    column = choice.objective.column
    lines.append(f"  {choice.objective.sense} {column} = {_with_unit(column, choice.value)}")
    for c, (value, margin) in zip(choice.constraints, choice.margins().values(), strict=True):
        state = "ok" if _holds(c, value) else "VIOLATED"
        lines.append(
            f"  subject to {c}: {_with_unit(c.column, value)}, margin {format_value(margin)} "
            f"({state})"
        )
    if choice.constraints:
        lines.append(f"  feasible: {choice.n_feasible} of {counted}")
    else:
        lines.append(f"  among {counted}")
    return "\n".join(lines)

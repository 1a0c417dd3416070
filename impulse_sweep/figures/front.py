"""The Pareto front of two objectives (`impulse-sweep pareto --plot`).

`plot_front` draws a `results.Front` over its first two objectives: every competing case
faint (those violating a constraint as crosses), the front joined in order of the first
objective and highlighted, its points labelled by their swept parameters. `front_figure` is
the figure of the command with its file, `front_table` the front as the command prints it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Annotation

from ..results import (
    Front,
    Results,
    axis_label,
    design_columns,
    format_value,
    hashable,
    short_names,
)
from .common import check_figure_path, new_figure


@dataclass
class FrontPlot:
    """What `plot_front` drew."""

    figure: Figure
    ax: Axes
    cases: PathCollection  # every competing case that meets the constraints, faint
    infeasible: PathCollection | None  # competing cases that violate a constraint
    front: Line2D  # the front's points, joined when there are two objectives
    labels: list[Annotation]  # one per labelled front point
    labelled: list[int]  # the positions in front.front of the labelled points


def point_labels(frame: pd.DataFrame, names: dict[str, str]) -> list[str]:
    """One label per row: ``K=1.9, sampling_time=0.005`` over the columns of `names`."""
    return [
        ", ".join(f"{short}={format_value(row[c])}" for c, short in names.items())
        for _, row in frame.iterrows()
    ]


def _label(ax: Axes, text: str, point: tuple[float, float], mid: tuple[float, float]):
    """A label beside a point, towards the middle `mid` of the data, so that it stays inside."""
    right, top = point[0] > mid[0], point[1] > mid[1]
    return ax.annotate(
        text, point, xytext=(-6 if right else 6, -4 if top else 4), textcoords="offset points",
        ha="right" if right else "left", va="top" if top else "bottom", fontsize=7,
        color="C3", zorder=4,
    )  # fmt: skip


def _spread(n: int, limit: int) -> list[int]:
    """At most `limit` positions of n, evenly spread, both ends included."""
    if n <= limit:
        return list(range(n))
    return sorted(set(np.linspace(0, n - 1, limit).round().astype(int).tolist()))


def plot_front(
    front: Front,
    labels: Sequence[str] | None = None,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    max_labels: int = 12,
) -> FrontPlot:
    """The first two objectives of `front`: all competing cases faint, the front highlighted.

    labels : one text per row of ``front.front`` (default: none); at most `max_labels` are
        drawn, evenly spread along the front with both ends.
    With more than two objectives the front's points are not joined: projected onto two
    axes, a front of three or more objectives is no line.
    """
    if len(front.objectives) < 2:
        raise ValueError("front: needs two objectives to plot")
    if labels is not None and len(labels) != len(front.front):
        raise ValueError(f"labels: {len(labels)} for {len(front.front)} front points")
    if ax is None:
        ax = new_figure((7.0, 5.0)).add_subplot()
    figure = ax.get_figure()
    a, b = (o.column for o in front.objectives[:2])
    pool = front.candidates
    feasible = pool["feasible"].to_numpy(bool)
    cases = ax.scatter(
        pool.loc[feasible, a], pool.loc[feasible, b], s=12, color="0.55", alpha=0.45,
        linewidths=0, label=f"ok cases ({int(feasible.sum())})", zorder=1,
    )  # fmt: skip
    infeasible = None
    if (~feasible).any():
        infeasible = ax.scatter(
            pool.loc[~feasible, a], pool.loc[~feasible, b], s=14, marker="x", color="0.7",
            linewidths=0.8, label=f"violating a constraint ({int((~feasible).sum())})", zorder=1,
        )  # fmt: skip
    joined = len(front.objectives) == 2
    name = "Pareto front" if joined else f"non-dominated in all {len(front.objectives)} objectives"
    (line,) = ax.plot(
        front.front[a], front.front[b], "-o" if joined else "o", color="C3", lw=1.6, ms=5,
        label=f"{name} ({len(front.front)})", zorder=3,
    )  # fmt: skip
    annotations, labelled = [], []
    if labels is not None:
        labelled = _spread(len(front.front), max_labels)
        mid = tuple(float(pool[c].min() + pool[c].max()) / 2 for c in (a, b))
        for i in labelled:
            point = (front.front[a].iloc[i], front.front[b].iloc[i])
            annotations.append(_label(ax, labels[i], point, mid))
    senses = {o.column: o.sense.value for o in front.objectives}
    ax.set_xlabel(f"{axis_label(a)}, {senses[a]}d")
    ax.set_ylabel(f"{axis_label(b)}, {senses[b]}d")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title is not None:
        ax.set_title(title, fontsize=10)
    return FrontPlot(figure, ax, cases, infeasible, line, annotations, labelled)


def front_title(results: Results, front: Front) -> str:
    """'paper: Pareto front of 60 ok cases [subject to ...]; 2 not ok not shown'."""
    title = f"{results.name}: front of {len(front.candidates)} ok case(s)"
    if front.constraints:
        title += " subject to " + " and ".join(str(c) for c in front.constraints)
    not_ok = front.n_rows - len(front.candidates)
    return title + (f"; {not_ok} not ok, not shown" if not_ok else "")


def front_figure(results: Results, front: Front, out: Path | None = None) -> tuple[Path, Figure]:
    """The figure of `impulse-sweep pareto --plot` and its file (nothing is written):
    `out`, or by default <results>/figures/pareto_<first>_<second>.png."""
    check_figure_path(out, "plot")
    pool = front.candidates.drop(columns=["feasible", "on_front"])
    names = short_names(results, design_columns(results, pool))
    plot = plot_front(front, point_labels(front.front, names), title=front_title(results, front))
    a, b = (o.column for o in front.objectives[:2])
    default = results.directory / "figures" / f"pareto_{a}_{b}.png"
    return Path(out or default), plot.figure


def front_table(results: Results, front: Front) -> pd.DataFrame:
    """The front for people: case, the swept parameters, the objectives and the constrained
    columns, one row per front point in the front's order (a swept vector shown [a, b, c])."""
    pool = front.candidates.drop(columns=["feasible", "on_front"])
    shown = ["case_id", *design_columns(results, pool)]
    shown += [o.column for o in front.objectives] + [c.column for c in front.constraints]
    shown = [c for c in dict.fromkeys(shown) if c in front.front.columns]
    table = front.front[shown].copy()
    for column in shown:
        if table[column].dtype == object:
            table[column] = hashable(table[column]).map(format_value)
    return table.rename(columns={"case_id": "case"}).reset_index(drop=True)

"""Convergence of a search (`impulse-sweep optimize`): the best feasible objective against the
cases simulated, from its evaluations table (impulse_sweep.optimize)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..results import axis_label
from .common import new_figure


@dataclass(frozen=True)
class ConvergencePlot:
    best: Line2D  # the best feasible objective so far, a step line over cases simulated
    candidates: PathCollection  # every feasible candidate's objective, at its generation


def best_so_far(evaluations: pd.DataFrame, objective: str) -> tuple[np.ndarray, np.ndarray]:
    """(cases simulated, best feasible objective so far) after each generation that has one.

    `evaluations` has the columns of evaluations.parquet: generation, cases_simulated,
    feasible and objective_<objective>.
    """
    column = f"objective_{objective}"
    by_generation = evaluations.groupby("generation", sort=True)
    cases = by_generation["cases_simulated"].max().to_numpy(float)
    best = (
        evaluations[column].where(evaluations["feasible"]).groupby(evaluations["generation"])
        .min().reindex(by_generation.groups.keys()).to_numpy(float)
    )  # fmt: skip
    best = np.fmin.accumulate(best)  # NaN until a generation has a feasible candidate
    keep = np.isfinite(best)
    return cases[keep], best[keep]


def plot_convergence(
    evaluations: pd.DataFrame, objective: str, *, ax: Axes | None = None
) -> ConvergencePlot:
    """The best feasible `objective` so far against the cases simulated, over the feasible
    candidates' own values (dots; infeasible candidates are not drawn)."""
    if ax is None:
        ax = new_figure().add_subplot()
    x, y = best_so_far(evaluations, objective)
    feasible = evaluations[evaluations["feasible"]]
    dots = ax.scatter(
        feasible["cases_simulated"], feasible[f"objective_{objective}"], s=6, alpha=0.3,
        color="tab:gray", label="feasible candidates",
    )  # fmt: skip
    (line,) = ax.step(x, y, where="post", color="tab:blue", label="best so far")
    ax.set_xlabel("cases simulated")
    ax.set_ylabel(axis_label(objective))
    if len(y):
        pad = 0.1 * (float(np.max(y) - np.min(y)) or abs(float(y[-1])) or 1.0)
        ax.set_ylim(float(np.min(y)) - pad, float(np.max(y)) + pad)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return ConvergencePlot(line, dots)


def convergence_figure(evaluations: pd.DataFrame, objectives: Sequence[str]) -> Figure:
    """One panel per objective, sharing the cases-simulated axis."""
    figure = new_figure((6.4, 1.5 + 2.6 * len(objectives)))
    axes = figure.subplots(len(objectives), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, objectives, strict=True):
        plot_convergence(evaluations, name, ax=ax)
    for ax in axes[:-1]:
        ax.set_xlabel("")
    axes[0].set_title("best feasible objective against cases simulated")
    return figure

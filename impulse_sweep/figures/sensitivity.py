"""Bar chart of Sobol sensitivity indices (`impulse-sweep sensitivity --plot`)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.container import BarContainer

from .common import new_figure


def plot_sensitivity(
    indices: pd.DataFrame, metric: str, ax: Axes | None = None
) -> tuple[BarContainer, BarContainer]:
    """First-order and total indices per parameter, with their confidence intervals.

    `indices` has the columns of `impulse_sweep.sensitivity.COLUMNS`. Returns the two bar
    containers (first order, total).
    """
    if ax is None:
        ax = new_figure((6.4, 1.2 + 0.5 * len(indices))).add_subplot()
    y = np.arange(len(indices))
    bars = []
    for offset, name, label in ((-0.2, "first_order", "first order"), (0.2, "total", "total")):
        value = indices[name].to_numpy()
        error = np.abs(np.vstack([value - indices[f"{name}_low"], indices[f"{name}_high"] - value]))
        bars.append(ax.barh(y + offset, value, height=0.38, xerr=error, capsize=3, label=label))
    ax.set_yticks(y, indices["parameter"])
    ax.invert_yaxis()
    ax.set_xlabel(f"Sobol index of {metric}")
    ax.axvline(0.0, color="black", linewidth=0.8)
    ax.legend(loc="lower right")
    ax.grid(axis="x", alpha=0.3)
    return bars[0], bars[1]

"""Contours of a metric over two swept axes (Figs. 13-15: correction impulse per joint over K
and the sampling time), with the paper's "upper bound error zone".

`contour_grid` arranges the cases on the grid, `plot_contour` draws one, `draw_contours` a row
of panels and `contour_figures` the figures of `impulse-sweep contour` with their files. With
bounds (``COLUMN OP NUMBER``, the constraints of `results.select`), the grid also carries each
bound's column on the grid and the constrained optimum of the metric (`results.best`), and
the plot hatches where a bound is violated, draws the bound's contour line and stars the
optimum.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import PathCollection
from matplotlib.colorbar import Colorbar
from matplotlib.contour import QuadContourSet
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..core.layout import METRIC_NAMES
from ..errors import ResultsError, SelectionError
from ..results import (
    META_COLUMNS,
    Choice,
    Constraint,
    Objective,
    Results,
    axis_label,
    best,
    constraints_of,
    describe,
    format_value,
    hashable,
    is_numeric,
    numeric_column,
    same_values,
    select,
    short_names,
    unit_of,
    values_text,
)
from .common import check_figure_path, new_figure

JOINT_METRICS = ("correction_impulse1", "correction_impulse2", "correction_impulse3")


@dataclass(frozen=True)
class Grid:
    """A metric on a rectangular grid of two swept axes, as drawn by `plot_contour`."""

    metric: str
    x_column: str
    y_column: str
    x: np.ndarray  # (nx,) ascending
    y: np.ndarray  # (ny,) ascending
    values: np.ma.MaskedArray  # (ny, nx); masked where the case is not ok or not finite
    status: np.ndarray  # (ny, nx) str: ok / diverged / error
    case_id: np.ndarray  # (ny, nx) int
    x_label: str
    y_label: str
    label: str  # the metric with its unit, for the colorbar
    pinned: dict[str, Any] = field(default_factory=dict)  # the where slice
    bounds: tuple[BoundZone, ...] = ()  # the bounds, each with its column on the grid
    optimum: Choice | None = None  # the best ok case of `metric` within the bounds (with bounds)
    names: dict[str, str] = field(default_factory=dict)  # x and y columns as labels name them


@dataclass(frozen=True)
class BoundZone:
    """A bound and its column on the grid of a `Grid`."""

    constraint: Constraint
    values: np.ma.MaskedArray  # (ny, nx) the bound's column; masked where not ok / not finite
    label: str  # the column with its unit


def _default_x(cases: pd.DataFrame) -> tuple[str, str]:
    for column in ("damping_K", "damping_C"):
        if column in cases.columns and is_numeric(cases[column]):
            return column, axis_label(column)
    if all(c in cases.columns for c in ("K1", "K2", "K3")):
        if same_values(cases["K1"], cases["K2"]) and same_values(cases["K1"], cases["K3"]):
            return "K1", axis_label("damping_K")
    raise SelectionError(
        "x not given and no swept K axis (a damping_K column, or K1 = K2 = K3 in every case); "
        "name the x axis, e.g. damping.K3"
    )


def _default_y(cases: pd.DataFrame) -> str:
    for column in ("simulation_sampling_time", "sampling_time"):
        if column in cases.columns and is_numeric(cases[column]):
            return column
    raise SelectionError("y not given and no sampling time column; name the y axis")


def _varying(frame: pd.DataFrame, by: list[str], candidates: list[str]) -> list[str]:
    """Columns that take more than one value at some (x, y): the axes a slice must pin."""
    keys = [frame[c] for c in by]
    found = []
    for column in candidates:
        if column in by:
            continue
        counts = hashable(frame[column]).groupby(keys).nunique(dropna=False)
        if len(counts) and counts.max() > 1:
            found.append(column)
    return found


def contour_grid(
    results: Results,
    metric: str,
    x: str | None = None,
    y: str | None = None,
    where: Sequence[str] = (),
    bounds: Sequence[str | Constraint] = (),
) -> Grid:
    """The values of `metric` over axes `x` and `y` (columns or config paths).

    Defaults: x the swept K axis (damping_K, or K1 when K is equal for all joints), y the
    sampling time. Other axes must be pinned with `where` when they vary, else SelectionError
    listing them. Cases whose status is not ok (diverged, error) are masked. With `bounds`
    (``COLUMN OP NUMBER``; any numeric column, not only the metric) the grid carries each
    bound's column and the optimum: the ok case of the slice with the least `metric` among
    those meeting every bound (ties to the lowest case_id), or the least infeasible one.
    """
    frame, pinned = select(results.cases, where)
    if x is None:
        x_column, x_label = _default_x(frame)
    else:
        x_column = numeric_column(frame, x, "x")
        x_label = axis_label(x_column)
    y_column = _default_y(frame) if y is None else numeric_column(frame, y, "y")
    if x_column == y_column:
        raise SelectionError(f"y {y_column}: the same column as x; name another")
    metric_column = numeric_column(frame, metric, "metric")
    for axis, column in (("x", x_column), ("y", y_column)):  # before the other axes' slices
        values = pd.unique(frame[column].dropna())
        if len(values) < 2:
            value = format_value(values[0]) if len(values) else "(none)"
            unit = f" {unit_of(column)}" if len(values) and unit_of(column) else ""
            sliced = f" (where {_slice_text(pinned)})" if pinned else ""
            raise SelectionError(
                f"{axis} {column}: has the single value {value}{unit} in {results.path}{sliced}; "
                "a contour needs at least two values on each axis (choose another x or y, or "
                "sweep it)"
            )
    constraints = constraints_of(frame, bounds, "bound")
    ignore = {*META_COLUMNS, *METRIC_NAMES}
    candidates = [c for c in frame.columns if c not in ignore]
    varying = _varying(frame, [x_column, y_column], candidates)
    if varying:
        swept = [c for c in varying if c in results.swept_columns]
        shown = swept or varying
        listing = "; ".join(f"{c} ({values_text(frame[c])})" for c in shown)
        first = shown[0]
        example = format_value(hashable(frame[first]).iloc[0])
        given = " ".join(repr(w) for w in where) or "(none)"
        raise SelectionError(
            f"where {given}: besides x = {x_column} and y = {y_column}, the cases of "
            f"{results.path} vary in: {listing}; pin each to one value, e.g. {first}={example}"
        )
    if frame.duplicated([x_column, y_column]).any():
        raise SelectionError(
            f"{results.path}: several cases share one ({x_column}, {y_column}) point"
        )
    ids = frame.pivot(index=y_column, columns=x_column, values="case_id")
    if ids.isna().to_numpy().any():
        n_missing = int(ids.isna().to_numpy().sum())
        raise SelectionError(
            f"{results.path}: the cases do not fill a rectangular grid over {x_column} x "
            f"{y_column} ({n_missing} of {ids.size} points have no case); pick a slice with where"
        )
    for column, values in ((x_column, ids.columns), (y_column, ids.index)):
        if len(values) < 2:
            raise SelectionError(
                f"{results.path}: {column} has the single value {format_value(values[0])} here; "
                "a contour needs at least two values on each axis (choose x, y or where)"
            )
    by_id = frame.set_index("case_id")
    flat_ids = ids.to_numpy().astype(np.int64).ravel()
    shape = ids.shape
    values = by_id.loc[flat_ids, metric_column].to_numpy(float).reshape(shape)
    status = by_id.loc[flat_ids, "status"].astype(str).to_numpy().reshape(shape)
    mask = (status != "ok") | ~np.isfinite(values)
    if mask.all():
        raise ResultsError(f"{results.path}: no case with status ok and a finite {metric_column}")
    unit = unit_of(metric_column)
    zones = []
    for constraint in constraints:
        zone = by_id.loc[flat_ids, constraint.column].to_numpy(float).reshape(shape)
        hidden = (status != "ok") | ~np.isfinite(zone)
        zones.append(BoundZone(
            constraint, np.ma.masked_array(np.where(hidden, np.nan, zone), mask=hidden),
            axis_label(constraint.column),
        ))  # fmt: skip
    optimum = best(frame, Objective(metric_column), constraints) if constraints else None
    return Grid(
        metric=metric_column,
        x_column=x_column,
        y_column=y_column,
        x=ids.columns.to_numpy(float),
        y=ids.index.to_numpy(float),
        values=np.ma.masked_array(np.where(mask, np.nan, values), mask=mask),
        status=status,
        case_id=flat_ids.reshape(shape),
        x_label=x_label,
        y_label=axis_label(y_column),
        label=f"{results.describe(metric_column)} ({unit})" if unit else results.describe(
            metric_column),  # fmt: skip
        pinned=pinned,
        bounds=tuple(zones),
        optimum=optimum,
        names=short_names(results, [x_column, y_column]),
    )


@dataclass
class ContourPlot:
    """What `plot_contour` drew."""

    figure: Figure
    ax: Axes
    contour_set: QuadContourSet  # the filled contours
    lines: QuadContourSet  # the labelled contour lines
    colorbar: Colorbar
    samples: Line2D  # a dot at every case of the grid
    masked: dict[str, PathCollection]  # status -> the markers on masked cells
    grid: Grid
    zones: list[QuadContourSet] = field(default_factory=list)  # hatched, one per bound
    bound_lines: list[QuadContourSet] = field(default_factory=list)  # each bound's level
    optimum: Line2D | None = None  # the star at the constrained optimum


_MASK_STYLE = {
    "diverged": {"marker": "x", "color": "red"},
    "error": {"marker": "X", "color": "magenta"},
    "not finite": {"marker": "s", "color": "orange"},
}


def plot_contour(
    grid: Grid,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    levels: int | Sequence[float] = 10,
    cmap: str = "viridis",
) -> ContourPlot:
    """Filled contours of `grid` with labelled contour lines, a colorbar and masked cells marked.

    Cells whose case diverged or errored are left blank (masked) and marked with a cross, never
    drawn as numbers; every case of the grid is shown as a small dot. A grid with bounds gets
    them drawn too (`draw_bounds`).
    """
    if ax is None:
        ax = new_figure().add_subplot()
    figure = ax.get_figure()
    X, Y = np.meshgrid(grid.x, grid.y)
    data = grid.values
    lo, hi = float(data.min()), float(data.max())
    if isinstance(levels, int) and lo == hi:  # a constant field: one band around the value
        pad = max(abs(lo) * 1e-6, 1e-12)
        levels = [lo - pad, hi + pad]
    filled = ax.contourf(X, Y, data, levels=levels, cmap=cmap)
    lines = ax.contour(X, Y, data, levels=filled.levels, colors="k", linewidths=0.6)
    ax.clabel(lines, fmt=lambda v: f"{v:.3g}", fontsize=7, inline=True)
    colorbar = figure.colorbar(filled, ax=ax, label=grid.label)
    (samples,) = ax.plot(X.ravel(), Y.ravel(), ".", color="k", markersize=2, alpha=0.5)
    masked = {}
    kind = np.where(grid.status != "ok", grid.status, "not finite")
    for name in dict.fromkeys(kind[grid.values.mask].tolist()):
        style = _MASK_STYLE.get(name, {"marker": "x", "color": "red"})
        cells = grid.values.mask & (kind == name)
        masked[name] = ax.scatter(
            X[cells], Y[cells], s=40, zorder=3, clip_on=False,
            label=f"{name} ({int(cells.sum())})", **style,
        )  # fmt: skip
    handles: list[Any] = list(masked.values())
    plot = ContourPlot(figure, ax, filled, lines, colorbar, samples, masked, grid)
    if grid.bounds:
        handles += draw_bounds(plot)
    if handles and not grid.bounds:
        ax.legend(handles=handles, loc="best", fontsize=7, title="masked", title_fontsize=7)
    elif handles:  # below the axes: bounds and the optimum take room
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7,
                  ncols=1, frameon=False)  # fmt: skip
    ax.set_xlabel(grid.x_label)
    ax.set_ylabel(grid.y_label)
    if len(grid.y) <= 8:
        ax.set_yticks(grid.y)
    if title is not None:
        ax.set_title(title)
    return plot


_HATCHES = ("///", "\\\\\\", "xxx", "...")
_BOUND_COLORS = ("red", "orange", "magenta", "cyan")


def _zone_levels(zone: BoundZone) -> list[float]:
    """The band of values that violates the bound, as two contourf levels."""
    values, c = zone.values, zone.constraint
    lo, hi = float(values.min()), float(values.max())
    pad = max(abs(hi - lo), abs(c.bound), 1e-12)
    if c.op in ("<=", "<"):
        return [c.bound, max(hi, c.bound) + pad]
    return [min(lo, c.bound) - pad, c.bound]


def draw_bounds(plot: ContourPlot) -> list[Any]:
    """Draw the bounds of ``plot.grid`` on its axes; return the legend handles.

    Each bound: its violated zone hatched (interpolated on the grid as the contours are), its
    contour line at the bound, labelled with the bound. Then the optimum: a star labelled with
    its case and value, hollow and called least infeasible when no case meets every bound.
    Appends to ``plot.zones``, ``plot.bound_lines`` and sets ``plot.optimum``.
    """
    grid, ax = plot.grid, plot.ax
    X, Y = np.meshgrid(grid.x, grid.y)
    handles: list[Any] = []
    for i, zone in enumerate(grid.bounds):
        c, color = zone.constraint, _BOUND_COLORS[i % len(_BOUND_COLORS)]
        hatch = _HATCHES[i % len(_HATCHES)]
        hatched = ax.contourf(X, Y, zone.values, levels=_zone_levels(zone), colors="none",
                              hatches=[hatch], zorder=2)  # fmt: skip
        hatched.set_edgecolor(color)
        hatched.set_linewidth(0.0)
        plot.zones.append(hatched)
        handles.append(Patch(facecolor="none", edgecolor=color, hatch=hatch,
                             label=f"violates {c}"))  # fmt: skip
        with warnings.catch_warnings():  # a bound outside the values has no line
            warnings.simplefilter("ignore", UserWarning)
            line = ax.contour(X, Y, zone.values, levels=[c.bound], colors=color,
                              linewidths=2.0, zorder=3)  # fmt: skip
        if line.allsegs and any(len(s) for s in line.allsegs[0]):
            ax.clabel(line, fmt={c.bound: str(c)}, fontsize=7, inline=True)
        plot.bound_lines.append(line)
        handles.append(Line2D([], [], color=color, lw=2.0, label=f"bound {c}"))
    optimum = grid.optimum
    if optimum is not None and optimum.row is not None:
        row = optimum.row
        x, y = float(row[grid.x_column]), float(row[grid.y_column])
        value = format_value(float(f"{optimum.value:.4g}"))
        unit = unit_of(grid.metric)
        what = "optimum" if optimum.feasible else "least infeasible, none meets every bound"
        names = grid.names or {}
        where_text = (
            f"{names.get(grid.x_column, grid.x_column)} = {format_value(x)}, "
            f"{names.get(grid.y_column, grid.y_column)} = {format_value(y)}"
        )
        (star,) = ax.plot(
            [x], [y], marker="*", ms=18, ls="none", zorder=5, clip_on=False,
            markerfacecolor="gold" if optimum.feasible else "none", markeredgecolor="k",
            markeredgewidth=1.2, label=f"{what}:\n{where_text} (case {optimum.case_id})",
        )  # fmt: skip
        right = x > (grid.x[0] + grid.x[-1]) / 2  # the label towards the middle of the plot
        top = y > (grid.y[0] + grid.y[-1]) / 2
        ax.annotate(
            f"{'optimum' if optimum.feasible else 'least infeasible'}\n"
            f"{value}{' ' + unit if unit else ''}",
            (x, y), xytext=(-12 if right else 12, -8 if top else 8), textcoords="offset points",
            ha="right" if right else "left", va="top" if top else "bottom", fontsize=8,
            zorder=6, bbox={"boxstyle": "round,pad=0.2", "fc": "white", "alpha": 0.85},
        )  # fmt: skip
        plot.optimum = star
        handles.append(star)
    return handles


def _slice_text(pinned: dict[str, Any]) -> str:
    return ", ".join(f"{c} = {format_value(v)}" for c, v in pinned.items())


def draw_contours(
    results: Results,
    metrics: Sequence[str] = JOINT_METRICS,
    *,
    x: str | None = None,
    y: str | None = None,
    where: Sequence[str] = (),
    axes: Sequence[Axes] | None = None,
    bounds: Sequence[str | Constraint] = (),
) -> list[ContourPlot]:
    """One contour panel per metric, side by side; the title names the config (and slice).
    With `bounds`, each panel hatches their zone and stars its metric's optimum."""
    grids = [contour_grid(results, m, x, y, where, bounds) for m in metrics]
    if axes is None:
        legend = 0.3 * (2 * len(grids[0].bounds) + 2) if grids[0].bounds else 0.0
        figure = new_figure((5.0 * len(grids) + 0.6, 4.4 + legend))
        axes = figure.subplots(1, len(grids), squeeze=False)[0]
    if len(axes) != len(grids):
        raise ValueError(f"axes: need {len(grids)} axes, got {len(axes)}")
    where_text = _slice_text(grids[0].pinned)
    suffix = f" [{where_text}]" if where_text else ""
    if len(grids) == 1 and len(results.name + results.describe(grids[0].metric) + suffix) > 48:
        suffix = "\n" + suffix.lstrip()  # a long slice on a line of its own
    if len(grids) == 1:
        titles = [f"{results.name}: {results.describe(grids[0].metric)}{suffix}"]
    else:
        titles = [results.describe(g.metric) for g in grids]
        common = _common_title([g.metric for g in grids])
        axes[0].get_figure().suptitle(f"{results.name}: {common}{suffix}")
    return [plot_contour(g, ax=a, title=t) for g, a, t in zip(grids, axes, titles, strict=True)]


def _common_title(metrics: Sequence[str]) -> str:
    if list(metrics) == list(JOINT_METRICS):
        return "correction impulse per joint (N m s)"
    return ", ".join(describe(m) for m in metrics)


_OP_NAMES = {"<=": "le", "<": "lt", ">=": "ge", ">": "gt"}


def _slug(pinned: dict[str, Any], bounds: Sequence[BoundZone] = ()) -> str:
    text = "_".join(f"{c}={format_value(v)}" for c, v in pinned.items())
    slug = ("_" + re.sub(r"[^A-Za-z0-9_.=-]+", "-", text)) if text else ""
    for zone in bounds:
        c = zone.constraint
        slug += f"_{c.column}-{_OP_NAMES[c.op]}-{c.bound:g}"
    return slug


def contour_figures(
    results: Results,
    *,
    metric: str | None = None,
    x: str | None = None,
    y: str | None = None,
    where: Sequence[str] = (),
    per_joint: bool = False,
    out: Path | None = None,
    bounds: Sequence[str | Constraint] = (),
) -> dict[Path, Figure]:
    """The figures of `impulse-sweep contour`, by the file each goes to (nothing is written).

    Default: the three joints' correction impulse in one figure,
    <results>/figures/contour_correction_impulse_joints.png; `metric` draws one panel
    (contour_<metric>.png); `per_joint` one figure per joint (contour_correction_impulse<j>,
    or <out stem>_joint<j> with `out`). A where slice and bounds add themselves to the default
    names (``_peak_err_x-le-0.13`` for ``peak_err_x <= 0.13``).
    """
    out = Path(out) if out is not None else None
    check_figure_path(out)
    if per_joint and metric is not None:
        raise SelectionError("per_joint takes no metric: it splits the three joint panels")
    figures_dir = results.directory / "figures"
    if per_joint:
        figures = {}
        for j, m in enumerate(JOINT_METRICS, start=1):
            (plot,) = draw_contours(results, [m], x=x, y=y, where=where, bounds=bounds)
            path = (
                out.with_name(f"{out.stem}_joint{j}{out.suffix}")
                if out is not None
                else figures_dir / f"contour_{m}{_slug(plot.grid.pinned, plot.grid.bounds)}.png"
            )
            figures[path] = plot.figure
        return figures
    metrics = [metric] if metric is not None else list(JOINT_METRICS)
    plots = draw_contours(results, metrics, x=x, y=y, where=where, bounds=bounds)
    name = metric if metric is not None else "correction_impulse_joints"
    grid = plots[0].grid
    path = out or figures_dir / f"contour_{name}{_slug(grid.pinned, grid.bounds)}.png"
    return {Path(path): plots[0].figure}

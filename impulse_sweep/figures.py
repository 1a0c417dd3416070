"""Figures and tables from sweep results: the paper's Figs. 2-15 and Table 2.

- `load_results` reads a results directory written by `impulse-sweep run` (cases.parquet,
  manifest.json, config.yaml) and refuses anything else with a `ConfigError`.
- `contour_grid` / `plot_contour` / `write_contours`: filled, labelled contours of a metric over
  two swept axes (default: correction impulse per joint over K and sampling time, Figs. 13-15).
- `table2` / `format_table` / `make_table`: the paper's Table 2 (peak errors, total correction
  impulse, ratio to the total impulse) for chosen cases.
- `config_runs` / `file_runs` / `plot_trajectory` / `write_trajectory_plot`: trajectories of one
  case with overlays of variants (Figs. 2-12).

Everything draws on `matplotlib.figure.Figure` objects with an Agg canvas: pyplot is never
imported, so nothing opens a window, no global figure state leaks and the user's backend is left
alone. Plot functions take an optional ``ax=``, return their artists and have no ``**kwargs``
(an unknown keyword is a TypeError). Bad user input (a directory, column, slice or file name)
is a `ConfigError` naming what is wrong.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import yaml
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.colorbar import Colorbar
from matplotlib.contour import QuadContourSet
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from . import config as cfg
from .api import load_case
from .cases import columns_of, label_column, plain_value
from .config import ConfigError
from .core.layout import METRIC_NAMES, TRAJECTORY_COLUMNS
from .runner import CASES_FILE, CONFIG_FILE, MANIFEST_FILE

FIGURE_FORMATS = (".png", ".svg", ".pdf")
DPI = 150
# np.isclose tolerances for matching float columns (--where, the paper's Table 2 rows).
RTOL, ATOL = 1e-9, 1e-12
JOINT_METRICS = ("correction_impulse1", "correction_impulse2", "correction_impulse3")
_META_COLUMNS = ("case_id", "case_key", "status", "message", "wall_time_s")


# --- Loading ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Results:
    """A finished sweep: its cases table, manifest and the config as run."""

    path: Path
    cases: pd.DataFrame  # one row per case (cases.parquet)
    manifest: dict
    config: dict  # config.yaml as run ({} when absent)

    @property
    def name(self) -> str:
        return str(self.manifest.get("name") or self.config.get("name") or self.path.name)

    @property
    def swept_columns(self) -> list[str]:
        """The cases.parquet columns of the swept axes, in sweep order."""
        sweep = self.config.get("sweep") or {}
        paths = [*(sweep.get("grid") or {}), *(sweep.get("zip") or {})]
        return [label_column(p) for p in paths if label_column(p) in self.cases.columns]


def read_table(path: Path, columns: Sequence[str], what: str) -> pd.DataFrame:
    """A Parquet file that must hold `columns`; ConfigError naming it when it is not `what`."""
    try:
        frame = pd.read_parquet(path)
    except (OSError, ValueError, pa.ArrowException) as error:
        raise ConfigError(f"{path}: unreadable Parquet ({error})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        shown = ", ".join(missing[:6]) + (", ..." if len(missing) > 6 else "")
        raise ConfigError(f"{path}: not {what} (missing columns {shown})")
    return frame


def load_results(path: str | Path) -> Results:
    """Read a results directory of `impulse-sweep run`.

    Raises ConfigError naming the directory when it is missing, not a results directory (no
    manifest.json), an unfinished run (manifest status not "complete") or has no cases.parquet.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: no such results directory")
    if not path.is_dir():
        raise ConfigError(f"{path}: is not a directory (expected a results directory of `run`)")
    manifest_path = path / MANIFEST_FILE
    if not manifest_path.is_file():
        raise ConfigError(
            f"{path}: not an impulse-sweep results directory (no {MANIFEST_FILE}); "
            f"make one with: impulse-sweep run CONFIG --out {path}"
        )
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ConfigError(f"{manifest_path}: unreadable manifest ({error})") from None
    if not isinstance(manifest, dict):
        raise ConfigError(f"{manifest_path}: not an impulse-sweep manifest (not a JSON object)")
    status = manifest.get("status")
    if status != "complete":
        message = f"{path}: the run is not complete (manifest status {status!r})"
        if manifest.get("command"):
            message += f"; finish it by rerunning: {manifest['command']}"
        raise ConfigError(message)
    cases_path = path / CASES_FILE
    if not cases_path.is_file():
        raise ConfigError(f"{path}: no {CASES_FILE}, although the manifest says complete")
    cases = read_table(cases_path, ("case_id", "status"), "a cases table")
    config: dict = {}
    if (path / CONFIG_FILE).is_file():
        try:
            loaded = cfg.load_yaml((path / CONFIG_FILE).read_text())
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
            raise ConfigError(f"{path / CONFIG_FILE}: unreadable ({error})") from None
        config = loaded if isinstance(loaded, dict) else {}
    return Results(path, cases.reset_index(drop=True), manifest, config)


# --- Columns, units and labels ---------------------------------------------------------------

_UNITS = (
    (r"(peak|final|rms)_err_[xy]", "m"),
    (r"(peak|final|rms)_err_phi", "rad"),
    (r"(correction|feedforward)_impulse\d?|total_impulse", "N m s"),
    (r"impulse_ratio", ""),
    (r"(damping_)?K\d?|(controller_)?position_gain", "1/s"),
    (r"(damping_)?C\d?", "N m s/rad"),
    (r"(simulation_)?(sampling_time|t_end|max_step)|(trajectory_)?duration", "s"),
    (r"(disturbance_)?time|wall_time_s", "s"),
    (r"(payload_)?force|disturbance_force\d?", "N"),
    (r"disturbance_torque\d?", "N m"),
    (r"(controller_)?rotor_inertia\d?|(arm_)?inertia\d?", "kg m^2"),
    (r"(arm_)?(length|centroid)\d?", "m"),
    (r"(arm_)?mass\d?", "kg"),
    (r"(arm_)?gravity", "m/s^2"),
)
_NAMES = {
    "peak_err": "peak {} error",
    "final_err": "final {} error",
    "rms_err": "RMS {} error",
}


def unit_of(column: str) -> str:
    """The unit of a cases.parquet column ('' when dimensionless or unknown)."""
    for pattern, unit in _UNITS:
        if re.fullmatch(pattern, column):
            return unit
    return ""


def describe(column: str) -> str:
    """A readable name of a column: 'correction_impulse2' -> 'correction impulse, joint 2'."""
    match = re.fullmatch(r"(peak_err|final_err|rms_err)_(x|y|phi)", column)
    if match:
        return _NAMES[match[1]].format({"phi": "orientation"}.get(match[2], match[2]))
    match = re.fullmatch(r"(correction|feedforward)_impulse(\d?)", column)
    if match:
        return f"{match[1]} impulse" + (f", joint {match[2]}" if match[2] else " (all joints)")
    match = re.fullmatch(r"(?:damping_)?([KC])(\d?)", column)
    if match:
        i = match[2] or "i"
        return f"K_{i} = C_{i} / I_{i}" if match[1] == "K" else f"C_{i}"
    special = {
        "total_impulse": "total impulse",
        "impulse_ratio": "correction / total impulse",
        "sampling_time": "sampling time T_s",
        "simulation_sampling_time": "sampling time T_s",
    }
    return special.get(column, column)


def axis_label(column: str) -> str:
    """'sampling_time' -> 'sampling time T_s (s)'; the unit in parentheses when there is one."""
    unit = unit_of(column)
    return f"{describe(column)} ({unit})" if unit else describe(column)


def _is_numeric(series: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(series) and not pd.api.types.is_bool_dtype(series)


def hashable(series: pd.Series) -> pd.Series:
    """List-valued columns (a swept vector) as tuples, so they can be grouped and compared."""
    if series.dtype != object:
        return series
    return series.map(lambda v: tuple(np.asarray(v).tolist()) if np.ndim(v) else v)


def resolve_column(cases: pd.DataFrame, name: str, what: str = "column") -> str:
    """A column of cases.parquet from its name or a config path ('damping.K' -> 'damping_K').

    A config path that is not swept maps to its resolved column ('payload.force' ->
    'payload_force', 'damping.K3' -> 'K3'; 'damping.K' -> 'K1' when K is the same for all joints).
    """
    if name in cases.columns:
        return name
    if label_column(name) in cases.columns:
        return label_column(name)
    try:
        flat = columns_of(name)
    except (ConfigError, KeyError):
        flat = ()
    if flat and all(c in cases.columns for c in flat):
        first = cases[flat[0]]
        if len(flat) == 1 or all(_same(first, cases[c]) for c in flat[1:]):
            return flat[0]
        raise ConfigError(
            f"{what} {name!r}: differs between the components {', '.join(flat)}; name one of them"
        )
    allowed = [c for c in cases.columns if c not in _META_COLUMNS]
    raise ConfigError(
        f"{what} {name!r}: not a column of {CASES_FILE} nor a config path of one; "
        f"columns: {', '.join(allowed)}"
    )


def _same(a: pd.Series, b: pd.Series) -> bool:
    if _is_numeric(a) and _is_numeric(b):
        return bool(np.isclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True).all())
    return bool((hashable(a) == hashable(b)).all())


# --- Slices (--where COL=VALUE) --------------------------------------------------------------


def parse_where(text: str) -> tuple[str, Any]:
    """'payload.force=0' -> ('payload.force', 0); the value parsed as YAML."""
    column, sep, value = text.partition("=")
    if not sep or not column:
        raise ConfigError(f"--where {text!r}: expected COL=VALUE (a column or config path)")
    try:
        return column, cfg.load_yaml(value)
    except yaml.YAMLError:
        raise ConfigError(f"--where {text!r}: the value is not valid YAML") from None


def _matches(series: pd.Series, value: Any, text: str) -> np.ndarray:
    if pd.api.types.is_bool_dtype(series):
        if not isinstance(value, bool):
            raise ConfigError(f"--where {text!r}: the column is true/false, got {value!r}")
        return (series == value).to_numpy()
    if _is_numeric(series):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"--where {text!r}: the column is numeric, got {value!r}")
        return np.isclose(series.to_numpy(float), float(value), rtol=RTOL, atol=ATOL)
    if isinstance(value, list):
        target = np.asarray(value, dtype=float)
        return np.array(
            [np.shape(v) == target.shape and np.allclose(v, target, rtol=RTOL, atol=ATOL)
             for v in series]
        )  # fmt: skip
    return (series.astype(str) == str(value)).to_numpy()


def _values_text(series: pd.Series, limit: int = 12) -> str:
    values = pd.unique(hashable(series))
    try:
        values = sorted(values)
    except TypeError:
        pass
    shown = ", ".join(_fmt_value(v) for v in values[:limit])
    return shown + (", ..." if len(values) > limit else "")


def _fmt_value(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return f"{float(value):g}"
    if isinstance(value, tuple | list | np.ndarray):
        return "[" + ", ".join(_fmt_value(v) for v in value) + "]"
    return str(value)


def select(cases: pd.DataFrame, where: Sequence[str] = ()) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The cases matching every ``COL=VALUE`` (floats matched with np.isclose).

    Returns the rows and the pinned values by column. ConfigError when a column is unknown or
    no case matches.
    """
    pinned: dict[str, Any] = {}
    mask = np.ones(len(cases), dtype=bool)
    for text in where:
        name, value = parse_where(text)
        column = resolve_column(cases, name, "--where")
        hit = _matches(cases[column], value, text)
        if not hit.any():
            raise ConfigError(
                f"--where {text}: no case has {column} = {value!r}; "
                f"values present: {_values_text(cases[column])}"
            )
        mask &= hit
        pinned[column] = value
    if not mask.any():
        raise ConfigError(f"--where {' '.join(where)}: no case matches all of these together")
    return cases[mask].reset_index(drop=True), pinned


def _slice_text(pinned: dict[str, Any]) -> str:
    return ", ".join(f"{c} = {_fmt_value(v)}" for c, v in pinned.items())


# --- Contours (Figs. 13-15) ------------------------------------------------------------------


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
    pinned: dict[str, Any] = field(default_factory=dict)  # the --where slice


def _default_x(cases: pd.DataFrame) -> tuple[str, str]:
    for column in ("damping_K", "damping_C"):
        if column in cases.columns and _is_numeric(cases[column]):
            return column, axis_label(column)
    if all(c in cases.columns for c in ("K1", "K2", "K3")):
        if _same(cases["K1"], cases["K2"]) and _same(cases["K1"], cases["K3"]):
            return "K1", axis_label("damping_K")
    raise ConfigError(
        "no swept K axis (a damping_K column, or K1 = K2 = K3 in every case); "
        "name the x axis with --x, e.g. --x damping.K3"
    )


def _default_y(cases: pd.DataFrame) -> str:
    for column in ("simulation_sampling_time", "sampling_time"):
        if column in cases.columns and _is_numeric(cases[column]):
            return column
    raise ConfigError("no sampling time column; name the y axis with --y")


def _numeric_column(cases: pd.DataFrame, name: str, what: str) -> str:
    column = resolve_column(cases, name, what)
    if not _is_numeric(cases[column]):
        raise ConfigError(f"{what} {name!r}: column {column} is not numeric")
    return column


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
) -> Grid:
    """The values of `metric` over axes `x` and `y` (columns or config paths).

    Defaults: x the swept K axis (damping_K, or K1 when K is equal for all joints), y the
    sampling time. Other axes must be pinned with `where` when they vary, else ConfigError
    listing them. Cases whose status is not ok (diverged, error) are masked.
    """
    frame, pinned = select(results.cases, where)
    if x is None:
        x_column, x_label = _default_x(frame)
    else:
        x_column = _numeric_column(frame, x, "--x")
        x_label = axis_label(x_column)
    y_column = _default_y(frame) if y is None else _numeric_column(frame, y, "--y")
    if x_column == y_column:
        raise ConfigError(f"--x and --y name the same column ({x_column})")
    metric_column = _numeric_column(frame, metric, "--metric")
    ignore = {*_META_COLUMNS, *METRIC_NAMES}
    candidates = [c for c in frame.columns if c not in ignore]
    varying = _varying(frame, [x_column, y_column], candidates)
    if varying:
        swept = [c for c in varying if c in results.swept_columns]
        shown = swept or varying
        listing = "; ".join(f"{c} ({_values_text(frame[c])})" for c in shown)
        first = shown[0]
        example = _fmt_value(hashable(frame[first]).iloc[0])
        raise ConfigError(
            f"{results.path}: besides x = {x_column} and y = {y_column}, the cases vary in: "
            f"{listing}. Pick a slice with --where, e.g. --where {first}={example}"
        )
    if frame.duplicated([x_column, y_column]).any():
        raise ConfigError(f"{results.path}: several cases share one ({x_column}, {y_column}) point")
    ids = frame.pivot(index=y_column, columns=x_column, values="case_id")
    if ids.isna().to_numpy().any():
        n_missing = int(ids.isna().to_numpy().sum())
        raise ConfigError(
            f"{results.path}: the cases do not fill a rectangular grid over {x_column} x "
            f"{y_column} ({n_missing} of {ids.size} points have no case); pick a slice with --where"
        )
    for column, values in ((x_column, ids.columns), (y_column, ids.index)):
        if len(values) < 2:
            raise ConfigError(
                f"{results.path}: {column} has the single value {_fmt_value(values[0])} here; "
                "a contour needs at least two values on each axis (choose --x / --y / --where)"
            )
    by_id = frame.set_index("case_id")
    flat_ids = ids.to_numpy().astype(np.int64).ravel()
    shape = ids.shape
    values = by_id.loc[flat_ids, metric_column].to_numpy(float).reshape(shape)
    status = by_id.loc[flat_ids, "status"].astype(str).to_numpy().reshape(shape)
    mask = (status != "ok") | ~np.isfinite(values)
    if mask.all():
        raise ConfigError(f"{results.path}: no case with status ok and a finite {metric_column}")
    unit = unit_of(metric_column)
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
        label=f"{describe(metric_column)} ({unit})" if unit else describe(metric_column),
        pinned=pinned,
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


_MASK_STYLE = {
    "diverged": {"marker": "x", "color": "red"},
    "error": {"marker": "X", "color": "magenta"},
    "not finite": {"marker": "s", "color": "orange"},
}


def new_figure(figsize: tuple[float, float] = (6.4, 4.8)) -> Figure:
    """A Figure on an Agg canvas (no pyplot, no window), with constrained layout."""
    figure = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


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
    drawn as numbers; every case of the grid is shown as a small dot.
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
    if masked:
        ax.legend(loc="best", fontsize=7, title="masked", title_fontsize=7)
    ax.set_xlabel(grid.x_label)
    ax.set_ylabel(grid.y_label)
    if len(grid.y) <= 8:
        ax.set_yticks(grid.y)
    if title is not None:
        ax.set_title(title)
    return ContourPlot(figure, ax, filled, lines, colorbar, samples, masked, grid)


def draw_contours(
    results: Results,
    metrics: Sequence[str] = JOINT_METRICS,
    *,
    x: str | None = None,
    y: str | None = None,
    where: Sequence[str] = (),
    axes: Sequence[Axes] | None = None,
) -> list[ContourPlot]:
    """One contour panel per metric, side by side; the title names the config (and slice)."""
    grids = [contour_grid(results, m, x, y, where) for m in metrics]
    if axes is None:
        figure = new_figure((5.0 * len(grids) + 0.6, 4.4))
        axes = figure.subplots(1, len(grids), squeeze=False)[0]
    if len(axes) != len(grids):
        raise ValueError(f"axes: need {len(grids)} axes, got {len(axes)}")
    where_text = _slice_text(grids[0].pinned)
    suffix = f" [{where_text}]" if where_text else ""
    if len(grids) == 1:
        titles = [f"{results.name}: {describe(grids[0].metric)}{suffix}"]
    else:
        titles = [describe(g.metric) for g in grids]
        common = _common_title([g.metric for g in grids])
        axes[0].get_figure().suptitle(f"{results.name}: {common}{suffix}")
    return [plot_contour(g, ax=a, title=t) for g, a, t in zip(grids, axes, titles, strict=True)]


def _common_title(metrics: Sequence[str]) -> str:
    if list(metrics) == list(JOINT_METRICS):
        return "correction impulse per joint (N m s)"
    return ", ".join(describe(m) for m in metrics)


def check_figure_path(path: Path | None, option: str = "--out") -> None:
    """ConfigError unless `path` ends in .png, .svg or .pdf."""
    if path is not None and Path(path).suffix.lower() not in FIGURE_FORMATS:
        raise ConfigError(
            f"{option} {path}: unsupported figure format {Path(path).suffix or '(none)'!r}; "
            f"use one of {', '.join(FIGURE_FORMATS)}"
        )


def save_figure(figure: Figure, path: Path) -> Path:
    """Write a figure as png / svg / pdf by suffix, creating the directory."""
    path = Path(path)
    check_figure_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=DPI)
    except OSError as error:
        raise ConfigError(f"--out {path}: cannot write ({error})") from None
    return path


def _slug(pinned: dict[str, Any]) -> str:
    text = "_".join(f"{c}={_fmt_value(v)}" for c, v in pinned.items())
    return ("_" + re.sub(r"[^A-Za-z0-9_.=-]+", "-", text)) if text else ""


def write_contours(
    results_dir: str | Path,
    *,
    metric: str | None = None,
    x: str | None = None,
    y: str | None = None,
    where: Sequence[str] = (),
    per_joint: bool = False,
    out: Path | None = None,
) -> list[Path]:
    """`impulse-sweep contour`: draw and write the contour figure(s); returns the files written.

    Default: the three joints' correction impulse in one figure,
    RESULTS_DIR/figures/contour_correction_impulse_joints.png; `metric` draws one panel
    (contour_<metric>.png); `per_joint` writes one file per joint (contour_correction_impulse<j>,
    or <out stem>_joint<j> with `out`).
    """
    check_figure_path(out)
    if per_joint and metric is not None:
        raise ConfigError("--per-joint splits the three joint panels; it cannot take --metric")
    results = load_results(results_dir)
    figures_dir = results.path / "figures"
    if per_joint:
        for m in JOINT_METRICS:  # check every panel before writing anything
            contour_grid(results, m, x, y, where)
        written = []
        for j, m in enumerate(JOINT_METRICS, start=1):
            (plot,) = draw_contours(results, [m], x=x, y=y, where=where)
            slug = _slug(plot.grid.pinned)
            path = (
                out.with_name(f"{out.stem}_joint{j}{out.suffix}")
                if out is not None
                else figures_dir / f"contour_{m}{slug}.png"
            )
            written.append(save_figure(plot.figure, path))
        return written
    metrics = [metric] if metric is not None else list(JOINT_METRICS)
    plots = draw_contours(results, metrics, x=x, y=y, where=where)
    name = metric if metric is not None else "correction_impulse_joints"
    path = out or figures_dir / f"contour_{name}{_slug(plots[0].grid.pinned)}.png"
    return [save_figure(plots[0].figure, path)]


# --- Table 2 ---------------------------------------------------------------------------------

TABLE2_COLUMNS = {  # header -> metric (the paper's Table 2)
    "peak x (m)": "peak_err_x",
    "peak y (m)": "peak_err_y",
    "peak angle (rad)": "peak_err_phi",
    "total correction impulse (N m s)": "correction_impulse",
    "ratio to total impulse": "impulse_ratio",
}
PAPER_K = (0.0, 0.1, 0.9, 1.9)  # the paper's cases 1*-4*, K_i = C_i / I_i (1/s)
PAPER_SAMPLING_TIME = 0.005  # s


class TableFormat(StrEnum):
    md = "md"
    csv = "csv"
    latex = "latex"


@dataclass(frozen=True)
class Table:
    frame: pd.DataFrame  # the rows and columns printed
    notes: list[str]  # what the reader should know (paper cases missing from the sweep)


def _paper_rows(results: Results) -> tuple[pd.DataFrame, list[str]]:
    cases = results.cases
    needed = ["K1", "K2", "K3", "sampling_time"]
    if any(c not in cases.columns for c in needed):
        raise ConfigError(f"{results.path}: no K1..3 / sampling_time columns; use --all / --where")
    K1 = cases["K1"].to_numpy(float)
    same = np.isclose(K1, cases["K2"], rtol=RTOL, atol=ATOL) & np.isclose(
        K1, cases["K3"], rtol=RTOL, atol=ATOL
    )
    ts = np.isclose(cases["sampling_time"], PAPER_SAMPLING_TIME, rtol=RTOL, atol=ATOL)
    parts, labels, missing = [], [], []
    for i, k in enumerate(PAPER_K, start=1):
        rows = cases[same & ts & np.isclose(K1, k, rtol=RTOL, atol=ATOL)]
        if rows.empty:
            missing.append(f"{i}* (K = {k:g})")
        parts.append(rows)
        labels += [f"{i}*"] * len(rows)
    if not labels:
        raise ConfigError(
            f"{results.path}: none of the paper's Table 2 cases (K = 0, 0.1, 0.9, 1.9 with "
            f"Ts = {PAPER_SAMPLING_TIME:g} s) is in this sweep; choose rows with --all or "
            "--where COL=VALUE"
        )
    frame = pd.concat(parts).reset_index(drop=True)
    frame.insert(0, "paper case", labels)
    notes = []
    if missing:
        notes.append(
            f"the paper's case(s) {', '.join(missing)} at Ts = {PAPER_SAMPLING_TIME:g} s are "
            "not in this sweep"
        )
    return frame, notes


def table2(results: Results, *, where: Sequence[str] = (), all_rows: bool = False) -> Table:
    """The paper's Table 2 for some cases: peak x, y and angle error, total correction impulse
    and its ratio to the total impulse.

    Rows: the paper's four cases (K = 0, 0.1, 0.9, 1.9 at Ts = 0.005 s) by default; with
    `where` the matching cases, with `all_rows` every case (or every matching case).
    """
    if where or all_rows:
        frame, _ = select(results.cases, where)
        notes: list[str] = []
    else:
        frame, notes = _paper_rows(results)
    leading = [c for c in ("paper case",) if c in frame.columns]
    ident = [c for c in results.swept_columns if c in frame.columns]
    missing = [m for m in TABLE2_COLUMNS.values() if m not in frame.columns]
    if missing:
        raise ConfigError(f"{results.path}: {CASES_FILE} lacks the metric(s) {', '.join(missing)}")
    table = frame[[*leading, "case_id", *ident]].rename(columns={"case_id": "case"})
    for col in ident:
        if table[col].dtype == object:  # a swept vector: show it as [a, b, c]
            table[col] = hashable(table[col]).map(_fmt_value)
    for header, metric in TABLE2_COLUMNS.items():
        table[header] = frame[metric].to_numpy(float)
    table["status"] = frame["status"].astype(str).to_numpy()
    return Table(table.reset_index(drop=True), notes)


def _cell(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "n/a" if not math.isfinite(value) else f"{float(value):.6g}"
    return str(value)


def _markdown(frame: pd.DataFrame) -> str:
    numeric = [_is_numeric(frame[c]) for c in frame.columns]
    lines = [
        "| " + " | ".join(str(c) for c in frame.columns) + " |",
        "|" + "|".join("---:" if n else ":---" for n in numeric) + "|",
    ]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in frame.itertuples(False)]
    return "\n".join(lines) + "\n"


_LATEX_ESCAPES = {c: "\\" + c for c in "&%$#_{}"} | {"~": r"\textasciitilde{}", "^": r"\^{}"}


def _latex_escape(text: str) -> str:
    text = text.replace("\\", r"\textbackslash{}")
    return "".join(_LATEX_ESCAPES.get(c, c) for c in text)


def _latex(frame: pd.DataFrame) -> str:
    spec = "".join("r" if _is_numeric(frame[c]) else "l" for c in frame.columns)
    lines = [f"\\begin{{tabular}}{{{spec}}}", "\\hline"]
    lines.append(" & ".join(_latex_escape(str(c)) for c in frame.columns) + r" \\")
    lines.append("\\hline")
    for row in frame.itertuples(False):
        lines.append(" & ".join(_latex_escape(_cell(v)) for v in row) + r" \\")
    lines += ["\\hline", "\\end{tabular}"]
    return "\n".join(lines) + "\n"


def format_table(frame: pd.DataFrame, fmt: str | TableFormat = "md") -> str:
    """The table as Markdown, CSV (full precision) or a LaTeX tabular."""
    try:
        fmt = TableFormat(fmt).value
    except ValueError:
        allowed = ", ".join(f.value for f in TableFormat)
        raise ConfigError(f"--format {fmt!r}: allowed: {allowed}") from None
    if fmt == "csv":
        return frame.to_csv(index=False)
    return _markdown(frame) if fmt == "md" else _latex(frame)


def make_table(
    results_dir: str | Path,
    *,
    fmt: str | TableFormat = "md",
    where: Sequence[str] = (),
    all_rows: bool = False,
    out: Path | None = None,
) -> tuple[str, list[str]]:
    """`impulse-sweep table`: the formatted Table 2 (also written to `out`) and its notes."""
    format_table(pd.DataFrame(), fmt)  # reject a bad --format before reading anything
    table = table2(load_results(results_dir), where=where, all_rows=all_rows)
    text = format_table(table.frame, fmt)
    if out is not None:
        try:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            Path(out).write_text(text)
        except OSError as error:
            raise ConfigError(f"--out {out}: cannot write ({error})") from None
    return text, table.notes


# --- Trajectories (Figs. 2-12) ---------------------------------------------------------------


class What(StrEnum):
    """What `plot_trajectory` draws against time."""

    joint3 = "joint3"  # desired vs actual joint-3 angle (Figs. 2-3)
    x = "x"  # desired vs actual tip x (Figs. 4-5, 9-12)
    y = "y"
    phi = "phi"
    error = "error"  # tip x, y and orientation error, three panels (Figs. 6-8)
    error_x = "error_x"  # one panel each (Figs. 6, 7, 8)
    error_y = "error_y"
    error_phi = "error_phi"


# (desired column or None, actual column or (desired, actual) for an error, y label)
_PANELS: dict[str, list[tuple[str | None, Any, str]]] = {
    "joint3": [("q_des3", "q3", "joint 3 angle q_3 (rad)")],
    "x": [("x_des", "x", "tip x (m)")],
    "y": [("y_des", "y", "tip y (m)")],
    "phi": [("phi_des", "phi", "tip orientation phi (rad)")],
    "error_x": [(None, ("x_des", "x"), "x error x_d - x (m)")],
    "error_y": [(None, ("y_des", "y"), "y error y_d - y (m)")],
    "error_phi": [(None, ("phi_des", "phi"), "orientation error phi_d - phi (rad)")],
}
_PANELS["error"] = _PANELS["error_x"] + _PANELS["error_y"] + _PANELS["error_phi"]


@dataclass(frozen=True)
class Run:
    """One simulated trajectory to draw (columns of core.layout.TRAJECTORY_COLUMNS)."""

    label: str
    trajectory: pd.DataFrame
    status: str = "ok"


@dataclass(frozen=True)
class CaseRuns:
    """A case and its --compare variants, ready for `plot_trajectory`."""

    name: str  # config name, or the trajectory file's stem
    case: int | None
    runs: list[Run]
    title: str
    disturbance_time: float | None  # s; None when there is no disturbance (or unknown)


@dataclass
class TrajectoryPlot:
    """What `plot_trajectory` drew."""

    figure: Figure
    axes: list[Axes]
    lines: list[dict[str, Line2D]]  # per panel: legend label -> line
    onset: list[Line2D]  # the disturbance-onset lines, one per panel (empty without one)


def _signal(frame: pd.DataFrame, spec: Any) -> np.ndarray:
    if isinstance(spec, tuple):
        return frame[spec[0]].to_numpy(float) - frame[spec[1]].to_numpy(float)
    return frame[spec].to_numpy(float)


def _same_curve(a: pd.DataFrame, b: pd.DataFrame, column: str) -> bool:
    """Whether b's `column` against time is a's to within 0.1 % of a's range (on a's samples)."""
    ta, ya = a["t"].to_numpy(float), a[column].to_numpy(float)
    tb, yb = b["t"].to_numpy(float), b[column].to_numpy(float)
    if not (np.isclose(ta[0], tb[0]) and np.isclose(ta[-1], tb[-1])):
        return False
    tolerance = 1e-3 * max(float(np.ptp(ya)), 1e-12)
    return bool(np.all(np.abs(np.interp(tb, ta, ya) - yb) <= tolerance))


def plot_trajectory(
    runs: Sequence[Run],
    what: str | What = "x",
    *,
    ax: Axes | Sequence[Axes] | None = None,
    disturbance_time: float | None = None,
    title: str | None = None,
) -> TrajectoryPlot:
    """Desired vs actual (or the error) against time for one or more runs, overlaid.

    `what`: joint3, x, y, phi (desired dashed, actual solid), error (x, y and orientation error
    in three panels; `ax` then takes three axes), error_x, error_y, error_phi. The first run's
    desired motion is drawn once (another run's only when it differs); a vertical line marks
    the disturbance onset when `disturbance_time` is given.
    """
    try:
        what = What(what).value
    except ValueError:
        raise ConfigError(f"--what {what!r}: allowed: {', '.join(w.value for w in What)}") from None
    if not runs:
        raise ValueError("runs: nothing to plot")
    panels = _PANELS[what]
    if ax is None:
        figure = new_figure((7.5, 1.2 + 2.6 * len(panels)))
        axes = list(figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0])
    else:
        axes = [ax] if isinstance(ax, Axes) else list(ax)
        if len(axes) != len(panels):
            raise ValueError(f"ax: {what!r} draws {len(panels)} panel(s), got {len(axes)} axes")
    figure = axes[0].get_figure()
    lines, onset = [], []
    first = runs[0].trajectory
    for (desired, actual, ylabel), a in zip(panels, axes, strict=True):
        drawn: dict[str, Line2D] = {}
        for i, run in enumerate(runs):
            t = run.trajectory["t"].to_numpy(float)
            if desired is not None:
                wanted = _signal(run.trajectory, desired)
                differs = i > 0 and not _same_curve(first, run.trajectory, desired)
                if i == 0 or differs:
                    label = "desired" if i == 0 else f"desired ({run.label})"
                    style = "--" if i == 0 else ":"
                    (drawn[label],) = a.plot(t, wanted, style, color="k", lw=1.2, label=label)
            label = run.label + ("" if run.status == "ok" else f" ({run.status})")
            (drawn[label],) = a.plot(t, _signal(run.trajectory, actual), color=f"C{i}", lw=1.4,
                                     label=label)  # fmt: skip
        if desired is None:
            a.axhline(0.0, color="0.6", lw=0.8)
        if disturbance_time is not None:
            onset.append(
                a.axvline(disturbance_time, color="0.3", ls="-.", lw=1.0,
                          label=f"disturbance at {disturbance_time:g} s")
            )  # fmt: skip
        a.set_ylabel(ylabel)
        a.grid(alpha=0.3)
        lines.append(drawn)
    axes[-1].set_xlabel("time t (s)")
    axes[0].legend(fontsize=8, loc="best")
    if title is not None and len(axes) > 1:
        figure.suptitle(title, fontsize=10)
    elif title is not None:
        axes[0].set_title(title, fontsize=10)
    return TrajectoryPlot(figure, axes, lines, onset)


def _path_value(space, path: str) -> Any:
    """The resolved value of a config path in a single-case space (a vector shown as a list)."""
    if path in cfg.SET_ONLY_PATHS:
        return getattr(space.config, path)
    row = space.cases(np.array([0])).iloc[0]
    values = [plain_value(row[c]) for c in columns_of(path)]
    return values[0] if len(set(map(str, values))) == 1 else values


def _disturbance_time(space) -> float | None:
    row = space.cases(np.array([0])).iloc[0]
    columns = [f"disturbance_torque{j}" for j in (1, 2, 3)]
    columns += ["disturbance_force1", "disturbance_force2"]
    if not any(float(row[c]) != 0.0 for c in columns):
        return None
    time = float(row["disturbance_time"])
    return time if time <= float(row["t_end"]) else None


def config_runs(
    config: str | Path,
    case: int = 0,
    sets: Sequence[str] = (),
    compare: Sequence[str] = (),
) -> CaseRuns:
    """Simulate case `case` of a config and, for each ``PATH=VALUE`` of `compare`, the same case
    with that override added (see `impulse_sweep.api.load_case` for how overrides apply).
    """
    from .simulate import simulate_case

    for text in compare:
        key = cfg.parse_override(text)[0]
        if cfg.shapes_sweep(key):
            raise ConfigError(f"--compare {text}: takes a config field, not a sweep axis")
    base = load_case(config, case, sets)
    spaces = [base] + [load_case(config, case, [*sets, text]) for text in compare]
    results = [simulate_case(space, 0) for space in spaces]
    if compare:
        keys = list(dict.fromkeys(cfg.parse_override(text)[0] for text in compare))
        labels = [", ".join(f"{k}={_fmt_value(_path_value(base, k))}" for k in keys)]
        labels += list(compare)
    else:
        labels = ["actual"]
    runs = [Run(label, r.trajectory, r.status) for label, r in zip(labels, results, strict=True)]
    swept = load_space_paths(config, sets)
    shown = {p: _path_value(base, p) for p in swept}
    shown |= {k: v for k, v in map(cfg.parse_override, sets) if k in _set_paths(sets)}
    described = ", ".join(f"{p}={_fmt_value(v)}" for p, v in shown.items() if v is not None)
    name = base.config.name
    named = f"{name}, case {case}" if set(swept) - set(_set_paths(sets)) else name
    title = named + (f": {described}" if described else "")
    return CaseRuns(name, case, runs, title, _disturbance_time(base))


def load_space_paths(config: str | Path, sets: Sequence[str]) -> list[str]:
    """The swept paths of a config after its `--set sweep...` overrides."""
    shaping = [t for t in sets if _set_paths([t])[0] is None]
    loaded, _ = cfg.load(Path(config), shaping)
    return [*loaded.sweep.grid, *loaded.sweep.zip]


def _set_paths(sets: Sequence[str]) -> list[str | None]:
    """The field path of each --set (None for one that shapes the sweep)."""
    keys = [cfg.parse_override(text)[0] for text in sets]
    return [None if cfg.shapes_sweep(k) else k for k in keys]


def file_runs(path: str | Path) -> CaseRuns:
    """A trajectory Parquet written by `impulse-sweep simulate --out` (no disturbance mark)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such trajectory file")
    frame = read_table(path, TRAJECTORY_COLUMNS, "a trajectory file of `simulate --out`")
    return CaseRuns(path.stem, None, [Run("actual", frame)], path.name, None)


def write_trajectory_plot(
    source: str | Path,
    *,
    what: str | What = "x",
    case: int | None = None,
    sets: Sequence[str] = (),
    compare: Sequence[str] = (),
    out: Path | None = None,
) -> Path:
    """`impulse-sweep plot`: draw a case of a config (or a trajectory Parquet) and write it.

    Default file: results/<name>/figures/<what>_case<N>.png for a config; <stem>_<what>.png next
    to a trajectory file.
    """
    check_figure_path(out)
    try:
        what = What(what).value
    except ValueError:
        raise ConfigError(f"--what {what!r}: allowed: {', '.join(w.value for w in What)}") from None
    source = Path(source)
    if source.suffix.lower() == ".parquet":
        if case is not None or sets or compare:
            raise ConfigError(
                f"{source}: --case, --set and --compare need a config, not a trajectory file"
            )
        runs = file_runs(source)
        default = source.with_name(f"{source.stem}_{what}.png")
    else:
        runs = config_runs(source, case or 0, sets, compare)
        default = Path("results") / runs.name / "figures" / f"{what}_case{runs.case}.png"
    plot = plot_trajectory(
        runs.runs, what, disturbance_time=runs.disturbance_time, title=runs.title
    )
    return save_figure(plot.figure, out or default)

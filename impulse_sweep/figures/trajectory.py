"""Trajectories of one case against time, with overlays of variants (Figs. 2-12).

`config_runs` simulates a case of a config and its variants, `file_runs` reads a trajectory
written by `impulse-sweep simulate`, `plot_trajectory` draws them and `trajectory_figure` is the
figure of `impulse-sweep plot` with its file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import config as cfg
from ..api import load_case
from ..cases import columns_of, plain_value
from ..core.layout import TRAJECTORY_COLUMNS
from ..errors import ConfigError, InputError, ResultsError
from ..results import format_value, read_table
from .common import check_figure_path, new_figure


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
    """A case and its compared variants, ready for `plot_trajectory`."""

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


def _what(what: str | What) -> str:
    try:
        return What(what).value
    except ValueError:
        raise InputError(f"what {what!r}: allowed: {', '.join(w.value for w in What)}") from None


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
    what = _what(what)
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
    from ..simulate import simulate_case

    for text in compare:
        key = cfg.parse_override(text)[0]
        if cfg.shapes_sweep(key):
            raise ConfigError(f"compare {text}: takes a config field, not a sweep axis")
    base = load_case(config, case, sets)
    spaces = [base] + [load_case(config, case, [*sets, text]) for text in compare]
    results = [simulate_case(space, 0) for space in spaces]
    if compare:
        keys = list(dict.fromkeys(cfg.parse_override(text)[0] for text in compare))
        labels = [", ".join(f"{k}={format_value(_path_value(base, k))}" for k in keys)]
        labels += list(compare)
    else:
        labels = ["actual"]
    runs = [Run(label, r.trajectory, r.status) for label, r in zip(labels, results, strict=True)]
    swept = load_space_paths(config, sets)
    shown = {p: _path_value(base, p) for p in swept}
    shown |= {k: v for k, v in map(cfg.parse_override, sets) if k in _set_paths(sets)}
    described = ", ".join(f"{p}={format_value(v)}" for p, v in shown.items() if v is not None)
    name = base.config.name
    named = f"{name}, case {case}" if set(swept) - set(_set_paths(sets)) else name
    title = named + (f": {described}" if described else "")
    return CaseRuns(name, case, runs, title, _disturbance_time(base))


def load_space_paths(config: str | Path, sets: Sequence[str]) -> list[str]:
    """The swept paths of a config after its overrides of the sweep (``sweep...=``)."""
    shaping = [t for t in sets if _set_paths([t])[0] is None]
    loaded, _ = cfg.load(Path(config), shaping)
    return [*loaded.sweep.grid, *loaded.sweep.zip]


def _set_paths(sets: Sequence[str]) -> list[str | None]:
    """The field path of each override (None for one that shapes the sweep)."""
    keys = [cfg.parse_override(text)[0] for text in sets]
    return [None if cfg.shapes_sweep(k) else k for k in keys]


def file_runs(path: str | Path) -> CaseRuns:
    """A trajectory Parquet written by `impulse-sweep simulate` (no disturbance mark)."""
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"{path}: no such trajectory file")
    frame = read_table(path, TRAJECTORY_COLUMNS, "a trajectory file (written by `simulate`)")
    return CaseRuns(path.stem, None, [Run("actual", frame)], path.name, None)


def trajectory_figure(
    source: str | Path,
    *,
    what: str | What = "x",
    case: int | None = None,
    sets: Sequence[str] = (),
    compare: Sequence[str] = (),
    out: Path | None = None,
) -> tuple[Path, Figure]:
    """The figure of `impulse-sweep plot` and the file it goes to (nothing is written).

    `source` is a config (case `case`, with the overrides `sets` and the variants `compare`) or
    a trajectory Parquet. The file is `out`, or by default results/<name>/figures/
    <what>_case<N>.png for a config and <stem>_<what>.png next to a trajectory file.
    """
    check_figure_path(out)
    what = _what(what)
    source = Path(source)
    if source.suffix.lower() == ".parquet":
        if case is not None or sets or compare:
            raise InputError(
                f"{source}: case, sets and compare need a config, not a trajectory file"
            )
        runs = file_runs(source)
        default = source.with_name(f"{source.stem}_{what}.png")
    else:
        runs = config_runs(source, case or 0, sets, compare)
        default = Path("results") / runs.name / "figures" / f"{what}_case{runs.case}.png"
    plot = plot_trajectory(
        runs.runs, what, disturbance_time=runs.disturbance_time, title=runs.title
    )
    return Path(out or default), plot.figure

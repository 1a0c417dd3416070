"""What every figure shares: an Agg canvas without pyplot, and writing files.

pyplot is never imported, so nothing opens a window, no global figure state leaks and the
user's backend is left alone. Writing is the one place that touches the disk: `save_figure`,
`save_text` and `save_table` create the directory and turn an OSError into an OutputError; an
unknown file extension is refused before anything is computed (`check_figure_path`,
`check_table_path`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import OutputError

FIGURE_FORMATS = (".png", ".svg", ".pdf")
TABLE_FORMATS = (".csv", ".parquet")
DPI = 150


def new_figure(figsize: tuple[float, float] = (6.4, 4.8)) -> Figure:
    """A Figure on an Agg canvas (no pyplot, no window), with constrained layout."""
    figure = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def check_figure_path(path: Path | None, what: str = "out") -> None:
    """OutputError unless `path` (None: no path given) ends in .png, .svg or .pdf."""
    if path is not None and Path(path).suffix.lower() not in FIGURE_FORMATS:
        raise OutputError(
            f"{what} {path}: unsupported figure format {Path(path).suffix or '(none)'!r}; "
            f"use one of {', '.join(FIGURE_FORMATS)}"
        )


def check_table_path(path: Path | None, what: str = "out") -> None:
    """OutputError unless `path` (None: no path given) ends in .csv or .parquet."""
    if path is not None and Path(path).suffix.lower() not in TABLE_FORMATS:
        raise OutputError(
            f"{what} {path}: unsupported table format {Path(path).suffix or '(none)'!r}; "
            f"use one of {', '.join(TABLE_FORMATS)}"
        )


@contextlib.contextmanager
def _writing(path: Path) -> Iterator[None]:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        yield
    except OSError as error:
        raise OutputError(f"{path}: cannot write ({error})") from None


def save_figure(figure: Figure, path: str | Path) -> Path:
    """Write a figure as png / svg / pdf by suffix, creating the directory."""
    path = Path(path)
    check_figure_path(path, "figure")
    with _writing(path):
        figure.savefig(path, dpi=DPI)
    return path


def save_text(text: str, path: str | Path) -> Path:
    """Write a text file (a table), creating the directory."""
    path = Path(path)
    with _writing(path):
        path.write_text(text)
    return path


def save_table(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write a data table as CSV (full precision) or Parquet by suffix, creating the directory."""
    path = Path(path)
    check_table_path(path, "table")
    with _writing(path):
        if path.suffix.lower() == ".csv":
            frame.to_csv(path, index=False)
        else:
            frame.to_parquet(path, index=False)
    return path

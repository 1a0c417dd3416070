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
from ..outputs import EXTENSIONS, Kind, output_format

FIGURE_FORMATS = tuple(EXTENSIONS[Kind.figure])  # .png, .svg, .pdf
DPI = 150


def new_figure(figsize: tuple[float, float] = (6.4, 4.8)) -> Figure:
    """A Figure on an Agg canvas (no pyplot, no window), with constrained layout."""
    figure = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def check_figure_path(path: Path | None, what: str = "out") -> None:
    """OutputError unless `path` (None: no path given) ends in .png, .svg or .pdf."""
    if path is not None:
        output_format(path, Kind.figure, what)


def check_table_path(path: Path | None, what: str = "out") -> None:
    """OutputError unless `path` (None: no path given) is a data file: .parquet or .csv."""
    if path is not None:
        output_format(path, Kind.data, what)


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
        if output_format(path, Kind.data) == "csv":
            frame.to_csv(path, index=False)
        else:
            frame.to_parquet(path, index=False)
    return path

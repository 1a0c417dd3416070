"""Output files: the format of every file a command writes comes from its extension, here.

One table of extensions per kind of output (a table, a data file, a figure); `output_format`
picks the format of a path or raises an `OutputError` naming the argument and the allowed
extensions, before anything is computed. Data files (trajectories, cases) are Parquet with
each column's unit and description in its field metadata (from the parameter registry,
`impulse_sweep.params.column_info`), or CSV.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from enum import StrEnum
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import params
from .errors import OutputError


class Kind(StrEnum):
    """What a file holds, which decides the formats it may have."""

    table = "table"  # a table to read: Markdown, CSV or LaTeX
    data = "data"  # rows to compute with (a trajectory, cases): Parquet or CSV
    figure = "figure"  # an image: PNG, SVG or PDF


# extension -> format, per kind; the first is the default.
EXTENSIONS: dict[Kind, dict[str, str]] = {
    Kind.table: {".md": "md", ".csv": "csv", ".tex": "latex"},
    Kind.data: {".parquet": "parquet", ".csv": "csv"},
    Kind.figure: {".png": "png", ".svg": "svg", ".pdf": "pdf"},
}
# The file-level Parquet metadata key holding {column: {unit, description}} (DuckDB's
# parquet_kv_metadata and polars' read_parquet_metadata show it) and the one holding a
# trajectory's case (its config, case number and parameters).
COLUMNS_KEY = "impulse_sweep.columns"
CASE_KEY = "impulse_sweep.case"


def output_format(path: str | Path, kind: Kind | str, what: str = "out") -> str:
    """The format of `path` by its extension; OutputError naming `what` and the allowed ones.

    `what` is the parameter that named the path ('out'); the CLI shows it as its option.
    """
    kind = Kind(kind)
    suffix = Path(path).suffix.lower()
    formats = EXTENSIONS[kind]
    if suffix not in formats:
        raise OutputError(
            f"{what} {path}: unsupported {kind.value} format {suffix or '(no extension)'!r}; "
            f"allowed extensions: {', '.join(formats)}"
        )
    return formats[suffix]


def field_metadata(column: str) -> dict[bytes, bytes]:
    """{b'unit', b'description'} of a column the registry knows; {} for another."""
    info = params.column_info(column)
    if info is None:
        return {}
    return {b"unit": info[0].encode(), b"description": info[1].encode()}


def arrow_table(frame: pd.DataFrame, metadata: Mapping[str, Any] | None = None) -> pa.Table:
    """The frame as an Arrow table whose fields carry their unit and description.

    The same descriptions go to the file-level key COLUMNS_KEY (as JSON), where tools that do
    not read Arrow field metadata find them; `metadata` adds other file-level keys (as JSON).
    """
    table = pa.Table.from_pandas(frame, preserve_index=False)
    return annotate(table, metadata)


def annotate(table: pa.Table, metadata: Mapping[str, Any] | None = None) -> pa.Table:
    """`table` with the field metadata of `arrow_table` (the rows untouched)."""
    schema = annotate_schema(table.schema, metadata)
    return pa.Table.from_arrays(table.columns, schema=schema)


def annotate_schema(schema: pa.Schema, metadata: Mapping[str, Any] | None = None) -> pa.Schema:
    """`schema` with each known field's unit and description, and the file-level keys."""
    fields = []
    columns = {}
    for f in schema:
        meta = field_metadata(f.name)
        if meta:
            f = f.with_metadata({**(f.metadata or {}), **meta})
            columns[f.name] = {k.decode(): v.decode() for k, v in meta.items()}
        fields.append(f)
    keys = dict(schema.metadata or {})
    keys[COLUMNS_KEY.encode()] = json.dumps(columns).encode()
    for key, value in (metadata or {}).items():
        keys[key.encode()] = json.dumps(value).encode()
    return pa.schema(fields, metadata=keys)


def read_case_metadata(path: str | Path) -> dict[str, Any]:
    """The CASE_KEY metadata of a Parquet file ({} when it has none or is not Parquet)."""
    try:
        keys = pq.read_schema(path).metadata or {}
    except (OSError, pa.ArrowException):
        return {}
    raw = keys.get(CASE_KEY.encode())
    if raw is None:
        return {}
    try:
        value = json.loads(raw)
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def save_frame(
    frame: pd.DataFrame, path: str | Path, metadata: Mapping[str, Any] | None = None
) -> Path:
    """Write a data file as Parquet (with field metadata and `metadata`) or CSV, by extension.

    Written to a temporary name and renamed, creating the directory; OutputError on an
    unknown extension or an OSError.
    """
    path = Path(path)
    fmt = output_format(path, Kind.data)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "parquet":
            pq.write_table(arrow_table(frame, metadata), tmp)
        else:
            frame.to_csv(tmp, index=False)
        os.replace(tmp, path)
    except OSError as error:
        raise OutputError(f"{path}: cannot write ({error})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return path

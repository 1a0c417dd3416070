"""Output files: every --out takes its format from its extension (or refuses it), and the
Parquet files carry what a reader needs: each column's unit and description, a trajectory's case.

Specification: issue 16 ("Wrong output, silently"; "Looking into results": the Parquet field
metadata and the trajectory's parameters). Each check reads the written file back and tests its
real format (Parquet magic bytes, a CSV that parses, a Markdown or LaTeX table), not its name.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import TINY, invoke

from impulse_sweep import figures, params
from impulse_sweep.core.layout import METRIC_NAMES, TRAJECTORY_COLUMNS
from impulse_sweep.errors import OutputError
from impulse_sweep.outputs import CASE_KEY, COLUMNS_KEY, EXTENSIONS, Kind, output_format

PARQUET_MAGIC = b"PAR1"






def is_parquet(path: Path) -> bool:
    data = path.read_bytes()
    return data[:4] == PARQUET_MAGIC and data[-4:] == PARQUET_MAGIC


def is_markdown_table(text: str) -> bool:
    lines = text.splitlines()
    return (
        len(lines) >= 3
        and all(line.startswith("|") and line.endswith("|") for line in lines)
        and set(lines[1]) <= set("|:-")
        and len({line.count("|") for line in lines}) == 1
    )


# --- every --out by its extension ----------------------------------------------------------


def test_table_out_writes_the_format_of_its_extension(tiny, tmp_path):
    results = tiny[1]
    csv = tmp_path / "t2.csv"
    assert invoke("table", results, "--out", csv).exit_code == 0
    assert not csv.read_bytes().startswith(b"|")
    frame = pd.read_csv(csv)
    assert frame["paper case"].tolist() == ["1*", "3*", "4*"]
    assert "peak x (m)" in frame.columns

    md = tmp_path / "t2.md"
    assert invoke("table", results, "--out", md, "--all").exit_code == 0
    assert is_markdown_table(md.read_text()) and len(md.read_text().splitlines()) == 2 + 6

    tex = tmp_path / "t2.tex"
    assert invoke("table", results, "--out", tex).exit_code == 0
    text = tex.read_text()
    assert text.startswith("\\begin{tabular}") and text.rstrip().endswith("\\end{tabular}")
    # What is printed follows --out too, unless --format says otherwise ...
    printed = invoke("table", results, "--out", tmp_path / "again.csv")
    assert printed.stdout == csv.read_text()
    assert invoke("table", results, "--format", "tex").stdout == text  # tex names latex
    # ... and the two may not disagree.
    clash = invoke("table", results, "--format", "md", "--out", tmp_path / "x.csv")
    assert clash.exit_code == 2 and "--format 'md'" in clash.output
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize(
    ("command", "name", "allowed"),
    [
        ("table", "t2.xlsx", ".md, .csv, .tex"),
        ("table", "t2", ".md, .csv, .tex"),
        ("simulate", "traj.txt", ".parquet, .csv"),
        ("contour", "c.jpg", ".png, .svg, .pdf"),
        ("plot", "p.gif", ".png, .svg, .pdf"),
    ],
)
def test_an_unknown_extension_is_refused_with_exit_2_and_nothing_written(
    tiny, tmp_path, command, name, allowed
):
    source = tiny[0] if command in ("simulate", "plot") else tiny[1]
    out = tmp_path / name
    result = invoke(command, source, "--out", out)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert f"--out {out}: unsupported" in result.output
    assert f"allowed extensions: {allowed}" in result.output
    assert list(tmp_path.iterdir()) == []


def test_simulate_out_writes_parquet_or_csv_by_its_extension(tiny, tmp_path):
    config = tiny[0]
    parquet, csv = tmp_path / "traj.parquet", tmp_path / "traj.csv"
    assert invoke("simulate", config, "--case", "2", "--out", parquet).exit_code == 0
    assert invoke("simulate", config, "--case", "2", "--out", csv).exit_code == 0
    assert is_parquet(parquet)
    assert not csv.read_bytes().startswith(PARQUET_MAGIC)
    from_csv = pd.read_csv(csv)
    from_parquet = pd.read_parquet(parquet)
    assert list(from_csv.columns) == list(TRAJECTORY_COLUMNS) == list(from_parquet.columns)
    pd.testing.assert_frame_equal(from_csv, from_parquet, check_exact=False, rtol=1e-15)
    # Both draw: `plot` reads either.
    for path in (parquet, csv):
        result = invoke("plot", path, "--what", "x", "--out", tmp_path / f"{path.suffix[1:]}.png")
        assert result.exit_code == 0, result.output


def test_one_helper_names_the_argument_and_the_allowed_extensions():
    for kind, formats in EXTENSIONS.items():
        for suffix, fmt in formats.items():
            assert output_format(f"a/b{suffix.upper()}", kind) == fmt  # case aside
        with pytest.raises(OutputError, match=rf"^where x\.nope: unsupported {kind.value}"):
            output_format("x.nope", kind, "where")
    assert output_format("t.tex", Kind.table) == "latex"


# --- what the Parquet files carry ----------------------------------------------------------


def test_cases_parquet_carries_each_columns_unit_and_description(tiny):
    path = tiny[1] / "cases.parquet"
    schema = pq.read_schema(path)
    meta = {f.name: f.metadata or {} for f in schema}
    for name, field in meta.items():
        assert field.get(b"description"), f"{name} has no description"
        assert b"unit" in field, name
    assert meta["peak_err_x"][b"unit"] == b"m"
    assert meta["peak_err_phi"][b"unit"] == b"rad"
    assert meta["correction_impulse2"][b"unit"] == b"N m s"
    assert meta["impulse_ratio"][b"unit"] == b""
    assert meta["K1"][b"unit"] == meta["damping_K"][b"unit"] == b"1/s"  # swept and resolved
    assert b"swept axis damping.K" in meta["damping_K"][b"description"]
    assert meta["sampling_time"][b"description"] == params.BY_PATH[
        "simulation.sampling_time"
    ].description.encode()
    assert meta["C2"][b"unit"] == b"N m s/rad"
    for name in METRIC_NAMES:
        assert meta[name][b"description"].decode() == params.METRICS[name][1]
    # Tools that do not read Arrow field metadata find the same at the file level.
    columns = json.loads(schema.metadata[COLUMNS_KEY.encode()])
    assert columns["peak_err_x"] == {"unit": "m", "description": params.METRICS["peak_err_x"][1]}
    assert set(columns) == set(schema.names)


def test_polars_and_duckdb_users_see_the_units(tiny):
    import duckdb
    import polars as pl

    path = tiny[1] / "cases.parquet"
    kv = dict(
        duckdb.connect()
        .execute(f"SELECT key, value FROM parquet_kv_metadata('{path}')")
        .fetchall()
    )
    columns = json.loads(kv[COLUMNS_KEY.encode()])
    assert columns["damping_K"]["unit"] == "1/s"
    assert json.loads(pl.read_parquet_metadata(path)[COLUMNS_KEY])["K3"]["unit"] == "1/s"


def test_a_resumed_run_carries_the_units_too(tmp_path):
    from impulse_sweep import load_space, runner

    config = tmp_path / "c.yaml"
    config.write_text(TINY)
    space = load_space(config)
    calls = []

    def stop_after_two(done, total):
        calls.append(done)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        runner.run(space, tmp_path / "out", jobs=1, chunk_size=2, progress=stop_after_two)
    runner.run(space, tmp_path / "out", jobs=1, chunk_size=4)  # merged in memory
    field = pq.read_schema(tmp_path / "out" / "cases.parquet").field("peak_err_y")
    assert field.metadata[b"unit"] == b"m"


def test_a_trajectory_carries_its_case_and_plot_titles_it_with_them(tiny, tmp_path):
    config = tiny[0]
    traj = tmp_path / "traj.parquet"
    result = invoke("simulate", config, "--case", "3", "--set", "payload.force=5", "--out", traj)
    assert result.exit_code == 0, result.output
    case = json.loads(pq.read_schema(traj).metadata[CASE_KEY.encode()])
    assert case["name"] == "tiny" and case["case"] == 3
    assert case["parameters"] == {
        "damping.K": 0.9, "simulation.sampling_time": 0.01, "payload.force": 5,
    }  # fmt: skip
    assert case["resolved"]["payload_force"] == 5.0 and case["resolved"]["K2"] == 0.9
    title = "tiny, case 3: damping.K = 0.9 1/s, simulation.sampling_time = 0.01 s, " \
        "payload.force = 5 N"  # fmt: skip
    assert case["title"] == title
    field = pq.read_schema(traj).field("qd2")
    assert (field.metadata[b"unit"], field.metadata[b"description"]) == (b"rad/s", b"joint 2 rate")

    drawn = invoke("plot", traj, "--what", "joint3", "--out", tmp_path / "j3.png")
    assert drawn.exit_code == 0, drawn.output
    _, figure = figures.trajectory_figure(traj, what="joint3")
    assert figure.axes[0].get_title() == title  # not the file name
    _, figure = figures.trajectory_figure(traj, what="joints")  # three panels: a suptitle
    assert figure.get_suptitle() == title
    # A CSV trajectory has no metadata: its file name.
    csv = tmp_path / "traj.csv"
    assert invoke("simulate", config, "--out", csv).exit_code == 0
    _, figure = figures.trajectory_figure(csv, what="x")
    assert figure.axes[0].get_title() == "traj.csv"


def test_simulate_prints_metrics_with_units_and_where_the_trajectory_went(tiny, tmp_path):
    traj = tmp_path / "sub" / "traj.parquet"
    result = invoke("simulate", tiny[0], "--case", "1", "--out", traj)
    assert result.exit_code == 0, result.output
    lines = {line.split()[0]: line.split()[1:] for line in result.stdout.splitlines()[1:]}
    assert lines["peak_err_x"][1] == "m" and lines["rms_err_phi"][1] == "rad"
    assert lines["correction_impulse"][1:] == ["N", "m", "s"]
    assert len(lines["impulse_ratio"]) == 1  # dimensionless
    frame = pd.read_parquet(traj)
    assert f"trajectory: {traj} ({len(frame)} samples" in result.stdout
    quiet = invoke("simulate", tiny[0], "--json", "--out", tmp_path / "t.csv")
    assert json.loads(quiet.stdout)["status"] == "ok"  # stdout stays one JSON object
    assert f"trajectory: {tmp_path / 't.csv'}" in quiet.stderr
    assert pd.read_csv(io.StringIO((tmp_path / "t.csv").read_text())).shape[1] == len(
        TRAJECTORY_COLUMNS
    )


def test_the_registry_describes_every_column_and_docs_results_md_lists_them():
    from impulse_sweep.runner import PARAMETER_COLUMNS

    assert list(params.METRICS) == list(METRIC_NAMES)
    assert list(params.SIGNALS) == list(TRAJECTORY_COLUMNS)
    for column in (*PARAMETER_COLUMNS, "damping_K", "simulation_sampling_time", "arm_mass3"):
        assert params.column_info(column) is not None, column
    text = (Path(__file__).resolve().parents[1] / "docs" / "results.md").read_text()
    for table in (params.METRICS, params.BOOKKEEPING):
        for name, (unit, description) in table.items():
            assert f"| `{name}` | {unit or '-'} | {description} |" in text, name

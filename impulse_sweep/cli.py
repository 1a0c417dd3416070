"""The `impulse-sweep` command: a thin layer over the library (config -> cases -> run -> figures).

Every bad input exits with code 2 and a one-paragraph message naming the file and field,
without a traceback (unless --debug); a run whose cases errored exits with 1. The library's
messages name a bad argument by its parameter ("where 'x=1': ..."); the command shows it as its
option ("--where 'x=1': ...").
"""

from __future__ import annotations

import functools
import json
import math
import shlex
import sys
import time
import typing
from pathlib import Path
from typing import Annotated

import typer

from .api import load_space
from .cases import MAX_CASES
from .errors import ConfigError, InputError, OutputError, RunError
from .runner import Backend

app = typer.Typer(
    no_args_is_help=True,
    rich_markup_mode=None,  # help texts hold literal [brackets]
    pretty_exceptions_enable=False,
    add_completion=False,
    help="Parametric sweeps of impulse-based joint control for a planar 3R arm (C. Yang).",
)
_state = {"debug": False}

ConfigPath = Annotated[Path, typer.Argument(help="A YAML sweep config, e.g. configs/paper.yaml.")]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set", metavar="PATH=VALUE", help="Override a config field (YAML value); repeatable."
    ),
]
MaxCases = Annotated[int, typer.Option(help="Refuse sweeps larger than this.", min=1)]


@app.callback()
def main(
    debug: Annotated[bool, typer.Option(help="Show Python tracebacks on errors.")] = False,
) -> None:
    _state["debug"] = debug


def _options(command) -> dict[str, str]:
    """The options of a command by parameter name: {'where': '--where', 'format': '--format'}."""
    options = {}
    for name, hint in typing.get_type_hints(command, include_extras=True).items():
        for info in getattr(hint, "__metadata__", ()):
            if isinstance(info, typer.models.OptionInfo):
                decls = [info.default, *info.param_decls]
                flags = [d for d in decls if isinstance(d, str) and d.startswith("--")]
                options[name.rstrip("_")] = flags[0] if flags else "--" + name.replace("_", "-")
    return options


def _message(error: Exception, command) -> str:
    """The error's message, a leading parameter name ('where ...') shown as its option."""
    text = str(error)
    name, space, rest = text.partition(" ")
    flag = _options(command).get(name) if space else None
    return f"{flag} {rest}" if flag else text


def handles_errors(command):
    """Turn library errors into a message and exit code 2 (a traceback only with --debug)."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except (InputError, RunError, OutputError) as error:
            if _state["debug"]:
                raise
            typer.echo(f"error: {_message(error, command)}", err=True)
            raise typer.Exit(code=2) from None

    return wrapper


def command(example: str):
    """Register a command: its errors handled, one example at the end of its --help."""

    def register(function):
        return app.command(epilog=f"Example: {example}")(handles_errors(function))

    return register


@command("impulse-sweep validate configs/paper.yaml --set simulation.sampling_time=0.01")
def validate(config: ConfigPath, set_: SetOption = None, max_cases: MaxCases = MAX_CASES) -> None:
    """Check a config and print its number of cases, without running anything."""
    space = load_space(config, set_ or [], max_cases)
    typer.echo(f"{config}: ok, {space.n_cases} cases")


@command("impulse-sweep run configs/paper.yaml -j 2")
def run(
    config: ConfigPath,
    out: Annotated[
        Path | None, typer.Option(help="Results directory [default: results/<name>].")
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", "-j", min=1, help="Worker processes [default: all cores]."),
    ] = None,
    backend: Annotated[
        Backend, typer.Option(help="loky (this machine) or dask (a cluster).")
    ] = Backend.loky,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, e.g. tcp://host:8786.")
    ] = None,
    chunk_size: Annotated[
        int | None, typer.Option(min=1, help="Cases per task [default: automatic].")
    ] = None,
    dry_run: Annotated[
        bool, typer.Option(help="Print the case count and the first cases; write nothing.")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option(help="Replace results of another config in --out.")
    ] = False,
    set_: SetOption = None,
    max_cases: MaxCases = MAX_CASES,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")] = False,
) -> None:
    """Run a sweep into one Parquet dataset (resumes an interrupted run of the same config)."""
    from . import runner

    if scheduler and backend != "dask":
        raise ConfigError("--scheduler needs --backend dask")
    space = load_space(config, set_ or [], max_cases)
    out = out or Path("results") / space.config.name
    if dry_run:
        typer.echo(f"{config}: {space.n_cases} cases (dry run, nothing written)")
        typer.echo(space.table(0, 10)[["case_id", *space.swept_columns]].to_string(index=False))
        return
    command = shlex.join(["impulse-sweep", *sys.argv[1:]])
    with _progress(quiet) as progress:
        try:
            summary = runner.run(
                space, out, jobs=jobs, backend=backend, scheduler=scheduler,
                chunk_size=chunk_size, overwrite=overwrite, progress=progress, command=command,
            )  # fmt: skip
        except KeyboardInterrupt:
            typer.echo(
                f"\ninterrupted; finished chunks are kept. Resume with:\n  {command}", err=True
            )
            raise typer.Exit(code=130) from None
    if not quiet:
        counts = ", ".join(f"{v} {k}" for k, v in summary.counts.items())
        resumed = summary.n_cases - summary.computed
        note = f" ({resumed} resumed)" if resumed else ""
        typer.echo(
            f"{summary.out_dir / 'cases.parquet'}: {summary.n_cases} cases{note}: {counts}",
            err=True,
        )
    if summary.errored:
        raise typer.Exit(code=1)


class _progress:
    """A live bar on a terminal, plain log lines otherwise, nothing with --quiet."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.bar = None
        self.last = 0.0
        self.start = time.monotonic()

    def __enter__(self):
        if self.quiet:
            return None
        if sys.stderr.isatty():
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeRemainingColumn,
            )  # fmt: skip

            self.bar = Progress(
                TextColumn("cases"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
                TextColumn("{task.fields[rate]}"), TimeRemainingColumn(), transient=True,
            )  # fmt: skip
            self.bar.__enter__()
            self.task = self.bar.add_task("run", total=None, rate="")
        return self.update

    def update(self, done: int, total: int) -> None:
        elapsed = max(time.monotonic() - self.start, 1e-9)
        rate = f"{done / elapsed:,.0f} cases/s"
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total, rate=rate)
        elif done == total or time.monotonic() - self.last > 2.0:
            self.last = time.monotonic()
            typer.echo(
                f"[run] {done}/{total} cases ({100 * done / max(total, 1):.0f}%), {rate}", err=True
            )

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False


@command("impulse-sweep simulate configs/paper.yaml --case 3 --out traj.parquet")
def simulate(
    config: ConfigPath,
    case: Annotated[int, typer.Option(help="Case number of the sweep [default: 0].")] = 0,
    set_: SetOption = None,
    out: Annotated[
        Path | None, typer.Option(help="Write the trajectory to this Parquet file.")
    ] = None,
    json_: Annotated[
        bool, typer.Option("--json", help="Print the metrics as one JSON object.")
    ] = False,
) -> None:
    """Run one case and print its metrics (and write its trajectory with --out)."""
    from .api import load_case
    from .runner import write_parquet
    from .simulate import simulate_case

    result = simulate_case(load_case(config, case, set_ or []))
    if out is not None:
        try:
            write_parquet(result.trajectory, out)
        except OSError as error:
            raise RunError(f"--out {out}: cannot write ({error})") from None
    if json_:
        metrics = {k: v if math.isfinite(v) else None for k, v in result.metrics.items()}
        typer.echo(json.dumps({"case_id": case, "status": result.status, **metrics}))  # NaN: null
        return
    typer.echo(f"case {case} of {config}: {result.status}")
    for name, value in result.metrics.items():
        typer.echo(f"  {name:<22} {value:.6g}")


# --- Reading results (impulse_sweep.results, impulse_sweep.figures) --------------------------
ResultsDir = Annotated[
    Path,
    typer.Argument(help="A results directory of `impulse-sweep run` (or a cases .parquet)."),
]
WhereOption = Annotated[
    list[str] | None,
    typer.Option(
        "--where",
        metavar="COL=VALUE",
        help="Keep cases where a column (or config path) equals VALUE (YAML; floats by "
        "np.isclose); repeatable.",
    ),
]
FigureOut = Annotated[Path | None, typer.Option("--out", help="Figure file: .png, .svg or .pdf.")]
XAxis = Annotated[str | None, typer.Option("--x", help="Column or config path; default damping.K")]
YAxis = Annotated[
    str | None, typer.Option("--y", help="Column or config path; default the sampling time.")
]


@command("impulse-sweep contour results/paper --metric peak_err_x")
def contour(
    results_dir: ResultsDir,
    metric: Annotated[
        str | None, typer.Option(help="A numeric column (default: correction_impulse1..3).")
    ] = None,
    x: XAxis = None,
    y: YAxis = None,
    where: WhereOption = None,
    per_joint: Annotated[bool, typer.Option(help="One file per joint, not 3 panels.")] = False,
    out: FigureOut = None,
) -> None:
    """Contours of a metric over K and sampling time (Figs. 13-15) into RESULTS_DIR/figures/."""
    from .figures import contour_figures, save_figure
    from .results import load_results

    figures = contour_figures(load_results(results_dir), metric=metric, x=x, y=y,
                              where=where or [], per_joint=per_joint, out=out)  # fmt: skip
    for path, figure in figures.items():
        typer.echo(save_figure(figure, path))


@command("impulse-sweep table results/paper --format md")
def table(
    results_dir: ResultsDir,
    where: WhereOption = None,
    all_: Annotated[bool, typer.Option("--all", help="Every case (or --where match).")] = False,
    format_: Annotated[str, typer.Option("--format", help="md, csv or latex.")] = "md",
    out: Annotated[Path | None, typer.Option(help="Also write the table here.")] = None,
) -> None:
    """The paper's Table 2: peak errors, correction impulse and its ratio to the total."""
    from .figures import format_table, save_text, table2, table_format
    from .results import load_results

    fmt = table_format(format_)  # a bad format before reading anything
    table = table2(load_results(results_dir), where=where or [], all_rows=all_)
    text = format_table(table.frame, fmt)
    if out is not None:
        save_text(text, out)
    for note in table.notes:
        typer.echo(f"note: {note}", err=True)
    typer.echo(text, nl=False)


@command("impulse-sweep plot configs/paper.yaml --what x --compare payload.force=0")
def plot(
    source: Annotated[Path, typer.Argument(help="A config, or a trajectory of simulate --out.")],
    case: Annotated[int | None, typer.Option(help="Case of the sweep (default: 0).")] = None,
    set_: SetOption = None,
    what: Annotated[
        str, typer.Option(help="joint3, x, y, phi, error, error_x, error_y or error_phi.")
    ] = "x",
    compare: Annotated[
        list[str] | None,
        typer.Option(metavar="PATH=VALUE", help="Overlay the case with this --set; repeatable."),
    ] = None,
    out: FigureOut = None,
) -> None:
    """Trajectory of one case against time, with overlays (Figs. 2-12)."""
    from .figures import save_figure, trajectory_figure

    path, figure = trajectory_figure(source, what=what, case=case, sets=set_ or [],
                                     compare=compare or [], out=out)  # fmt: skip
    typer.echo(save_figure(figure, path))


@command("impulse-sweep compare results/paper-variants")
def compare(
    results_dir: ResultsDir,
    top: Annotated[int, typer.Option(min=1, help="How many variants to print.")] = 10,
    format_: Annotated[str, typer.Option("--format", help="md, csv or latex.")] = "md",
) -> None:
    """Rank a sweep's variants by their distance to the paper's Table 2 (closest first)."""
    from .figures import format_table, table_format
    from .paper import rank_variants
    from .results import load_results

    fmt = table_format(format_)
    ranked = rank_variants(load_results(results_dir)).head(top)
    cases = ranked["case_ids"].map(lambda ids: " ".join(map(str, ids)))
    typer.echo(format_table(ranked.drop(columns="case_ids").assign(cases=cases), fmt), nl=False)


@command(
    "impulse-sweep sensitivity configs/uncertainty.yaml --metric peak_err_x --plot sobol.png"
)
def sensitivity(
    config: ConfigPath,
    metric: Annotated[str, typer.Option(help="The metric, e.g. peak_err_x.")],
    n: Annotated[int, typer.Option(help="Base samples, a power of 2: n (d + 2) cases.")] = 1024,
    out: Annotated[
        Path | None, typer.Option(help="Write the indices to a .csv or .parquet file.")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="Bar chart: a .png, .svg or .pdf.")] = None,
    set_: SetOption = None,
) -> None:
    """First-order and total Sobol indices of a metric to each sampled parameter.

    Over the distributions of the config's sweep.sample.params, at its base case (the grid's
    axes are not varied); 95 % bootstrap confidence intervals.
    """
    from .figures import check_figure_path, new_figure, plot_sensitivity, save_figure
    from .figures.common import check_table_path, save_table
    from .sensitivity import sobol_sensitivity

    check_table_path(out, "out")
    check_figure_path(plot, "plot")
    result = sobol_sensitivity(load_space(config, set_ or []), metric, n)
    typer.echo(
        f"{metric}: Sobol indices over {len(result.cases)} cases (n = {n}), "
        "95 % bootstrap intervals"
    )
    typer.echo(result.indices.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    if out is not None:
        typer.echo(save_table(result.indices, out))
    if plot is not None:
        figure = new_figure((6.4, 1.2 + 0.5 * len(result.indices)))
        plot_sensitivity(result.indices, metric, ax=figure.add_subplot())
        typer.echo(save_figure(figure, plot))


@command("impulse-sweep optimize configs/paper-fit.yaml --json")
def optimize(
    config: ConfigPath,
    out: Annotated[
        Path | None, typer.Option(help="Results directory [default: results/<name>].")
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", "-j", min=1, help="Threads per generation [default: all cores]."),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option(help="Replace the results of another search in --out.")
    ] = False,
    set_: SetOption = None,
    json_: Annotated[
        bool, typer.Option("--json", help="Print the best candidate as one JSON object.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")] = False,
) -> None:
    """Search the config's optimize.variables for the best design, a generation at a time.

    de (one objective) or nsga2 (several: a Pareto front), every candidate on every case of the
    config's sweep; writes evaluations.parquet, cases.parquet, best.json or front.parquet and
    convergence.png. A killed search continues when the same command is run again. Exit 1
    when no candidate is feasible (the least infeasible is reported).
    """
    from .optimize import optimize as search

    space = load_space(config, set_ or [])
    if space.config.optimize is None:
        raise ConfigError(f"{config}: optimize: the config has no optimize section")
    out = out or Path("results") / space.config.name
    command = shlex.join(["impulse-sweep", *sys.argv[1:]])
    with _progress(quiet) as bar:
        def progress(generation: int, used: int, budget: int, best: float | None) -> None:
            if bar is not None and sys.stderr.isatty():  # the bar, once per generation
                bar(used, budget)
            elif bar is not None:
                shown = "none feasible yet" if best is None else f"best {best:.6g}"
                typer.echo(f"[optimize] generation {generation}: {used}/{budget} cases, {shown}",
                           err=True)  # fmt: skip

        try:
            result = search(
                space, out, jobs=jobs, overwrite=overwrite, progress=progress, command=command,
                config_path=str(config),
            )  # fmt: skip
        except KeyboardInterrupt:
            typer.echo(
                f"\ninterrupted; finished generations are kept. Resume with:\n  {command}",
                err=True,
            )
            raise typer.Exit(code=130) from None
    best = result.best
    if json_:
        keys = ("feasible", "objective", "variables", "metrics", "evaluated_cases")
        shown = {k: best[k] for k in keys}
        if result.front is not None:  # several objectives: the front, best first by the first
            keep = ("objective", "variables", "metrics", "candidate")
            shown["front"] = [{k: row[k] for k in keep} for row in result.front_rows]
        typer.echo(json.dumps(shown))
    elif not quiet:
        label = "best" if result.feasible else "no feasible candidate; least infeasible"
        typer.echo(f"{label} (candidate {best['candidate']}, generation {best['generation']}):")
        typer.echo(f"  {best['minimize']} = {best['objective']}")
        if not result.feasible:
            typer.echo(f"  status {best['status']}, violation {best['violation']}")
        for path, value in best["variables"].items():
            typer.echo(f"  {path} = {value!r}")
        typer.echo(f"  reproduce: {best['command']}")
    if not quiet:
        resumed = result.evaluated_cases - result.simulated_now
        note = f" ({resumed} archived)" if resumed else ""
        typer.echo(
            f"{result.out_dir}: {result.evaluated_cases} cases{note}, "
            f"{result.generations} generations, {len(result.evaluations)} candidates",
            err=True,
        )
    if not result.feasible:
        if not json_:
            typer.echo("error: no candidate is feasible", err=True)
        raise typer.Exit(code=1)


if __name__ == "__main__":
    app()

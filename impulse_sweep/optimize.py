"""`impulse-sweep optimize`: search a config's design space, a whole population at a time.

The config's `optimize` section (`config.Optimize`) names the variables (leaf paths, each
``[low, high]`` or ``{choice: [...]}``), the metric or metrics to minimize, constraints in the
``COLUMN OP NUMBER`` form of `results.select`, the `stat` that aggregates a candidate's metrics
over its scenarios, the method, the budget (simulated cases, at most) and the seed. A candidate
is the config with its variables set; its scenarios are the cases of the config's sweep (grid,
zip and samples: a robust design), or the base case alone without one.

**A generation is one table of cases.** The candidates a solver asks for at once, on every
scenario, become one `CaseSource` (`Population`) that the runner's `run_chunk` and the engine
evaluate, split over threads (the kernels release the GIL; a case's bits do not depend on its
block). Its cases are written to ``parts/`` before the solver sees the results.

- ``de``: `scipy.optimize.differential_evolution` with ``vectorized=True``,
  ``updating='deferred'``, ``polish=False``, ``integrality`` for the choices and ``rng=seed``,
  from a Latin hypercube of `population` candidates. The constraints are one vector
  `NonlinearConstraint` whose value is each constraint's violation (0 when met). scipy
  evaluates the constraints of a whole trial population first and the objective of its
  feasible members after: both are answered from one batch evaluation, cached by candidate.
  Two of scipy's calls pass a single candidate as a 1-D x: the shape probe when it wraps the
  constraint (the first member, before anything is evaluated; answered with zeros, never
  simulated) and the final check of the best member (archived by then).
- ``nsga2``: pymoo's NSGA-II on a vectorized `Problem` (the whole population per call), the
  choices rounded by a repair; two or more objectives. The front is taken from the archive
  (every feasible candidate ever evaluated, non-dominated), not from pymoo's result, whose
  ``X`` is None when nothing was feasible.

**Feasible** means every scenario ok (none diverged or errored), finite objectives, and every
constraint met. A candidate that diverges or errors is recorded and infeasible: its objective is
+inf and its first constraint, ``violation_ok`` (the fraction of its scenarios not ok), is
above 0; the solvers see it as infeasible, never as NaN. A candidate whose cases break a
cross-field rule (a centroid beyond its link, an unreachable path) is recorded with status error
and the rule as its message; the search goes on.

**Resume.** Nothing of a solver is pickled. A rerun replays the search from its seed, and every
candidate already archived (``parts/``, ``cases.parquet``) is answered from the archive, so it
simulates only what the archive lacks and ends with the bits of an uninterrupted run. The
budget is not part of the search's identity: rerunning with a larger one extends the search.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from enum import StrEnum
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from . import config as cfg
from . import outputs, params, runner
from .cases import CaseSpace, check_table, flatten, label_column, pack, plain_value, resolve
from .core import layout
from .errors import ConfigError, RunError
from .paper import METRICS as TABLE2_METRICS
from .paper import PAPER_K, PAPER_SAMPLING_TIME, paper_case_masks, table2_distance
from .results import aggregate, parse_constraint

EVALUATIONS_FILE = "evaluations.parquet"
BEST_FILE = "best.json"
FRONT_FILE = "front.parquet"
CONVERGENCE_FILE = "convergence.png"
PART_PREFIX = "part-gen"  # parts/part-gen000012.parquet: generation 12's cases (runner.merge)
BIG = 1e300  # what a solver sees for +inf (an infeasible candidate's objective, violation)
DE_POPULATION_PER_VARIABLE = 15  # scipy's default popsize
NSGA2_POPULATION = 100  # pymoo's default pop_size
MIN_THREAD_CASES = 64  # fewer cases per thread cost more to split than they save
Kernel = runner.Kernel


class Method(StrEnum):
    """The solver: auto picks de for one objective and nsga2 for several."""

    auto = "auto"
    de = "de"
    nsga2 = "nsga2"


class _Exhausted(Exception):
    """The next generation does not fit in the budget: the search ends here."""


@dataclass(frozen=True)
class Variable:
    """One variable of the search: a continuous interval or a choice of values.

    path : the leaf path (a component path, or a vector that broadcasts one number).
    low, high : the interval; for a choice the option indices 0 .. k - 1.
    options : the choice's values as written (None for an interval).
    columns : the flat case-table columns the path sets.
    option_fields : per option, the flat columns' values it sets (validated once).
    """

    path: str
    low: float
    high: float
    options: tuple | None
    columns: tuple[str, ...]
    option_fields: tuple[dict, ...] = ()

    @property
    def label(self) -> str:
        return label_column(self.path)

    @property
    def is_choice(self) -> bool:
        return self.options is not None

    def value(self, part: float | int) -> Any:
        """The value set for a key part: the float, or the option chosen."""
        return self.options[int(part)] if self.is_choice else float(part)


@dataclass
class SearchResult:
    """What `optimize` found and wrote (every file in `out_dir`)."""

    out_dir: Path
    feasible: bool  # a feasible candidate was found
    best: dict  # best.json's content: the best, or the least infeasible, candidate
    evaluations: pd.DataFrame  # one row per candidate (evaluations.parquet)
    front: pd.DataFrame | None  # the Pareto front (several objectives), else None
    evaluated_cases: int  # cases simulated for this search, archived ones included
    simulated_now: int  # cases this invocation simulated
    generations: int
    counts: dict[str, int] = field(default_factory=dict)
    front_rows: list[dict] = field(default_factory=list)  # `describe` of each front point


# --- the problem: variables, scenarios, objectives and constraints ---------------------------


class Problem:
    """A config's optimize section resolved against its scenarios, checked once.

    space : the checked case space of the config; its cases are the scenarios.

    Raises ConfigError naming the field: a variable the sweep also sets, a choice value or
    bound the leaf refuses, sampling_time with a varying t_end, table2_distance without
    Table 2's four cases, a budget below one generation.
    """

    def __init__(self, space: CaseSpace):
        opt = space.config.optimize
        if opt is None:
            raise ConfigError(f"{space.source}: optimize: the config has no optimize section")
        self.space, self.config, self.source = space, space.config, space.source
        self.settings = opt
        self.objectives = opt.objectives
        self.constraints = [parse_constraint(text) for text in opt.subject_to]
        self.stat = opt.stat
        self.seed = opt.seed
        self.budget = opt.budget
        self.method = Method(opt.method)
        if self.method is Method.auto:
            self.method = Method.de if len(self.objectives) == 1 else Method.nsga2
        self.n_scenarios = space.n_cases
        raw = self.config.model_dump(mode="json", exclude={"sweep", "optimize"})
        self.variables = [self._variable(raw, p, s) for p, s in opt.variables.items()]
        d = len(self.variables)
        default = DE_POPULATION_PER_VARIABLE * d if self.method is Method.de else NSGA2_POPULATION
        self.population = opt.population or max(default, 5)
        generation = self.population * self.n_scenarios
        if self.budget < generation:
            raise ConfigError(
                f"{self.source}: optimize.budget: {self.budget:,} cases is less than one "
                f"generation ({self.population} candidates x {self.n_scenarios} scenarios = "
                f"{generation:,} cases)"
            )
        self._refuse_overlaps()
        resolved = space.cases(np.arange(self.n_scenarios))
        columns = {c for v in self.variables for c in v.columns}
        # Variables that feed no derived default set over the resolved scenarios; others are
        # set before `resolve`, as a config sets them.
        self.fast = not columns & _DERIVATION_SOURCES
        self.scenarios = (
            resolved if self.fast else space.cases(np.arange(self.n_scenarios), resolved=False)
        )
        # Variables that no cross-field rule reads cannot make a checked scenario fail.
        self.checked = bool(columns - _UNCHECKED)
        self._t_end = self._sampling_time_rule(resolved)
        self.table2_rows = self._table2_rows(resolved)
        self.columns = [  # what cases.parquet holds beside run's columns
            *space.swept_columns, *(v.label for v in self.variables),
            "generation", "candidate", "scenario",
        ]  # fmt: skip

    # -- checks and variables --

    def _variable(self, raw: dict, path: str, spec: Any) -> Variable:
        where = f"{self.source}: optimize.variables.{path}"
        columns = params.columns_of(path)

        def fields(value: Any, label: str) -> dict:
            case = cfg.validate(cfg.with_value(self.config, raw, path, value, where), label)
            flat = flatten(case)
            return {c: flat[c] for c in columns}

        if isinstance(spec, cfg.Choice):
            options = tuple(spec.choice)
            found = tuple(
                fields(v, f"{where} (choice {v!r})") for v in options
            )  # fmt: skip
            return Variable(path, 0.0, float(len(options) - 1), options, columns, found)
        low, high = spec
        for bound in (low, high):  # the leaf's range and cross-field rules at both ends
            fields(bound, f"{where} (= {bound!r})")
        return Variable(path, float(low), float(high), None, columns)

    def _refuse_overlaps(self) -> None:
        owner = {c: p for p in self.space.varied for c in params.columns_of(p)}
        for v in self.variables:
            for column in v.columns:
                if column in owner:
                    raise ConfigError(
                        f"{self.source}: optimize.variables.{v.path}: the sweep also sets it "
                        f"({owner[column]}); a variable cannot also be a scenario"
                    )

    def _sampling_time_rule(self, resolved: pd.DataFrame) -> float | None:
        """t_end of every scenario when simulation.sampling_time is a variable, else None."""
        if not any(v.path == "simulation.sampling_time" for v in self.variables):
            return None
        if any(v.path in ("simulation.t_end", "trajectory.duration") for v in self.variables):
            raise ConfigError(
                f"{self.source}: optimize.variables.simulation.sampling_time: is rounded to "
                "t_end / round(t_end / Ts), so t_end (and the duration) cannot be variables too"
            )
        t_end = resolved["t_end"].to_numpy(float)
        if not np.all(t_end == t_end[0]):
            raise ConfigError(
                f"{self.source}: optimize.variables.simulation.sampling_time: the scenarios' "
                "t_end differ; Ts is rounded to one t_end / round(t_end / Ts)"
            )
        return float(t_end[0])

    def _table2_rows(self, resolved: pd.DataFrame) -> np.ndarray | None:
        """The scenarios of Table 2's rows K = 0, 0.1, 0.9, 1.9 at Ts = 5 ms, if it is used."""
        named = [*self.objectives, *(c.column for c in self.constraints)]
        if cfg.TABLE2_DISTANCE not in named:
            return None
        where = f"{self.source}: optimize: {cfg.TABLE2_DISTANCE}"
        for v in self.variables:
            if set(v.columns) & {"sampling_time", "K1", "K2", "K3", "C1", "C2", "C3"}:
                raise ConfigError(
                    f"{where}: compares Table 2's rows (K, Ts = 5 ms); {v.path} cannot be a "
                    "variable with it"
                )
        rows = []
        for k, mask in zip(PAPER_K, paper_case_masks(resolved), strict=True):
            hit = np.flatnonzero(mask)
            if len(hit) != 1:
                raise ConfigError(
                    f"{where}: needs the sweep to hold each of Table 2's cases (K = 0, 0.1, 0.9, "
                    f"1.9 at Ts = {PAPER_SAMPLING_TIME:g} s) once; K = {k:g} is there "
                    f"{len(hit)} times (e.g. sweep: {{grid: {{damping.K: [0, 0.1, 0.9, 1.9]}}}})"
                )
            rows.append(int(hit[0]))
        return np.array(rows)

    # -- candidates --

    def decode(self, x: np.ndarray) -> tuple:
        """A solver's vector as a candidate key: floats (Ts rounded), choices as indices."""
        key = []
        for v, value in zip(self.variables, np.asarray(x, dtype=float), strict=True):
            if v.is_choice:
                key.append(int(min(max(round(float(value)), 0), len(v.options) - 1)))
                continue
            value = min(max(float(value), v.low), v.high)
            if v.path == "simulation.sampling_time":
                value = self._t_end / max(1, round(self._t_end / value))
            key.append(value)
        return tuple(key)

    def key_of(self, values: Sequence[Any]) -> tuple:
        """The key of a candidate from its variables' values as set (read from the archive)."""
        key = []
        for v, value in zip(self.variables, values, strict=True):
            value = plain_value(value)
            if v.is_choice:
                matches = [i for i, option in enumerate(v.options) if _same(option, value)]
                if not matches:
                    raise RunError(f"archived value {value!r} of {v.path} is not a choice of it")
                key.append(matches[0])
            else:
                key.append(float(value))
        return tuple(key)

    def values(self, key: tuple) -> dict[str, Any]:
        """{path: value as set} of a candidate."""
        return {v.path: v.value(part) for v, part in zip(self.variables, key, strict=True)}

    def population_of(
        self, keys: Sequence[tuple], generation: int, first_candidate: int, first_case: int
    ) -> Population:
        """Every candidate of `keys` on every scenario: one table of cases, candidate-major."""
        n_c, n_s = len(keys), self.n_scenarios
        frame = self.scenarios.iloc[np.tile(np.arange(n_s), n_c)].reset_index(drop=True)
        frame = frame.rename(columns={"case_id": "scenario"})
        frame.insert(0, "case_id", np.arange(first_case, first_case + n_c * n_s, dtype=np.int64))
        frame["generation"] = np.int64(generation)
        candidate = np.arange(first_candidate, first_candidate + n_c, dtype=np.int64)
        frame["candidate"] = np.repeat(candidate, n_s)
        for j, v in enumerate(self.variables):
            parts = np.repeat(np.array([key[j] for key in keys]), n_s)
            if v.is_choice:
                for column in v.columns:
                    options = pd.Series([f[column] for f in v.option_fields])
                    frame[column] = options.to_numpy()[parts]
                labels = pd.Series(list(v.options), dtype=object).map(plain_value)
                frame[v.label] = _column(labels.to_numpy()[parts])
            else:
                for column in v.columns:
                    frame[column] = parts.astype(float)
                frame[v.label] = parts.astype(float)
        return Population(self, frame if self.fast else resolve(frame))

    # -- aggregation: a generation's cases -> one row per candidate --

    def records(self, cases: pd.DataFrame, cases_simulated: int) -> pd.DataFrame:
        """One evaluation row per candidate of some cases (sorted by case_id, all scenarios).

        The metrics are `stat` over the candidate's ok scenarios (results.select.aggregate);
        table2_distance over its Table 2 rows; objectives +inf unless every scenario is ok;
        violation_ok the fraction of scenarios not ok (1 when an objective is not finite),
        violation1.. the constraints' relative violations (inf where no value is known).
        """
        metrics = list(layout.METRIC_NAMES)
        n_s = self.n_scenarios
        first = np.arange(0, len(cases), n_s)  # candidate-major, every scenario
        candidate = cases["candidate"].to_numpy(np.int64)
        if not np.all(candidate.reshape(-1, n_s) == candidate[first, None]):
            raise RunError("an archived generation lacks some of its candidates' scenarios")
        stats, n_ok, n_diverged = self._stat(cases, metrics)
        out: dict[str, Any] = {"candidate": candidate[first]}
        out["generation"] = cases["generation"].to_numpy(np.int64)[first]
        for v in self.variables:
            out[v.label] = cases[v.label].to_numpy()[first]
        n_error = n_s - n_ok - n_diverged
        out["status"] = np.where(n_error > 0, "error", np.where(n_diverged > 0, "diverged", "ok"))
        out["n_ok"], out["n_diverged"], out["n_error"] = n_ok, n_diverged, n_error
        messages = cases["message"].to_numpy(object).reshape(-1, n_s)
        out["message"] = np.array([next((m for m in row if m), "") for row in messages], object)
        for j, m in enumerate(metrics):
            out[m] = stats[:, j]
        if self.table2_rows is not None:
            values = cases[list(TABLE2_METRICS)].to_numpy(float)
            values = values.reshape(len(first), n_s, len(TABLE2_METRICS))
            out[cfg.TABLE2_DISTANCE] = np.array(
                [table2_distance(v[self.table2_rows]) for v in values]
            )
        finite = np.ones(len(first), dtype=bool)
        for name in self.objectives:
            finite &= np.isfinite(out[name])
        ok = (n_ok == n_s) & finite
        for name in self.objectives:
            out[f"objective_{name}"] = np.where(ok, out[name], np.inf)
        out["violation_ok"] = np.where(finite, (n_s - n_ok) / n_s, 1.0)
        frame = pd.DataFrame(out)
        total = frame["violation_ok"].to_numpy(float).copy()
        met = ok.copy()
        extra: dict[str, Any] = {}
        for i, constraint in enumerate(self.constraints, start=1):
            excess = constraint.violation(frame).to_numpy(float)
            satisfied = constraint.satisfied(frame).to_numpy(bool)
            # On a strict bound the relative excess is 0 but the bound is not met.
            excess = np.where(~satisfied & (excess == 0), np.finfo(float).tiny, excess)
            excess = np.where(np.isnan(excess), np.inf, excess)
            extra[f"violation{i}"] = excess
            total = total + excess
            met &= satisfied
        extra["violation"] = total
        extra["feasible"] = met
        extra["cases_simulated"] = np.full(len(first), cases_simulated, dtype=np.int64)
        return pd.concat([frame, pd.DataFrame(extra)], axis=1)

    def _stat(self, cases: pd.DataFrame, metrics: list[str]) -> tuple[np.ndarray, ...]:
        """`stat` of each metric over each candidate's ok scenarios (NaN where none is ok),
        and the counts of ok and diverged scenarios: results.select.aggregate's numbers.

        max and min are taken here with numpy (the same bits as aggregate's, a tenth of its
        time, which matters once per generation); mean and percentiles through aggregate.
        """
        n_s = self.n_scenarios
        status = cases["status"].to_numpy(object).reshape(-1, n_s)
        n_ok = (status == "ok").sum(axis=1)
        n_diverged = (status == "diverged").sum(axis=1)
        if self.stat in ("max", "min"):
            values = cases[metrics].to_numpy(float).reshape(len(status), n_s, len(metrics))
            values = np.where((status == "ok")[:, :, None], values, np.nan)
            with warnings.catch_warnings():  # a candidate with no ok scenario: NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                reduce = np.nanmax if self.stat == "max" else np.nanmin
                return reduce(values, axis=1), n_ok, n_diverged
        slim = cases[["candidate", "status", *metrics]]
        table = aggregate(slim, ["candidate"], metrics, (self.stat,))
        stats = table[[f"{m}_{self.stat}" for m in metrics]].to_numpy(float)
        return stats, n_ok, n_diverged

    def solver_values(self, records: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """(objectives (n, m), violations (n, M)) of candidates as the solvers see them: finite
        (+inf as BIG)."""
        f = records[[f"objective_{n}" for n in self.objectives]].to_numpy(float)
        names = ["violation_ok", *(f"violation{i}" for i in range(1, len(self.constraints) + 1))]
        v = records[names].to_numpy(float)
        return np.minimum(f, BIG), np.minimum(v, BIG)


# Columns whose value another resolved field derives from (cases.resolve: the registry's
# default_from sources, K_i = C_i / I_i): a variable setting one is set before resolving.
_DERIVATION_SOURCES = {
    *(c for p in params.PARAMS if p.default_from for c in params.BY_PATH[p.default_from].columns),
    *params.columns_of("damping.K"), *params.columns_of("damping.C"),
    *params.columns_of("arm.inertia"),
}  # fmt: skip
# Columns no cross-field rule (cases.check_table) reads: variables among them alone cannot
# break a rule the scenarios passed, so their generations are not checked again.
_UNCHECKED = {
    c
    for path in (
        "controller.rotor_inertia", "controller.position_gain", "controller.impulse_mode",
        "payload.known", "disturbance.time", "disturbance.torque", "disturbance.force",
    )
    for c in params.columns_of(path)
}  # fmt: skip


def _same(option: Any, value: Any) -> bool:
    if isinstance(option, bool) or isinstance(value, bool):
        return isinstance(option, bool) and isinstance(value, bool) and option == value
    if isinstance(option, list) or isinstance(value, list):
        return (
            isinstance(option, list) and isinstance(value, list) and len(option) == len(value)
            and all(_same(a, b) for a, b in zip(option, value, strict=True))
        )  # fmt: skip
    return option == value


def _column(values: np.ndarray) -> Any:
    """A label column as run writes one: numbers as floats, vectors as lists, else as is."""
    if values.dtype == object and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values
    ):
        return values.astype(float)
    if values.dtype == object and all(isinstance(v, bool) for v in values):
        return values.astype(bool)
    return values


class Population:
    """One generation's cases as a case source: every candidate on every scenario.

    Its case_id column holds the search's case numbers (they go on across generations); rows
    are addressed by position, as `runner.run_chunk` asks for them.
    """

    def __init__(self, problem: Problem, table: pd.DataFrame):
        self.problem = problem
        self.config = problem.config
        self.source = problem.source
        self.swept = [*problem.space.varied, *(v.path for v in problem.variables)]
        self.varied = self.swept
        self._table = table
        self.n_cases = len(table)

    @property
    def swept_columns(self) -> list[str]:
        return self.problem.columns

    def cases(self, case_id: np.ndarray) -> pd.DataFrame:
        return self._table.iloc[np.asarray(case_id, dtype=np.int64)].reset_index(drop=True)

    columns = cases

    def table(self, start: int = 0, stop: int | None = None) -> pd.DataFrame:
        return self._table.iloc[start:stop].reset_index(drop=True)

    def digest(self) -> str:
        return self.problem.space.digest()

    def failures(self) -> dict[int, str]:
        """{candidate: message} of the candidates whose cases break a cross-field rule."""
        try:
            check_table(self._table, self, pack(self._table))
            return {}
        except ConfigError:
            pass
        found = {}
        for candidate, rows in self._table.groupby("candidate", sort=True).indices.items():
            table = self._table.iloc[rows].reset_index(drop=True)
            try:
                check_table(table, self, pack(table))
            except ConfigError as error:
                found[int(candidate)] = str(error)
        return found


def check_space(space: CaseSpace) -> Problem | None:
    """The optimize section of a checked space, checked against its scenarios (None without
    one); run, simulate and validate call this though they ignore the section."""
    return Problem(space) if space.config.optimize is not None else None


# --- the search ------------------------------------------------------------------------------


Progress = Callable[[int, int, int, "float | None"], None]  # generation, used, budget, best


class Search:
    """The archive and the batch evaluator that the solvers call.

    Every candidate is evaluated once: `evaluate` answers from the archive (this run's and
    earlier runs' candidates) and simulates the rest of a batch as one generation.
    """

    def __init__(
        self,
        problem: Problem,
        out_dir: Path,
        *,
        jobs: int = 1,
        kernel: Kernel | None = None,
        progress: Progress | None = None,
        pool: ThreadPoolExecutor | None = None,
    ):
        self.problem = problem
        self.out_dir = out_dir
        self.jobs = max(1, jobs)
        self.kernel = kernel
        self.progress = progress or (lambda *args: None)
        self.pool = pool
        self.records: list[pd.DataFrame] = []
        self.cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.generation = 0  # the next generation's number
        self.candidates = 0  # candidates archived
        self.used = 0  # cases simulated (archived ones included)
        self.simulated_now = 0
        self.next_case = 0
        self.begun = False
        self.tables: list[pa.Table] = []  # every case, archived and new, for cases.parquet
        self._load_archive()

    # -- archive --

    def _archive_files(self) -> list[Path]:
        files = sorted((self.out_dir / runner.PARTS_DIR).glob(f"{PART_PREFIX}*.parquet"))
        merged = self.out_dir / runner.CASES_FILE
        return [merged, *files] if merged.exists() else files

    def _load_archive(self) -> None:
        files = self._archive_files()
        if not files:
            return
        tables = [pq.read_table(f) for f in files]
        table = pa.concat_tables(tables, promote_options="default")
        # A case found twice (a run killed between writing cases.parquet and removing parts/)
        # has the same values both times. Keep one, in case_id order.
        _, first = np.unique(table["case_id"].to_numpy(), return_index=True)
        table = table.take(first)
        self.tables.append(table)
        cases = table.to_pandas()
        for generation, part in cases.groupby("generation", sort=True):
            self.used += len(part)
            self._add(self.problem.records(part.reset_index(drop=True), self.used))
            self.generation = int(generation) + 1
        self.next_case = int(cases["case_id"].max()) + 1

    def _add(self, records: pd.DataFrame, keys: list[tuple] | None = None) -> None:
        """Archive evaluated candidates (their keys read back from their values if not given)."""
        if keys is None:
            columns = [records[v.label].to_numpy() for v in self.problem.variables]
            keys = [self.problem.key_of(values) for values in zip(*columns, strict=True)]
        F, V = self.problem.solver_values(records)
        for key, f, v in zip(keys, F, V, strict=True):
            self.cache[key] = (f, v)
        self.records.append(records)
        self.candidates += len(records)

    # -- evaluation --

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Objectives (S, m) and violations (S, M) of the candidates X (S, d)."""
        X = np.asarray(X, dtype=float).reshape(-1, len(self.problem.variables))
        keys = [self.problem.decode(x) for x in X]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            self._simulate(new)
        self.begun = True
        m, c = len(self.problem.objectives), 1 + len(self.problem.constraints)
        F, V = np.empty((len(keys), m)), np.empty((len(keys), c))
        for i, key in enumerate(keys):
            F[i], V[i] = self.cache[key]
        return F, V

    def _simulate(self, keys: list[tuple]) -> None:
        n = len(keys) * self.problem.n_scenarios
        if self.used + n > self.problem.budget:
            raise _Exhausted
        population = self.problem.population_of(
            keys, self.generation, self.candidates, self.next_case
        )
        failed = population.failures() if self.problem.checked else {}
        table = population._table
        bad = table["candidate"].isin(list(failed)).to_numpy()
        frames = []
        if bad.any():
            ids = np.flatnonzero(bad)
            frame = runner.error_frame(population, ids, "")
            frame["message"] = table["candidate"].iloc[ids].map(failed).to_numpy()
            frames.append(frame)
        good = np.flatnonzero(~bad)
        frames += self._run(population, good)
        if len(frames) > 1:
            cases = pd.concat(frames, ignore_index=True)
            cases = cases.sort_values("case_id", kind="stable").reset_index(drop=True)
        else:
            cases = frames[0]
        parts = self.out_dir / runner.PARTS_DIR
        path = parts / f"{PART_PREFIX}{self.generation:06d}.parquet"
        table = outputs.arrow_table(cases)  # as runner.write_parquet writes a chunk
        try:
            parts.mkdir(exist_ok=True)
            runner._atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        except OSError as error:
            raise RunError(f"{parts}: cannot write ({error}); the archive is kept") from None
        self.tables.append(table)
        self.used += n
        self.simulated_now += n
        self.next_case += n
        self._add(self.problem.records(cases, self.used), keys)
        self.progress(self.generation, self.used, self.problem.budget, self.best_objective())
        self.generation += 1

    def _run(self, population: Population, ids: np.ndarray) -> list[pd.DataFrame]:
        if len(ids) == 0:
            return []
        n = min(self.jobs, max(1, len(ids) // MIN_THREAD_CASES))
        chunks = np.array_split(ids, n)
        if n == 1 or self.pool is None:
            return [runner.run_chunk(population, c, self.kernel) for c in chunks]
        return list(self.pool.map(lambda c: runner.run_chunk(population, c, self.kernel), chunks))

    def write_cases(self) -> dict[str, int]:
        """cases.parquet from every case held (one row group per generation), parts/ removed;
        the counts of each status. Like runner.merge, without reading the parts again."""
        tables = self.tables
        schema = tables[0].schema
        if not all(t.schema.equals(schema) for t in tables):
            tables = [pa.concat_tables(tables, promote_options="default")]
            schema = tables[0].schema

        def write(tmp: Path) -> None:
            with pq.ParquetWriter(tmp, schema) as writer:
                for table in tables:
                    writer.write_table(table)

        runner._atomic_write(self.out_dir / runner.CASES_FILE, write)
        shutil.rmtree(self.out_dir / runner.PARTS_DIR, ignore_errors=True)
        status = np.concatenate([t["status"].to_numpy(zero_copy_only=False) for t in tables])
        return {name: int(np.sum(status == name)) for name in ("ok", "diverged", "error")}

    def evaluations(self) -> pd.DataFrame:
        if not self.records:
            return pd.DataFrame()
        frame = pd.concat(self.records, ignore_index=True)
        return frame.sort_values("candidate", kind="stable").reset_index(drop=True)

    def best_objective(self) -> float | None:
        """The best feasible first objective so far (None before any feasible candidate)."""
        name = f"objective_{self.problem.objectives[0]}"
        best = None
        for records in self.records:
            feasible = records.loc[records["feasible"], name]
            if len(feasible):
                value = float(feasible.min())
                best = value if best is None else min(best, value)
        return best


def _latin_hypercube(problem: Problem) -> np.ndarray:
    """The first population: a Latin hypercube over the variables' ranges (choices by index)."""
    from scipy.stats import qmc

    d = len(problem.variables)
    u = qmc.LatinHypercube(d, rng=problem.seed).random(problem.population)
    low = np.array([v.low - 0.5 if v.is_choice else v.low for v in problem.variables])
    high = np.array([v.high + 0.5 if v.is_choice else v.high for v in problem.variables])
    return low + u * (high - low)


def _max_generations(problem: Problem) -> int:
    """A cap on the solvers' generations; the budget ends the search first (cached repeats
    cost nothing, so a generation may simulate fewer candidates than the population)."""
    return 10 * max(1, problem.budget // problem.n_scenarios) + 10


def _run_de(problem: Problem, search: Search) -> None:
    from scipy.optimize import NonlinearConstraint, differential_evolution

    d = len(problem.variables)

    def objective(x: np.ndarray) -> np.ndarray:  # x (d, S): the feasible trial members
        x = np.asarray(x, dtype=float).reshape(d, -1)
        return search.evaluate(x.T)[0][:, 0]

    def violations(x: np.ndarray) -> np.ndarray:  # x (d, S), or (d,): one candidate
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            if not search.begun and problem.decode(x) not in search.cache:
                return np.zeros(1 + len(problem.constraints))  # scipy's shape probe
            return search.evaluate(x[None, :])[1][0]
        return search.evaluate(x.T)[1].T

    bounds = [(v.low, v.high) for v in problem.variables]
    integrality = [v.is_choice for v in problem.variables]
    constraint = NonlinearConstraint(violations, -np.inf, 0.0)
    with contextlib.suppress(_Exhausted):
        differential_evolution(
            objective, bounds, maxiter=_max_generations(problem), init=_latin_hypercube(problem),
            tol=0.0, atol=0.0, polish=False, updating="deferred", vectorized=True,
            constraints=constraint, integrality=integrality if any(integrality) else None,
            rng=problem.seed,
        )  # fmt: skip


def _require_pymoo() -> None:
    try:
        import pymoo.algorithms.moo.nsga2  # noqa: F401
    except ImportError:
        raise RunError(
            "optimize.method nsga2 (two or more objectives) needs pymoo: "
            "pip install 'impulse-sweep[optimize]'"
        ) from None


def _run_nsga2(problem: Problem, search: Search) -> None:
    _require_pymoo()
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem as PymooProblem
    from pymoo.core.repair import Repair
    from pymoo.optimize import minimize
    choices = [j for j, v in enumerate(problem.variables) if v.is_choice]

    class Vectorized(PymooProblem):
        def __init__(self):
            super().__init__(
                n_var=len(problem.variables), n_obj=len(problem.objectives),
                n_ieq_constr=1 + len(problem.constraints),
                xl=np.array([v.low for v in problem.variables]),
                xu=np.array([v.high for v in problem.variables]),
            )  # fmt: skip

        def _evaluate(self, X, out, *args, **kwargs):  # the whole population at once
            out["F"], out["G"] = search.evaluate(X)

    class RoundChoices(Repair):
        def _do(self, problem_, X, **kwargs):
            X[:, choices] = np.round(X[:, choices])
            return X

    algorithm = NSGA2(pop_size=problem.population, repair=RoundChoices())
    with contextlib.suppress(_Exhausted):
        minimize(
            Vectorized(), algorithm, ("n_gen", _max_generations(problem)), seed=problem.seed,
            verbose=False,
        )  # fmt: skip


# --- results ---------------------------------------------------------------------------------


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Mask of the rows of F (n, m) that no other row dominates (minimizing; a repeat of an
    earlier row is left out)."""
    order = np.lexsort(F.T[::-1])
    front: list[int] = []
    for i in order:
        f = F[i]
        if any(np.all(F[j] <= f) for j in front):
            continue
        front.append(int(i))
    mask = np.zeros(len(F), dtype=bool)
    mask[front] = True
    return mask


def _finite(value: Any) -> Any:
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return plain_value(value)


def _yaml_value(value: Any) -> str:
    """A value as `--set PATH=VALUE` reads it back exactly (floats by repr)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    return str(value)


def reproduce_command(config_path: str, problem: Problem, variables: dict[str, Any]) -> str:
    """The `simulate` command that runs a candidate's first scenario (--case k for another)."""
    import shlex

    sets = [f"--set {shlex.quote(f'{p}={_yaml_value(v)}')}" for p, v in variables.items()]
    return " ".join(["impulse-sweep simulate", shlex.quote(config_path), "--case 0", *sets])


def describe(problem: Problem, row: pd.Series, config_path: str) -> dict:
    """best.json's content for one candidate (its evaluation row)."""
    variables = {v.path: _finite(plain_value(row[v.label])) for v in problem.variables}
    objectives = [_finite(row[f"objective_{n}"]) for n in problem.objectives]
    metric_names = [*layout.METRIC_NAMES]
    if cfg.TABLE2_DISTANCE in row.index:
        metric_names.append(cfg.TABLE2_DISTANCE)
    return {
        "feasible": bool(row["feasible"]),
        "objective": objectives[0] if len(objectives) == 1 else objectives,
        "minimize": problem.objectives[0] if len(objectives) == 1 else problem.objectives,
        "variables": variables,
        "metrics": {m: _finite(row[m]) for m in metric_names},
        "stat": problem.stat,
        "status": str(row["status"]),
        "violation": _finite(row["violation"]),
        "candidate": int(row["candidate"]),
        "generation": int(row["generation"]),
        "command": reproduce_command(config_path, problem, variables),
    }


def choose(evaluations: pd.DataFrame, problem: Problem) -> tuple[pd.Series, bool]:
    """The best feasible candidate (the first objective; the earliest on a tie), else the
    least infeasible (smallest violation_ok, then total violation), and whether it is feasible."""
    feasible = evaluations[evaluations["feasible"]]
    if len(feasible):
        name = f"objective_{problem.objectives[0]}"
        return feasible.loc[feasible[name].idxmin()], True
    order = evaluations.sort_values(["violation_ok", "violation", "candidate"], kind="stable")
    return order.iloc[0], False


def plot_and_save(evaluations: pd.DataFrame, problem: Problem, path: Path) -> None:
    from .figures import save_figure
    from .figures.convergence import convergence_figure

    save_figure(convergence_figure(evaluations, problem.objectives), path)


# --- the entry point -------------------------------------------------------------------------


def search_digest(problem: Problem) -> str:
    """The identity of a search: its config and optimize section, the budget left out."""
    import hashlib

    dump = problem.config.model_dump(mode="json")
    dump["optimize"] = {k: v for k, v in dump["optimize"].items() if k != "budget"}
    text = json.dumps(dump, sort_keys=True)
    return "optimize:" + hashlib.sha256(text.encode()).hexdigest()


def versions() -> dict[str, str]:
    found = runner.versions()
    for name in ("scipy", "pymoo"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            found[name] = metadata.version(name)
    return found


_OUTPUTS = (
    runner.CASES_FILE, runner.MANIFEST_FILE, runner.CONFIG_FILE, EVALUATIONS_FILE, BEST_FILE,
    FRONT_FILE, CONVERGENCE_FILE,
)  # fmt: skip


def optimize(
    space: CaseSpace,
    out_dir: Path,
    *,
    jobs: int | None = None,
    overwrite: bool = False,
    progress: Progress | None = None,
    command: str | None = None,
    kernel: Kernel | None = None,
    config_path: str | None = None,
) -> SearchResult:
    """Search `space`'s optimize section into `out_dir`, continuing an archived search there.

    Parameters
    ----------
    space : the checked case space of a config with an optimize section (its cases are the
        scenarios of every candidate).
    jobs : threads that simulate a generation (default: all cores).
    progress : called after every generation as progress(generation, cases used, budget,
        best feasible objective or None).
    kernel : the block simulator (`runner.run_chunk`'s); None for the engine.
    config_path : the config as the user names it, for best.json's `simulate` command.

    Raises ConfigError for a bad section or a directory holding other results, RunError when
    the directory is busy or unwritable.
    """
    problem = Problem(space)
    if problem.method is Method.nsga2:
        _require_pymoo()  # before anything is written
    out_dir = Path(out_dir)
    digest = search_digest(problem)
    runner.prepare(out_dir, digest, overwrite)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RunError(f"--out {out_dir}: cannot create the directory ({error})") from None
    jobs = jobs or os.cpu_count() or 1
    started = time.time()
    with runner.locked(out_dir):
        if overwrite:
            for name in _OUTPUTS:
                (out_dir / name).unlink(missing_ok=True)
            shutil.rmtree(out_dir / runner.PARTS_DIR, ignore_errors=True)
        for stale in (out_dir / runner.PARTS_DIR).glob(".part-*"):
            stale.unlink(missing_ok=True)
        manifest = runner.read_manifest(out_dir) or {}
        manifest.update(
            {
                "name": problem.config.name,
                "config_hash": digest,
                "status": "running",
                "command": command or " ".join(sys.argv),
                "started": manifest.get("started") or runner._now(),
                "versions": versions(),
                "cores": os.cpu_count(),
                "jobs": jobs,
                "method": str(problem.method),
                "seed": problem.seed,
                "budget": problem.budget,
                "population": problem.population,
                "stat": problem.stat,
                "minimize": problem.objectives,
                "subject_to": [str(c) for c in problem.constraints],
                "variables": {
                    v.path: {"choice": list(v.options)} if v.is_choice else [v.low, v.high]
                    for v in problem.variables
                },
                "n_scenarios": problem.n_scenarios,
            }
        )
        if space.sample is not None:
            from . import sampling

            manifest["sample"] = sampling.describe(space.sample)
        config_text = yaml.safe_dump(problem.config.model_dump(mode="json"), sort_keys=False)
        runner._write_or_fail(out_dir / runner.MANIFEST_FILE, json.dumps(manifest, indent=2))
        runner._write_or_fail(out_dir / runner.CONFIG_FILE, config_text)
        with ThreadPoolExecutor(jobs) if jobs > 1 else contextlib.nullcontext() as pool:
            search = Search(
                problem, out_dir, jobs=jobs, kernel=kernel, progress=progress, pool=pool
            )
            archived = search.used
            solve = _run_de if problem.method is Method.de else _run_nsga2
            solve(problem, search)
        result = _finish(problem, search, out_dir, config_path or space.source)
        try:
            counts = search.write_cases()
        except OSError as error:
            raise RunError(
                f"{out_dir / runner.CASES_FILE}: cannot write ({error}); the archive is kept in "
                "parts/ and the same command merges it"
            ) from None
        result.counts = counts
        manifest.update(
            {
                "status": "complete",
                "finished": runner._now(),
                "budget_used": search.used,
                "resumed_cases": archived,
                "generations": search.generation,
                "candidates": search.candidates,
                "feasible": result.feasible,
                "counts": counts,
                "seconds": time.time() - started,
            }
        )
        runner._write_or_fail(out_dir / runner.MANIFEST_FILE, json.dumps(manifest, indent=2))
    return result


def _finish(problem: Problem, search: Search, out_dir: Path, config_path: str) -> SearchResult:
    evaluations = search.evaluations()
    if evaluations.empty:  # cannot happen: the budget holds one generation
        raise RunError(f"{out_dir}: no candidate was evaluated")
    runner.write_parquet(evaluations, out_dir / EVALUATIONS_FILE)
    row, feasible = choose(evaluations, problem)
    best = describe(problem, row, config_path)
    best["evaluated_cases"] = search.used
    front = None
    if len(problem.objectives) > 1:
        names = [f"objective_{n}" for n in problem.objectives]
        candidates = evaluations[evaluations["feasible"]]
        if len(candidates):
            candidates = candidates[non_dominated(candidates[names].to_numpy(float))]
        front = candidates.sort_values(names, kind="stable").reset_index(drop=True)
        runner.write_parquet(front, out_dir / FRONT_FILE)
        (out_dir / BEST_FILE).unlink(missing_ok=True)
    else:
        runner.write_text(out_dir / BEST_FILE, json.dumps(best, indent=2) + "\n")
    plot_and_save(evaluations, problem, out_dir / CONVERGENCE_FILE)
    rows = [] if front is None else [describe(problem, r, config_path) for _, r in front.iterrows()]
    return SearchResult(
        out_dir, feasible, best, evaluations, front, search.used, search.simulated_now,
        search.generation, front_rows=rows,
    )  # fmt: skip

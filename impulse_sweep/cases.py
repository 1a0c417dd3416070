"""Sweep expansion: a validated config becomes numbered cases and the kernels' parameter rows.

Each case is a row of *flat* fields (one column per scalar of the schema: ``length1``,
``sampling_time``, ``K3``, ...). The grid is the cartesian product of its axes in the order
written, the last varying fastest; the zip axes vary together as one more, innermost, axis.
Cases are produced block by block from their index, so a sweep of 10^7 cases is never held
in memory at once.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pandas as pd

from . import config as cfg
from . import params
from .config import Config, ConfigError
from .core import layout
from .core.engine import path_failure

MAX_CASES = 10_000_000  # larger sweeps need an explicit --max-cases

def columns_of(path: str) -> tuple[str, ...]:
    """The flat columns a schema path sets: 'damping.K' -> K1..K3, 'damping.K3' -> K3."""
    cfg.split_path(path)  # ConfigError for an unknown path
    return params.columns_of(path)


def flatten(config: Config) -> dict[str, Any]:
    """The config's base case as flat fields; unset defaults (t_end, rotor inertia, K/C) NaN."""
    sections = {"arm": config.arm_spec()}  # a preset resolved to its values
    flat: dict[str, Any] = {}
    for param in params.PARAMS:  # every leaf of the schema
        section = sections.get(param.section) or getattr(config, param.section)
        value = getattr(section, param.name)
        columns = param.columns
        if len(columns) == 1:
            flat[columns[0]] = np.nan if value is None else value
        else:
            value = value if value is not None else [None] * len(columns)
            flat.update(
                {c: np.nan if v is None else v for c, v in zip(columns, value, strict=True)}
            )
    return flat


@dataclass(frozen=True)
class Axis:
    """One dimension of the case space: its swept paths, their labels and the flat fields set."""

    paths: tuple[str, ...]
    labels: pd.DataFrame  # one row per value, a column per swept path (dots -> underscores)
    fields: pd.DataFrame  # one row per value, the flat columns the paths set

    def __len__(self) -> int:
        return len(self.fields)


def label_column(path: str) -> str:
    return path.replace(".", "_")


def _axis(config: Config, raw: Mapping, source: str, group: str, specs: dict) -> Axis:
    labels: dict[str, list] = {}
    fields: list[dict[str, Any]] = []
    lengths = set()
    for path, spec in specs.items():
        where = f"{source}: sweep.{group}.{path}"
        if path in cfg.SET_ONLY_PATHS:
            raise ConfigError(f"{where}: {path!r} cannot be swept; sweep one of its fields")
        try:
            cfg.split_path(path)
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None
        values = cfg.axis_values(spec, where)
        if not values:
            raise ConfigError(f"{where}: the axis has no values")
        lengths.add(len(values))
        labels[label_column(path)] = values
        for i, value in enumerate(values):
            case = cfg.validate(cfg.with_value(config, raw, path, value, where), f"{where}[{i}]")
            flat = flatten(case)
            if len(fields) <= i:
                fields.append({})
            fields[i].update({c: flat[c] for c in columns_of(path)})
    if len(lengths) > 1:
        sizes = {path: len(v) for path, v in labels.items()}
        raise ConfigError(f"{source}: sweep.zip: axes must have equal lengths, got {sizes}")
    return Axis(tuple(specs), pd.DataFrame(labels), pd.DataFrame(fields))


def _count(config: Config, source: str) -> int:
    """The number of cases, from the axes' lengths alone (before any value is validated)."""
    lengths = {}
    for group in ("grid", "zip"):
        for path, spec in getattr(config.sweep, group).items():
            lengths[group, path] = cfg.axis_length(spec, f"{source}: sweep.{group}.{path}")
    zipped = {path: n for (group, path), n in lengths.items() if group == "zip"}
    if len(set(zipped.values())) > 1:
        raise ConfigError(f"{source}: sweep.zip: axes must have equal lengths, got {zipped}")
    grid = [n for (group, _), n in lengths.items() if group == "grid"]
    return math.prod(grid) * (next(iter(zipped.values())) if zipped else 1)


def _refuse_overlaps(axes: list[Axis], source: str) -> None:
    """Two axes that set one field (damping.K and damping.K3): the later would silently win."""
    owner: dict[str, str] = {}
    for axis in axes:
        for path in axis.paths:
            for column in columns_of(path):
                if column in owner:
                    raise ConfigError(
                        f"{source}: sweep: {owner[column]} and {path} both set {column}; "
                        "sweep it once"
                    )
                owner[column] = path


class CaseSource(Protocol):
    """What the runner evaluates: numbered, resolved cases of one config.

    A grid (`CaseSpace`) computes its cases from their numbers; a `CaseTable` holds them (the
    samples of a Monte Carlo study, an optimizer's population). Both give the same columns.
    """

    config: Config
    source: str
    n_cases: int

    @property
    def swept_columns(self) -> list[str]: ...

    def cases(self, case_id: np.ndarray) -> pd.DataFrame: ...

    def digest(self) -> str: ...


class CaseSpace:
    """The numbered cases of a config: the base case crossed with the sweep's axes."""

    def __init__(self, config: Config, raw: Mapping, source: str, max_cases: int = MAX_CASES):
        self.config = config
        self.source = source
        self.base = flatten(config)
        grid = config.sweep.grid
        self.n_cases = _count(config, source)
        if self.n_cases > max_cases:
            raise ConfigError(
                f"{source}: sweep: {self.n_cases:,} cases is more than {max_cases:,}; "
                "pass --max-cases to allow it"
            )
        self.axes = [
            _axis(config, raw, source, "grid", {path: spec}) for path, spec in grid.items()
        ]
        if config.sweep.zip:
            self.axes.append(_axis(config, raw, source, "zip", config.sweep.zip))
        self.swept = [p for axis in self.axes for p in axis.paths]
        _refuse_overlaps(self.axes, source)
        strides = np.cumprod([1] + [len(axis) for axis in reversed(self.axes)])[::-1]
        self._strides = strides[1:]

    def __len__(self) -> int:
        return self.n_cases

    @property
    def swept_columns(self) -> list[str]:
        """The case-table column of each swept path, in sweep order."""
        return [label_column(p) for p in self.swept]

    def table(self, start: int = 0, stop: int | None = None) -> pd.DataFrame:
        """Cases start..stop-1 (see `cases`)."""
        stop = self.n_cases if stop is None else min(stop, self.n_cases)
        return self.cases(np.arange(start, stop, dtype=np.int64))

    def cases(self, case_id: np.ndarray) -> pd.DataFrame:
        """The given cases: case_id, a column per swept path, every resolved flat field."""
        case_id = np.asarray(case_id, dtype=np.int64)
        columns: dict[str, Any] = {"case_id": case_id}
        flat = {c: np.full(len(case_id), v) for c, v in self.base.items()}
        for axis, stride in zip(self.axes, self._strides, strict=True):
            index = (case_id // stride) % len(axis)
            for col in axis.labels:
                columns[col] = _take(axis.labels[col], index)
            for col in axis.fields:
                flat[col] = axis.fields[col].to_numpy()[index]
        return resolve(pd.DataFrame({**columns, **flat}))

    def check(self, block: int = 65_536) -> None:
        """Check every case's cross-field rules and path; ConfigError names the first failure."""
        for start in range(0, self.n_cases, block):
            table = self.table(start, start + block)
            check_table(table, self, pack(table))

    def digest(self) -> str:
        """The identity of these cases: the config's hash (a grid is its config)."""
        return _config_digest(self.config)


class CaseTable:
    """Cases given as a table: the base case of a config with some leaf paths set per case.

    `values` maps leaf paths (component paths too, e.g. `plant.mass3`) to one value per
    case; case_id numbers the rows. Derived defaults are resolved as for a grid, and
    `check()` applies the same cross-field rules.
    """

    def __init__(self, config: Config, values: Mapping[str, Any], source: str):
        self.config = config
        self.source = source
        self.swept = list(values)
        frame = pd.DataFrame({label_column(p): list(v) for p, v in values.items()})
        self.n_cases = len(frame)
        flat = {c: np.full(self.n_cases, v) for c, v in flatten(config).items()}
        for path, column in zip(self.swept, frame.columns, strict=True):
            for flat_column in columns_of(path):
                flat[flat_column] = frame[column].to_numpy()
        ids = {"case_id": np.arange(self.n_cases, dtype=np.int64)}
        self._table = resolve(pd.DataFrame({**ids, **frame, **flat}))

    @property
    def swept_columns(self) -> list[str]:
        return [label_column(p) for p in self.swept]

    def cases(self, case_id: np.ndarray) -> pd.DataFrame:
        return self._table.iloc[np.asarray(case_id, dtype=np.int64)].reset_index(drop=True)

    def table(self, start: int = 0, stop: int | None = None) -> pd.DataFrame:
        stop = self.n_cases if stop is None else min(stop, self.n_cases)
        return self.cases(np.arange(start, stop))

    def check(self) -> None:
        check_table(self._table, self, pack(self._table))

    def digest(self) -> str:
        """The config's hash and every case's kernel inputs: other values, other results."""
        keys = "".join(case_keys(pack(self._table)))
        return hashlib.sha256((_config_digest(self.config) + keys).encode()).hexdigest()


def _config_digest(config: Config) -> str:
    text = json.dumps(config.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _take(values: pd.Series, index: np.ndarray) -> Any:
    picked = values.to_numpy()[index]
    if picked.dtype == object and all(isinstance(v, float | int) for v in picked):
        return picked.astype(float)
    if picked.dtype == object and any(isinstance(v, list) for v in picked):
        return pd.Series(list(picked), dtype=object).map(lambda v: [float(x) for x in v]).to_list()
    return picked


def resolve(table: pd.DataFrame) -> pd.DataFrame:
    """Fill defaults that depend on other fields: the registry's `default_from` (t_end, the
    rotor inertia) and K_i = C_i / I_i."""
    for param in params.PARAMS:
        for source in param.sources:  # in order: the first non-null source wins
            for j, column in enumerate(param.columns):
                table[column] = table[column].astype(float).fillna(_source(table, source, j))
    for j in (1, 2, 3):  # J_m = 0 where not given (after it gave the rotor inertia's default)
        column = f"drive_rotor_inertia{j}"
        table[column] = table[column].astype(float).fillna(0.0)
    for j in (1, 2, 3):
        inertia = table[f"inertia{j}"].astype(float)
        K, C = table[f"K{j}"].astype(float), table[f"C{j}"].astype(float)
        table[f"given_both{j}"] = K.notna() & C.notna()
        table[f"C{j}"] = C.fillna(K * inertia).fillna(0.0)
        table[f"K{j}"] = K.fillna(table[f"C{j}"] / inertia)
    table["payload_known"] = table["payload_known"].astype(bool)
    for param in params.PARAMS:
        if isinstance(param.kind, type):  # choices as plain strings
            table[param.columns[0]] = table[param.columns[0]].astype(str)
    return table


def _source(table: pd.DataFrame, source: str, component: int) -> pd.Series:
    """Component `component` of a leaf or a params.COMPUTED quantity, per case (NaN: unset)."""
    if source in params.COMPUTED:
        args, function = params.COMPUTED[source]
        return function(*(_source(table, a, component) for a in args))
    return table[params.BY_PATH[source].columns[component]].astype(float)


def _kernel_values(param: params.Param, values: pd.Series, component: int) -> np.ndarray:
    """A column as the kernel reads it: choices as codes, degrees as radians, flags as 0/1."""
    if isinstance(param.kind, type):
        codes = KERNEL_CODES[param.path]
        return values.map(lambda v: codes[v]).to_numpy(dtype=float)
    out = values.to_numpy(dtype=float)
    return np.deg2rad(out) if param.unit_of(component) == "deg" else out


# The kernel's code of each choice (impulse_sweep.core.layout).
KERNEL_CODES = {
    "trajectory.profile": {"quintic": layout.PROFILE_QUINTIC, "cubic": layout.PROFILE_CUBIC},
    "trajectory.elbow": {"up": 1.0, "down": -1.0},
    "controller.impulse_mode": {"instant": layout.IMPULSE_INSTANT, "hold": layout.IMPULSE_HOLD},
    "drive.model": {"ideal": layout.DRIVE_IDEAL, "dc_motor": layout.DRIVE_DC_MOTOR},
    "controller.law": {
        "impulse": layout.LAW_IMPULSE,
        "feedforward": layout.LAW_FEEDFORWARD,
        "pid": layout.LAW_PID,
        "computed_torque": layout.LAW_COMPUTED_TORQUE,
    },
}
# Registry blocks that feed more than one kernel block: the arm is today both the
# controller's model and the plant.
_TARGETS = {"arm": ("model", "plant")}


def pack(table: pd.DataFrame) -> layout.Blocks:
    """The kernels' parameter blocks, (field, case) arrays, of a resolved case table."""
    n = len(table)
    arrays = {
        name: np.zeros((len(fields), n))
        for name, fields in zip(layout.Blocks._fields, layout.BLOCK_FIELDS, strict=True)
    }
    index = {
        name: {f: i for i, f in enumerate(fields)}
        for name, fields in zip(layout.Blocks._fields, layout.BLOCK_FIELDS, strict=True)
    }
    for param in params.PARAMS:
        for j, (column, field) in enumerate(zip(param.columns, param.fields, strict=False)):
            values = _kernel_values(param, table[column], j)
            for block in _TARGETS.get(param.block, (param.block,)):
                arrays[block][index[block][field]] = values
    sim, loads = arrays["sim"], arrays["loads"]
    ts = table["sampling_time"].to_numpy(dtype=float)
    sim[index["sim"]["n_samples"]] = np.round(table["t_end"].to_numpy(dtype=float) / ts)
    n_sub = np.ceil(ts / table["max_step"].to_numpy(dtype=float) - 1e-9)
    sim[index["sim"]["n_sub"]] = n_sub
    # The disturbance starts at the first RK4 substep boundary at or after its time.
    substep = ts / n_sub
    loads[index["loads"]["disturbance_step"]] = np.ceil(
        table["disturbance_time"].to_numpy(float) / substep - 1e-9
    )
    return layout.Blocks(**arrays)


def case_keys(blocks: layout.Blocks) -> list[str]:
    """A stable hash of each resolved case (its kernel inputs), the same on every machine."""
    rows = np.ascontiguousarray(np.concatenate(blocks, axis=0).T, dtype="<f8")
    return [hashlib.blake2b(row.tobytes(), digest_size=8).hexdigest() for row in rows]


def check_table(table: pd.DataFrame, space: CaseSpace, blocks: layout.Blocks) -> None:
    """Cross-field rules on resolved cases; ConfigError names the field and the first case."""

    def fail(mask: np.ndarray, field: str, rule: str) -> None:
        first = int(np.flatnonzero(mask)[0])
        raise ConfigError(f"{space.source}: {field}: {rule}{_which(table, space, first)}")

    for j in (1, 2, 3):
        over = table[f"centroid{j}"] > table[f"length{j}"]
        if over.any():
            fail(over, f"arm.centroid{j}", "must lie on its link (0 <= centroid <= length)")
        if table[f"given_both{j}"].any():
            fail(table[f"given_both{j}"], f"damping.K{j}", "K and C are both given for this joint")
    for param in params.PARAMS:  # a law's gains (a motor's constants) where it runs
        choice = params.BY_PATH[param.required_when].columns[0]
        for value in param.required_by:
            for column in param.columns:
                missing = (table[choice] == value).to_numpy() & table[column].isna().to_numpy()
                if missing.any():
                    rule = f"required by {param.required_when} = {value}; give it"
                    fail(missing, param.path, rule)
    _check_drive(table, fail)
    short = table["t_end"] < table["duration"] * (1 - 1e-9)
    if short.any():
        fail(short, "simulation.t_end", "must be at least trajectory.duration")
    ratio = table["t_end"].to_numpy(float) / table["sampling_time"].to_numpy(float)
    whole = np.abs(ratio - np.round(ratio)) <= 1e-9 * np.maximum(np.abs(ratio), 1.0)
    if not whole.all():
        fail(~whole, "simulation.t_end", "must be a whole number of sampling_time intervals")
    path = _PATH_FIELDS
    unique = table.drop_duplicates(subset=list(path)).index.to_numpy()
    for i in unique:
        lane = table.index.get_loc(i)
        k = path_failure(blocks.task, blocks.model, blocks.sim, lane)
        if k >= 0:
            t = k * table.at[i, "sampling_time"]
            fail(
                (table.index == i),
                "trajectory",
                f"the desired path is unreachable or singular (|sin q2| < 1e-6) at t = {t:.6g} s",
            )


def _check_drive(table: pd.DataFrame, fail) -> None:
    """The drive's and joint's cross-field rules (docs/model.md, section 10)."""
    dc = (table["drive_model"] == "dc_motor").to_numpy()
    instant = ((table["law"] == "impulse") & (table["impulse_mode"] == "instant")).to_numpy()
    if (dc & instant).any():
        fail(
            dc & instant,
            "controller.impulse_mode",
            "instant needs an ideal drive: a DC motor (drive.model = dc_motor) cannot deliver "
            "an instantaneous impulse; use controller.impulse_mode = hold",
        )
    max_step = table["max_step"].to_numpy(float)
    for j in (1, 2, 3):
        L = table[f"inductance{j}"].to_numpy(float)
        tau = L / table[f"resistance{j}"].to_numpy(float)
        stiff = dc & (L > 0) & (tau < max_step / 2.5)
        if stiff.any():
            first = int(np.flatnonzero(stiff)[0])
            fail(
                stiff,
                f"drive.inductance{j}",
                f"the electrical time constant L/R = {tau[first]:.3g} s is below "
                f"simulation.max_step / 2.5 = {max_step[first] / 2.5:.3g} s, where explicit RK4 "
                "is unstable; set the inductance to 0 (the current follows the voltage at "
                "once) or simulation.max_step to at most 2.5 L/R",
            )
    given = np.array([table[f"stiffness{j}"].notna().to_numpy() for j in (1, 2, 3)])
    partial = given.any(axis=0) & ~given.all(axis=0)
    if partial.any():
        missing = int(np.flatnonzero(~given[:, np.flatnonzero(partial)[0]])[0]) + 1
        fail(
            partial,
            f"joint.stiffness{missing}",
            "flexible joints need a stiffness on every joint (null on all three: rigid joints)",
        )
    flexible = given[0]
    for j in (1, 2, 3):
        rotor = table[f"gear_ratio{j}"].to_numpy(float) ** 2 * table[
            f"drive_rotor_inertia{j}"
        ].to_numpy(float)
        if (flexible & ~(rotor > 0)).any():
            fail(
                flexible & ~(rotor > 0),
                "joint.stiffness",
                f"flexible joints need a rotor on every joint: give drive.rotor_inertia{j} > 0 "
                "(B = n^2 J_m), or joint.stiffness = null for rigid joints",
            )


# The columns the desired motion depends on: the task, the link lengths (IK) and the samples.
_PATH_FIELDS = (
    *(c for p in params.PARAMS if p.block == "task" for c in p.columns),
    *params.columns_of("arm.length"), "sampling_time", "t_end",
)  # fmt: skip


def _which(table: pd.DataFrame, space: CaseSpace, row: int) -> str:
    if not space.swept:
        return ""
    values = ", ".join(
        f"{p}={plain_value(table[label_column(p)].iloc[row])!r}" for p in space.swept
    )
    return f" (case {int(table['case_id'].iloc[row])}: {values})"


def expand(config: Config, raw: Mapping, source: str, max_cases: int = MAX_CASES) -> CaseSpace:
    """The checked case space of a config: every case validated before anything runs."""
    space = CaseSpace(config, raw, source, max_cases)
    space.check()
    return space


def plain_value(value: Any) -> Any:
    """A numpy scalar or array from a case table as the plain Python value YAML would give."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [plain_value(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value

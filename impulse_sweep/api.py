"""Loading a config into its checked case space: the entry point the CLI and users share."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import config
from .cases import MAX_CASES, CaseSpace, expand, label_column, plain_value
from .config import ConfigError


def load_space(
    path: str | Path, overrides: Sequence[str] = (), max_cases: int = MAX_CASES
) -> CaseSpace:
    """Read a YAML config, apply `--set PATH=VALUE` overrides, expand and check its cases.

    Raises `impulse_sweep.config.ConfigError` naming the file, the field and the rule broken.
    """
    loaded, raw = config.load(Path(path), list(overrides))
    space = expand(loaded, raw, str(path), max_cases)
    _check_optimize(space)
    return space


def _check_optimize(space: CaseSpace) -> None:
    """An optimize section is checked against the sweep's cases by every command."""
    if space.config.optimize is not None:
        from .optimize import check_space

        check_space(space)


def load_case(path: str | Path, case: int = 0, overrides: Sequence[str] = ()) -> CaseSpace:
    """Case `case` of a config's sweep as a one-case space, with `overrides` applied to it.

    `--set sweep...` overrides shape the sweep that numbers the cases; every other override
    then applies to the chosen case, so it may change a swept value too (unlike `load_space`,
    where the sweep would override it).
    """
    source = str(path)
    settings = config.parse_overrides(overrides, source)
    shapes_sweep = [s for s in settings if config.shapes_sweep(s[0])]
    loaded, raw = config.load(Path(path))
    loaded, raw = config.apply(loaded, raw, shapes_sweep, source)
    space = expand(loaded, raw, source)  # the whole sweep checked, as for `run`
    _check_optimize(space)
    if not 0 <= case < space.n_cases:
        raise ConfigError(f"--case {case}: the config has cases 0..{space.n_cases - 1}")
    row = space.cases(np.array([case]))
    pins = [(p, plain_value(row[label_column(p)].iloc[0]), f"case {case}") for p in space.varied]
    rest = [s for s in settings if s not in shapes_sweep]
    single = {k: v for k, v in raw.items() if k != "sweep"}
    loaded, single = config.apply(config.validate(single, source), single, pins + rest, source)
    return expand(loaded, single, source)

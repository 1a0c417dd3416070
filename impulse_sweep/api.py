"""Loading a config into its checked case space: the entry point the CLI and users share."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from . import config
from .cases import MAX_CASES, CaseSpace, expand


def load_space(
    path: str | Path, overrides: Sequence[str] = (), max_cases: int = MAX_CASES
) -> CaseSpace:
    """Read a YAML config, apply `--set PATH=VALUE` overrides, expand and check its cases.

    Raises `impulse_sweep.config.ConfigError` naming the file, the field and the rule broken.
    """
    loaded, raw = config.load(Path(path), list(overrides))
    return expand(loaded, raw, str(path), max_cases)

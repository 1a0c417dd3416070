"""One case, with its trajectory: what `impulse-sweep simulate` prints and writes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .cases import CaseSpace, pack
from .config import ConfigError
from .core import layout
from .core.engine import simulate
from .runner import STATUS_NAMES


@dataclass(frozen=True)
class CaseResult:
    case_id: int
    status: str  # "ok" or "diverged"
    metrics: dict[str, float]  # keyed by layout.METRIC_NAMES (m, rad, N m s)
    trajectory: pd.DataFrame  # one row per sample, columns layout.TRAJECTORY_COLUMNS


def simulate_case(space: CaseSpace, case_id: int = 0) -> CaseResult:
    """Run case `case_id` of a case space and record its trajectory at every sample."""
    if not 0 <= case_id < space.n_cases:
        raise ConfigError(f"--case {case_id}: the config has cases 0..{space.n_cases - 1}")
    blocks = pack(space.cases(np.array([case_id])))
    n_samples = int(blocks.sim[layout.N_SAMPLES, 0])
    metrics = np.empty(layout.N_METRICS)
    trajectory = np.empty((n_samples + 1, layout.N_TRAJECTORY_COLUMNS))
    status = simulate(blocks, metrics, trajectory)
    return CaseResult(
        case_id=case_id,
        status=STATUS_NAMES[status],
        metrics=dict(zip(layout.METRIC_NAMES, metrics.tolist(), strict=True)),
        trajectory=pd.DataFrame(trajectory, columns=list(layout.TRAJECTORY_COLUMNS)),
    )

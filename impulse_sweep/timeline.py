"""Timestamps of a run's stages, for measuring its fixed costs (docs/performance.md).

With IMPULSE_SWEEP_TIMELINE=FILE set, `mark(event)` appends "unix-time pid event" to FILE,
from the parent and from every worker (they inherit the environment); unset, it does nothing.
`python scripts/timeline.py FILE` prints the stages relative to the first mark.
"""

from __future__ import annotations

import os
import time

_FILE = os.environ.get("IMPULSE_SWEEP_TIMELINE")


def mark(event: str) -> None:
    if _FILE:
        with open(_FILE, "a") as handle:  # one short write per line: lines never interleave
            handle.write(f"{time.time():.6f} {os.getpid()} {event}\n")

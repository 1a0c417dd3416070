"""Fault-injection kernels: drop-in replacements for `simulate_many` in `runner.run(kernel=...)`.

A kernel is called as ``kernel(blocks, metrics, status)`` on a block of cases. These misbehave
on the block holding the *trigger* case, the one whose ``payload.force`` is `TRIGGER` N, and
compute every other block with the real engine. They live in an importable module (and the
stateful ones are picklable instances) so that loky and dask workers can run them.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from impulse_sweep.core import engine, layout
from impulse_sweep.core.engine import simulate_many

TRIGGER = 13.0  # payload.force (N) of the case that misbehaves
MESSAGE = "injected fault for payload.force == 13"


def _has_trigger(blocks: layout.Blocks) -> bool:
    return bool(np.any(blocks.loads[layout.PAYLOAD_FORCE] == TRIGGER))


def raise_on_trigger(blocks: layout.Blocks, metrics: np.ndarray, status: np.ndarray) -> None:
    """Raise for any block that holds the trigger case (as a bug in the engine would)."""
    if _has_trigger(blocks):
        raise FloatingPointError(MESSAGE)
    simulate_many(blocks, metrics, status)


@dataclass(frozen=True)
class DieOnTrigger:
    """Kill the worker process (``os._exit``) when it reaches the trigger case.

    Each attempt at the trigger's block appends a line to `log`; the process dies on the first
    `times` attempts (``None``: on every attempt) and computes the block normally afterwards.
    """

    log: Path
    times: int | None = None

    def __call__(self, blocks: layout.Blocks, metrics: np.ndarray, status: np.ndarray) -> None:
        if _has_trigger(blocks):
            with open(self.log, "a") as handle:
                handle.write(f"{os.getpid()}\n")
            if self.times is None or self.attempts() <= self.times:
                os._exit(3)
        simulate_many(blocks, metrics, status)

    def attempts(self) -> int:
        """How many times a process has started the trigger's block."""
        return len(self.log.read_text().splitlines()) if self.log.exists() else 0


@dataclass(frozen=True)
class SlowOnTrigger:
    """Compute normally, but take `seconds` longer on the trigger's block (it finishes last)."""

    seconds: float = 1.0

    def __call__(self, blocks: layout.Blocks, metrics: np.ndarray, status: np.ndarray) -> None:
        if _has_trigger(blocks):
            time.sleep(self.seconds)
        simulate_many(blocks, metrics, status)


def engine_state() -> tuple[int, int, int]:
    """(pid, compiled signatures, on-disk cache misses) of this process's engine kernel."""
    # simulate_many is plain Python around the jitted simulate_lanes, the kernel that compiles.
    kernel = engine.simulate_lanes
    return os.getpid(), len(kernel.overloads), sum(kernel.stats.cache_misses.values())

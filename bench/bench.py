"""Benchmark of impulse-sweep (issue 5, section 1): the four groups of figures, on this machine.

    python bench/bench.py [--quick] [--repeat N] [--settle SECONDS] [--json FILE] [--jobs 2]
                          [--baseline REV [--rounds 3]] [--no-million] [--pareto] [--optimize]

1. ns per dynamics evaluation: `core.dynamics.joint_accelerations` (sin/cos of the link angles,
   M, h, g, tip-force load and the closed-form 3x3 solve) called from a jitted loop over 4,096
   states (q, qd, feedforward torque) taken from a paper case's trajectory, 409,600 calls per
   timing, best of 10. What is timed is the whole loop divided by the number of calls: loading
   a state's 11 inputs from an array, the call (inlined by LLVM) and adding its 3 outputs to an
   accumulator so the work cannot be dropped. Nothing is subtracted. "independent": states
   from the array, so successive calls may overlap in the out-of-order core (a throughput
   figure); "chained": each call's result feeds the next call's angles and rates, as the 4
   stages of an RK4 step do (a latency figure). `link_trig` alone (the 3 sin/cos pairs) is
   timed the same way, for scale. The scalar calls take the arm constants of the case's
   plant (`arm_constants(plant_block, 0)`). The lockstep form the engine uses
   (`accelerations_lanes`: the same formulas over (6, n) state arrays, polynomial sin/cos,
   vectorized by LLVM) reads each lane's own arm from per-lane coefficients P
   (N_COEFFICIENTS, n), built as the engine builds them (`arm_constants_lanes`, then
   `rigid_coefficients`; here every lane has the paper case's plant, which does not change
   the work: the loop never branches on the values); it is timed per call of its block width
   (engine.LANES) and of 4,096 lanes, as ns per evaluation per case.
2. ms per paper case (Ts = 5 ms, max_step = 1 ms, 2 s: 2,000 RK4 steps, trajectory generation,
   control and metrics), single-threaded: `core.engine.simulate_many` on the parameter blocks
   (`cases.pack`) of the paper sweep's 20 Ts = 5 ms cases repeated to whole lockstep blocks
   (320 cases for 64 lanes), best of 15 calls, divided by the number of cases; also one case
   alone (`simulate` on a one-case block, which runs a whole block of copies of it) and
   simulate_many over the 60 cases of configs/paper.yaml as they come. The NumPy reference
   (`tests/naive.py`, imported by path, on each case's blocks by field name) runs 2 of the
   cases once each; their ratio, and the largest relative difference of the metrics of the
   two implementations. Through the public
   entry points too, which do not change with the engine: `runner.run_chunk(space, ids)` on the
   same 20 cases repeated to 80 (found from run_chunk's own result columns), all included (case
   table, kernel, result frame), the kernel part of it (run_chunk's `wall_time_s` column, the
   kernel call's wall time per case) and `space.cases(ids)` (the case table) alone.
2b. ms per case of each plant variant (issue 14, docs/drive.md): group 2's 20 Ts = 5 ms paper
   cases (80, tiled to whole lockstep blocks) with `--set` overrides giving rigid joints (the
   paper), rigid joints with rotors (ideal drive), DC motors (L = 0, and L = 1 mH), flexible
   joints (ideal drive) and flexible joints with DC motors, all held impulses on 1 ms RK4 steps
   but the rigid and geared instant ones; simulate_many, timed in turn over 5 rounds (best of 3
   calls each), the best round of each, and the ratio to rigid.
3. cases/s and peak RSS of 1,000-, 10,000- and 100,000-case sweeps through
   `impulse-sweep run CONFIG -j 2 --quiet` as a subprocess. The configs are generated into a
   temporary directory: configs/paper.yaml (Ts = 5 ms) with an n-case grid of damping.K x
   payload.force. Wall time is the whole command: Python start-up, validation, worker start-up,
   simulation, Parquet parts and merge. Memory: "tree RSS" is the peak over time of the summed
   RSS of the command and all its descendants, polled every 20 ms with psutil (an upper bound:
   pages shared between processes, e.g. the numba/LLVM libraries, count once per process);
   "PSS" is the same peak of the summed proportional set size (shared pages split between the
   processes sharing them, polled every 100 ms: what the tree really costs the machine); "max
   proc RSS" is the largest RSS of any single process of the tree, from the same polls. (Not
   ru_maxrss of wait4() / RUSAGE_CHILDREN: Linux carries the high-water mark across fork and
   exec, so a child of this ~350 MiB script reports at least 350 MiB even for /bin/true.)
   "CPU" is user + system time of the tree (wait4(), which counts the workers the command
   reaped), and "overhead" that CPU minus n times the single-threaded kernel time of group 2.
4. `impulse-sweep run configs/paper.yaml --quiet` wall time, cold (NUMBA_CACHE_DIR pointed at an
   empty temporary directory: numba's user-provided cache locator takes precedence over the
   in-tree __pycache__, so every kernel is compiled) and warm (the same cache directory, a
   fresh --out), plus the bare start-up of the command (`impulse-sweep --help`).
5. With `--baseline REV` (`make bench` passes its BASELINE, fbf5173): the key figures for
   commit REV and for the current code, measured in the same run and interleaved (baseline,
   current, baseline, current, ... for --rounds rounds; each figure the best of its rounds), as
   a Markdown table with the ratio current / baseline. REV's impulse_sweep/ is exported with
   `git archive REV impulse_sweep | tar -x` into the temporary directory at start; each version
   runs in its own processes (PYTHONPATH on its snapshot) with its own numba cache, warmed
   before any timing (the baseline by one untimed paper run, the current code by group 4). The
   figures use only public entry points, so the comparison holds while the engine changes:
   group 2's run_chunk figures, in one persistent `--worker` process per version
   (NUMBA_NUM_THREADS=1) that times `--rounds` x 40 calls (20 with --quick) on request; the
   sweeps of group 3 (10,000 and 100,000 cases; 10,000 with --quick); issue 13's sweep of
   100,000 cases over 4 sampling times (10,000 with --quick): configs/paper.yaml with a grid
   simulation.sampling_time [0.0025, 0.005, 0.01, 0.02] x damping.K x payload.force, a quarter
   of the cases per Ts; group 4's warm run; and the time spent compiling: in each round, for
   each version, a cold `run configs/paper.yaml` on a fresh empty NUMBA_CACHE_DIR, then a warm
   one on the cache it filled, the figure being the best cold minus the best warm. Sweeps of
   100,000 cases or more get at most 2 rounds (each takes about a minute). The case and sweep
   configs are the working tree's, for both versions.
   Then (with or without --baseline) the table "issue 13 targets" (figure | target | baseline
   | current | ratio or value | verdict | busy cores), also in the JSON (`issue13`): the
   run_chunk row above (the paper case, one thread, <= 0.6x; its kernel and case-table parts
   beside), the 4-Ts sweep
   (<= 0.6x), the compile time (<= 1.0x); `-j 2` against `-j 1` of the current code on
   sweep_config's grids of 20,000 and 100,000 cases (20,000 with --quick; per round -j 1 then
   -j 2, best of each; >= 1.4x and >= 1.9x faster); 10^6 cases (a full run only, not with
   --no-million: one run of sweep_config's grid, -j 2, after group 3): group 3's 10^4 and 10^5
   wall times and it, with the marginal cost per case between each pair ("linear" when the
   10^5 -> 10^6 one is at most 1.25x the 10^4 -> 10^5 one), its peak summed tree RSS (<= 1
   GiB; PSS beside) and the parent's (the command's own process) peak RSS against the 10^4
   run's: "streamed" when it grows by less than a quarter of the result table held whole
   (rows x columns x 8 bytes, from the Parquet file's metadata); and group 6's two mix ratios
   (<= 1.3). Without --baseline the baseline rows read n/a.
7. The Pareto front and the best case at scale (`bench_pareto`, also alone with `--pareto`):
   10^6 random rows (uniform objectives rounded to 1e-4, so with ties; 1 % of them diverged,
   their metrics NaN). `results.pareto_mask` on the (n, 2) array of two objectives (the one
   sort) and on three; `results.pareto_front` on the DataFrame (the ok rows, the front, sorted)
   and `results.best` with one constraint, each the best of 3 in this process.
8. `optimize` against `run` of the same cases (`bench_optimize`, also alone with `--optimize`):
   configs/paper-fit.yaml with a budget of 21,000 cases (50 generations of 105 candidates x 4
   scenarios), then `runner.run` of exactly the cases it simulated (a CaseTable), both on one
   thread in this process: CPU seconds, best of 3, and their ratio (issue 10's target: at most
   1.3); the kernel's share; whether the metric bits agree; the wall time of each on all cores.

Engine internals: groups 1-2 call the engine's internals directly, in their parameter-block
form (79b36b8 on; accelerations_lanes on per-lane coefficients P, 477f2fe on): `cases.pack`
(a case table -> `core.layout.Blocks` of (field, case) arrays), `core.dynamics`
(arm_constants(arm_block, i), arm_constants_lanes, rigid_coefficients, joint_accelerations,
link_trig, accelerations_lanes(P, X, E, C, out)) and `core.engine` (simulate(blocks, metrics,
trajectory), simulate_many(blocks, metrics, status)). The flat parameter rows of earlier
engines (`cases.params_of`, up to fbf5173) are not supported any more. Where an internal is
missing or no longer fits (its call raises AttributeError, TypeError, a numba typing error,
...), its row reads "n/a (internals changed)" and the reason is kept in the JSON
(`internals_changed`); the public figures and groups 3-5 do not depend on them (group 5 times
both versions through public entry points only).

Snapshot and numba caches: the script first copies impulse_sweep/ into a temporary directory
and re-executes itself with PYTHONPATH pointing there, so every figure measures the same code
even if the tree is edited during the run. Its own kernels (groups 1-2) compile into a private
NUMBA_CACHE_DIR; the subprocesses of groups 3-4 use another one, empty before the cold run of
group 4, which runs first and so warms it for group 3. The repository's __pycache__ is never
read or written. A measurement during which numba wrote new cache files (it compiled) is
flagged.

Testing this script: IMPULSE_BENCH_SCALE=0.01 multiplies the case count of every sweep of
groups 3 and 5 and the issue-13 rows (not the figures' meaning: only to check the script runs,
quickly; the row names give the counts run).

Background load: the machine may be shared. For each measurement the script records the CPU
time used by other processes (system-wide busy time minus this script's and the command's) as
an average number of busy cores; the tables flag measurements where it exceeds 0.1 core.
Subprocess figures are the minimum over --repeat runs (default 1; warm paper runs: 5). On a
shared machine, --settle SECONDS waits before each measurement (up to that long) until other
processes use less than 0.1 core.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numba
import numpy as np
import psutil
import pyarrow.parquet as pq
import yaml

# The package is imported by `load_package`, after the re-exec onto the snapshot. The engine's
# internals (everything but load_space and run_chunk) may be missing or changed: None then.
impulse_sweep = load_space = run_chunk = pack = L = engine = dynamics = None
arm_constants = joint_accelerations = link_trig = simulate = simulate_many = None
arm_constants_lanes = rigid_coefficients = accelerations_lanes = None  # the lockstep form

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper.yaml"
SWEEP_SIZES = (1_000, 10_000, 100_000)
SAMPLING_TIMES = [0.0025, 0.005, 0.01, 0.02]  # issue 13's sweep over 4 sampling times
SCALING_TARGETS = {20_000: 1.4, 100_000: 1.9}  # -j 2 against -j 1: at least this much faster
MILLION = 1_000_000
LONG_SWEEP, LONG_ROUNDS = 100_000, 2  # sweeps this long get at most LONG_ROUNDS rounds
GiB = 1024**3
MiB = 1024**2
BUSY = 0.1  # background cores above which a measurement is flagged
TARGETS = {
    "ms_per_paper_case": 0.3,
    "paper_warm_s": 3.0,
    "paper_cold_s": 20.0,
    "sweep_100k_s": 40.0,
    "sweep_100k_rss_gib": 1.0,
}


def scaled(n: int, multiple: int = 1) -> int:
    """n cases times IMPULSE_BENCH_SCALE (default 1; only for testing this script quickly), a
    multiple of `multiple` and at least that."""
    scale = float(os.environ.get("IMPULSE_BENCH_SCALE", "1"))
    return max(multiple, round(n * scale / multiple) * multiple)


def rounds_for(n: int, rounds: int) -> int:
    """Rounds of an interleaved comparison of n-case sweeps: at most LONG_ROUNDS when long."""
    return min(rounds, LONG_ROUNDS) if n >= scaled(LONG_SWEEP) else rounds


PUBLIC_CASES = 80  # group 2 through run_chunk: the 20 Ts = 5 ms paper cases, 4 times
NA = "n/a (internals changed)"
# What an engine internal raises when it is gone or its signature or layout changed.
INTERNAL_ERRORS = (
    AttributeError, ImportError, KeyError, IndexError, TypeError, ValueError,
    numba.core.errors.NumbaError,
)  # fmt: skip
CHANGED: list[str] = []  # the internals that were missing or failed, for the report


def _internal(module: str, name: str | None = None):
    """module (or its attribute name), or None, noted in CHANGED, where it does not exist."""
    try:
        found = importlib.import_module(module)
        return found if name is None else getattr(found, name)
    except (ImportError, AttributeError) as error:
        CHANGED.append(f"{module}{'.' + name if name else ''}: {type(error).__name__}: {error}")
        return None


def internal(fn):
    """fn(), or None, noted in CHANGED, where the engine internals it uses are gone or changed."""
    try:
        return fn()
    except INTERNAL_ERRORS as error:
        first_line = str(error).split("\n")[0]
        CHANGED.append(f"{type(error).__name__}: {first_line}")
        return None


def load_package() -> None:
    """Import impulse_sweep (the snapshot) into this module's globals, where the jitted loops
    below find `joint_accelerations` and `link_trig` when they compile. Only `load_space` and
    `run_chunk` are required; the engine internals are None where they do not exist."""
    global impulse_sweep, load_space, run_chunk, pack, L, engine, dynamics
    global arm_constants, joint_accelerations, link_trig, simulate, simulate_many
    global arm_constants_lanes, rigid_coefficients, accelerations_lanes
    import impulse_sweep
    from impulse_sweep.api import load_space
    from impulse_sweep.runner import run_chunk

    pack = _internal("impulse_sweep.cases", "pack")
    L = _internal("impulse_sweep.core.layout")
    engine = _internal("impulse_sweep.core.engine")
    dynamics = _internal("impulse_sweep.core.dynamics")
    if dynamics is not None:
        d = "impulse_sweep.core.dynamics"
        arm_constants = _internal(d, "arm_constants")
        arm_constants_lanes = _internal(d, "arm_constants_lanes")
        rigid_coefficients = _internal(d, "rigid_coefficients")
        joint_accelerations = _internal(d, "joint_accelerations")
        link_trig = _internal(d, "link_trig")
        accelerations_lanes = _internal(d, "accelerations_lanes")
    if engine is not None:
        simulate = _internal("impulse_sweep.core.engine", "simulate")
        simulate_many = _internal("impulse_sweep.core.engine", "simulate_many")


# ------------------------------------------------------------------ background load


def busy_cpu_s() -> float:
    """System-wide busy CPU seconds since boot (all cores; idle, iowait and steal excluded)."""
    t = psutil.cpu_times()
    return t.user + t.nice + t.system + getattr(t, "irq", 0.0) + getattr(t, "softirq", 0.0)


def self_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


SETTLE = {"seconds": 0.0}  # --settle: how long to wait for a quiet machine before a measurement


def settle() -> None:
    """Wait (up to --settle seconds) until other processes keep less than BUSY cores busy."""
    deadline = time.monotonic() + SETTLE["seconds"]
    while time.monotonic() < deadline:
        with Background() as bg:
            time.sleep(1.0)
        if bg.cores < BUSY:
            return


class Background:
    """Average number of cores other processes kept busy while the block ran."""

    def __enter__(self):
        self.t0, self.busy0, self.self0 = time.perf_counter(), busy_cpu_s(), self_cpu_s()
        self.children_cpu = 0.0  # CPU of waited-for commands, added by `measure`
        return self

    def __exit__(self, *exc):
        wall = time.perf_counter() - self.t0
        other = busy_cpu_s() - self.busy0 - (self_cpu_s() - self.self0) - self.children_cpu
        self.cores = max(other, 0.0) / max(wall, 1e-9)
        return False


# ------------------------------------------------------------------ 1. dynamics evaluations


@numba.njit(nogil=True)
def _dynamics_independent(k, states, repeats):
    acc = 0.0
    for _ in range(repeats):
        for i in range(states.shape[0]):
            s = states[i]
            a1, a2, a3 = joint_accelerations(
                k, s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10]
            )
            acc += a1 + a2 + a3
    return acc


@numba.njit(nogil=True)
def _dynamics_chained(k, s, n):
    q1, q2, q3, w1, w2, w3 = s[0], s[1], s[2], s[3], s[4], s[5]
    for _ in range(n):
        a1, a2, a3 = joint_accelerations(k, q1, q2, q3, w1, w2, w3, s[6], s[7], s[8], s[9], s[10])
        # The next call waits for this one (angles and rates), as the stages of an RK4 step do.
        q1, q2, q3 = s[0] + 1e-9 * a1, s[1] + 1e-9 * a2, s[2] + 1e-9 * a3
        w1, w2, w3 = s[3] + 1e-9 * a1, s[4] + 1e-9 * a2, s[5] + 1e-9 * a3
    return q1 + q2 + q3 + w1 + w2 + w3


@numba.njit(nogil=True)
def _lanes(P, X, E, C, out, repeats):
    acc = 0.0
    for _ in range(repeats):
        accelerations_lanes(P, X, E, C, out)
        acc += out[3, 0]
    return acc


@numba.njit(nogil=True)
def _trig_only(states, repeats):
    acc = 0.0
    for _ in range(repeats):
        for i in range(states.shape[0]):
            s = states[i]
            c1, s1, c2, s2, c3, s3 = link_trig(s[0], s[1], s[2])
            acc += c1 + s1 + c2 + s2 + c3 + s3
    return acc


def best_of(fn, repeats: int = 5) -> float:
    """Minimum wall time of fn() over `repeats` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def lanes_of(blocks, columns):
    """The cases (lanes) `columns` of parameter blocks, as contiguous (field, case) blocks."""
    columns = np.asarray(columns, dtype=np.int64)
    return type(blocks)(*(np.ascontiguousarray(block[:, columns]) for block in blocks))


def paper_blocks() -> tuple:
    """Parameter blocks of the paper sweep: all 60 cases, and the 20 cases with Ts = 5 ms."""
    table = load_space(PAPER).table()
    blocks = internal(lambda: pack(table))
    if blocks is None:
        return None, None
    fast = np.flatnonzero(table["sampling_time"].to_numpy() == 0.005)
    return blocks, internal(lambda: lanes_of(blocks, fast))


def case_of(blocks, i: int) -> dict:
    """Case i of parameter blocks as tests/naive.py takes it: {block: {field: value}}."""
    return {
        name: {field: float(block[f, i]) for f, field in enumerate(fields)}
        for name, block, fields in zip(blocks._fields, blocks, L.BLOCK_FIELDS, strict=True)
    }


def lane_coefficients(arm_block, width: int) -> np.ndarray:
    """P (N_COEFFICIENTS, width) of `accelerations_lanes`: lane 0 of arm_block in every lane,
    built as the engine builds its per-lane plant coefficients."""
    arms = np.ascontiguousarray(np.repeat(arm_block[:, :1], width, axis=1))
    K = np.empty((width, dynamics.N_CONSTANTS))
    arm_constants_lanes(arms, K)
    P = np.empty((dynamics.N_COEFFICIENTS, width))
    rigid_coefficients(K, P)
    return P


def dynamics_states(blocks) -> tuple:
    """States (q, qd, tau) of case 0's own trajectory, tiled to 4,096; its plant's constants."""
    trajectory = np.empty((int(blocks.sim[L.N_SAMPLES, 0]) + 1, L.N_TRAJECTORY_COLUMNS))
    simulate(blocks, np.empty(L.N_METRICS), trajectory)
    col = {name: i for i, name in enumerate(L.TRAJECTORY_COLUMNS)}
    samples = trajectory[:-1]  # the last sample has no torque
    pick = np.arange(4096) % len(samples)
    states = np.zeros((len(pick), 11))
    states[:, 0:3] = samples[pick, col["q1"] : col["q1"] + 3]
    states[:, 3:6] = samples[pick, col["qd1"] : col["qd1"] + 3]
    states[:, 6:9] = samples[pick, col["tau_ff1"] : col["tau_ff1"] + 3]
    states[:, 10] = -blocks.loads[L.PAYLOAD_FORCE, 0]  # tip force (0, -W)
    return states, arm_constants(blocks.plant, 0)


def bench_dynamics(blocks) -> dict:
    """Group 1 on case 0 of `blocks`; a figure is None where the internals it calls are gone
    or changed."""
    found = None if blocks is None else internal(lambda: dynamics_states(blocks))
    states, k = found if found is not None else (None, None)
    repeats = 100
    n = 4096
    calls = n * repeats
    independent = chained = trig = None
    lanes: dict = {}
    settle()
    with Background() as bg:
        if states is not None:
            independent = internal(
                lambda: best_of(lambda: _dynamics_independent(k, states, repeats), 10)
            )
            chained = internal(lambda: best_of(lambda: _dynamics_chained(k, states[0], calls), 10))
            trig = internal(lambda: best_of(lambda: _trig_only(states, repeats), 10))
            # (6, n) states, (5, n) torque and force, (3, n) C
            for width in (lanes_of_engine(), n):
                X = np.ascontiguousarray(states[:width, 0:6].T)
                E = np.ascontiguousarray(states[:width, 6:11].T)
                C = np.zeros((3, width))
                out = np.empty((6, width))
                reps = calls // width
                P = internal(lambda: lane_coefficients(blocks.plant, width))  # noqa: B023
                t = None
                if P is not None:
                    t = internal(lambda: best_of(lambda: _lanes(P, X, E, C, out, reps), 10))  # noqa: B023
                lanes[width] = None if t is None else t / (reps * width) * 1e9

    def ns(t):
        return None if t is None else t / calls * 1e9

    return {
        "ns_per_eval_independent": ns(independent),
        "ns_per_eval_chained": ns(chained),
        "ns_per_link_trig": ns(trig),
        "ns_per_lane_eval_lockstep": lanes,  # lanes per call -> ns per case evaluation
        "calls_per_timing": calls,
        "background_cores": bg.cores,
    }


def lanes_of_engine() -> int:
    """Cases the engine advances in lockstep (1 for a scalar engine)."""
    return int(getattr(engine, "LANES", 1))


# ------------------------------------------------------------------ 2. one paper case


def load_reference():
    """tests/naive.py, the plain NumPy reference, imported by path."""
    spec = importlib.util.spec_from_file_location("naive", ROOT / "tests" / "naive.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def paper_case_ids(space) -> np.ndarray:
    """PUBLIC_CASES case ids: the 20 Ts = 5 ms cases of the paper sweep, repeated, picked
    from run_chunk's own output (documented result columns only); also warms the kernels."""
    frame = run_chunk(space, np.arange(len(space), dtype=np.int64))
    ids = frame["case_id"].to_numpy()[frame["sampling_time"].to_numpy() == 0.005]
    return np.resize(ids, PUBLIC_CASES).astype(np.int64)


def time_public(space, ids: np.ndarray, calls: int) -> dict:
    """The paper cases through the public entry points, best of `calls`, seconds per case:
    run_chunk(space, ids) whole (case table, kernel, result frame), the kernel part of it (its
    own wall_time_s column) and the case table alone (space.cases(ids))."""
    total, kernel, table, status = [], [], [], {}
    for _ in range(calls):
        t0 = time.perf_counter()
        space.cases(ids)
        table.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        frame = run_chunk(space, ids)
        total.append(time.perf_counter() - t0)
        kernel.append(float(frame["wall_time_s"].iloc[0]))
        status = frame["status"].value_counts().to_dict()
    n = len(ids)
    return {
        "run_chunk_s_per_case": min(total) / n,
        "kernel_s_per_case": min(kernel),
        "case_table_s_per_case": min(table) / n,
        "status": {str(k): int(v) for k, v in status.items()},
    }


def bench_case(all60, paper) -> dict:
    """Group 2 on parameter blocks (all 60 paper cases, the 20 with Ts = 5 ms); a figure is
    None where the internals it calls are gone or changed."""

    def run(blocks):
        n = blocks.sim.shape[1]
        metrics = np.empty((n, L.N_METRICS))
        status = np.empty(n, dtype=np.int64)
        simulate_many(blocks, metrics, status)
        return metrics, status

    space = load_space(PAPER)
    ids = paper_case_ids(space)
    first = None if paper is None else internal(lambda: run(paper))
    n_paper = 0 if first is None else len(first[1])
    if first is not None:
        assert (first[1] == L.STATUS_OK).all(), "a paper case diverged"
    lanes = lanes_of_engine()
    width = math.lcm(n_paper, lanes) if first is not None else 0  # 320 cases for 64 lanes
    engine_s = engine60 = single = None
    settle()
    with Background() as bg:
        public = time_public(space, ids, 15)
        if first is not None:
            tiled = lanes_of(paper, np.arange(width) % n_paper)
            engine_s = internal(lambda: best_of(lambda: run(tiled), 15) / width)
            engine60 = internal(lambda: best_of(lambda: run(all60), 15) / all60.sim.shape[1])
            one = lanes_of(paper, [0])  # simulate runs case 0, in a block of its copies
            no_trajectory = internal(lambda: np.empty((0, L.N_TRAJECTORY_COLUMNS)))
            single = internal(
                lambda: best_of(lambda: simulate(one, np.empty(L.N_METRICS), no_trajectory), 15)
            )

    times, worst = [], None
    with Background() as bg_ref:
        if first is not None:
            naive = load_reference()
            for i in (0, n_paper - 1):  # K = 0 and K = 1.9
                t0 = time.perf_counter()
                found = internal(lambda: naive.simulate(case_of(paper, i)))  # noqa: B023
                if found is None:
                    times, worst = [], None
                    break
                times.append(time.perf_counter() - t0)
                ref = found[0]
                rel = np.abs(ref - first[0][i]) / np.maximum(np.abs(ref), 1e-300)
                worst = max(worst or 0.0, float(np.max(rel)))
    reference = float(np.mean(times)) if times else None
    steps = None
    if first is not None:
        steps = internal(lambda: int(paper.sim[L.N_SAMPLES, 0] * paper.sim[L.N_SUB, 0]))

    def ms(t):
        return None if t is None else t * 1e3

    return {
        "lanes": lanes,
        "cases_per_timing": width,
        "ms_per_paper_case_jit": ms(engine_s),
        "ms_one_case_alone_jit": ms(single),
        "ms_per_case_paper_sweep60_jit": ms(engine60),
        "ms_per_paper_case_reference": ms(reference),
        "reference_cases_timed": len(times),
        "ratio_reference_over_jit": None if None in (reference, engine_s) else reference / engine_s,
        "max_rel_diff_jit_vs_reference": worst,
        "rk4_steps_per_case": steps,
        "ns_per_rk4_step_jit": None if None in (engine_s, steps) else engine_s / steps * 1e9,
        "public_cases_per_timing": len(ids),
        "ms_per_paper_case_run_chunk": public["run_chunk_s_per_case"] * 1e3,
        "ms_per_paper_case_run_chunk_kernel": public["kernel_s_per_case"] * 1e3,
        "ms_per_paper_case_case_table": public["case_table_s_per_case"] * 1e3,
        "run_chunk_status": public["status"],
        "background_cores": bg.cores,
        "background_cores_reference": bg_ref.cores,
    }


# ------------------------------------------------------------------ 2b. plant variants

# The drive of configs/drive.yaml, joints of about a Harmonic Drive's stiffness, and an I of
# eq. 20 (a fifth of B) for which the held impulse law is stable on those springs at 5 ms.
_GEARS = ["drive.gear_ratio=[160, 100, 50]", "drive.rotor_inertia=[5.55e-5, 3.35e-5, 1.75e-5]",
          "drive.friction=1e-5"]  # fmt: skip
_MOTOR = ["drive.model=dc_motor", "drive.torque_constant=0.0603", "drive.back_emf=0.0603",
          "drive.resistance=1.16", "drive.voltage_limit=48",
          "controller.impulse_mode=hold"]  # fmt: skip
_SPRINGS = ["joint.stiffness=[2e4, 1e4, 3e3]", "joint.damping=[16.9, 5.8, 1.2]",
            "controller.impulse_mode=hold",
            "controller.rotor_inertia=[0.28, 0.067, 0.0088]"]  # fmt: skip
MODES = {
    "rigid (the paper)": [],
    "rigid + rotors, ideal drive": _GEARS,
    "rigid + DC motors, L = 0": _GEARS + _MOTOR,
    "rigid + DC motors, L = 1 mH": _GEARS + _MOTOR + ["drive.inductance=1e-3"],
    "flexible, ideal drive": _GEARS + _SPRINGS,
    "flexible + DC motors, L = 1 mH": _GEARS + _SPRINGS + _MOTOR + ["drive.inductance=1e-3"],
}


def bench_modes(rounds: int = 5) -> dict:
    """Group 2b: ms per case of each plant variant; None where the internals are gone.

    The variants are timed in turn, `rounds` times over (each the best of 3 calls), and each
    keeps its best round, so that a busy moment of a shared machine hits all of them alike.
    """
    out: dict = {}
    work = {}
    for name, overrides in MODES.items():
        space = internal(lambda: load_space(  # noqa: B023
            PAPER, [*overrides, "sweep.grid.simulation.sampling_time=[0.005]"]))  # noqa: B023  # fmt: skip
        blocks = None if space is None else internal(lambda: pack(space.table()))  # noqa: B023
        if blocks is None:
            out[name] = None
            continue
        n = blocks.sim.shape[1]
        width = math.lcm(n, lanes_of_engine())
        tiled = lanes_of(blocks, np.arange(width) % n)
        work[name] = (tiled, np.empty((width, L.N_METRICS)), np.empty(width, dtype=np.int64))
    best: dict = {name: math.inf for name in work}
    settle()
    with Background() as bg:
        for _ in range(rounds):
            for name, (tiled, metrics, status) in work.items():
                t = internal(lambda: best_of(  # noqa: B023
                    lambda: simulate_many(tiled, metrics, status), 3))  # noqa: B023  # fmt: skip
                if t is not None:
                    best[name] = min(best[name], t / tiled.sim.shape[1])
    for name, (_, _, status) in work.items():
        ok = bool((status == L.STATUS_OK).all())
        t = best[name]
        out[name] = None if math.isinf(t) else {"ms_per_case": t * 1e3, "all_ok": ok}
    out["background_cores"] = bg.cores
    return out


def print_modes(modes: dict) -> None:
    rigid = (modes.get("rigid (the paper)") or {}).get("ms_per_case")
    rows = []
    for name in MODES:
        found = modes.get(name)
        if found is None:
            rows.append((name, NA))
            continue
        ratio = "" if rigid is None else f"  {found['ms_per_case'] / rigid:5.2f}x rigid"
        flag = "" if found["all_ok"] else "  (some diverged: cheaper)"
        rows.append((name, fmt(found["ms_per_case"], "8.3f", "ms/case") + ratio + flag))
    title = "2b. one paper case per plant variant (Ts 5 ms, 1 ms RK4 steps, 2 s), one thread"
    print(table(title, rows, [modes["background_cores"]]), flush=True)


# ------------------------------------------------------------------ subprocess measurement


def command_path() -> str:
    local = Path(sys.executable).with_name("impulse-sweep")
    return str(local) if local.exists() else (shutil.which("impulse-sweep") or "impulse-sweep")


class CommandFailed(RuntimeError):
    """A measured command (or a comparison worker) exited with an error."""


def measure(cmd: list[str], env: dict, log: Path) -> dict:
    """Run cmd: wall time, peak tree RSS, PSS, process RSS and the command's own (the
    parent's) RSS (polled), CPU (wait4)."""
    settle()
    peak = {"rss": 0, "pss": 0, "proc": 0, "procs": 0, "root": 0}
    stop = threading.Event()
    started = time.time()
    with Background() as bg, open(log, "w") as out:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)

        def poll() -> None:
            try:
                root = psutil.Process(proc.pid)
            except psutil.NoSuchProcess:
                return
            tick = 0
            while not stop.is_set():
                try:
                    procs = [root, *root.children(recursive=True)]
                except psutil.NoSuchProcess:
                    return
                rss = pss = 0
                full = tick % 5 == 0  # PSS reads smaps (~4 ms a process): every 100 ms
                for p in procs:
                    try:
                        if full:
                            info = p.memory_full_info()
                            pss += info.pss
                        else:
                            info = p.memory_info()
                        rss += info.rss
                        peak["proc"] = max(peak["proc"], info.rss)
                        if p is root:
                            peak["root"] = max(peak["root"], info.rss)
                    except (psutil.NoSuchProcess, psutil.AccessDenied):
                        pass
                peak["rss"] = max(peak["rss"], rss)
                peak["pss"] = max(peak["pss"], pss)
                peak["procs"] = max(peak["procs"], len(procs))
                tick += 1
                stop.wait(0.02)

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        _, status, usage = os.wait4(proc.pid, 0)  # CPU of the command and its reaped tree
        wall = time.perf_counter() - t0
        stop.set()
        poller.join()
        proc.returncode = os.waitstatus_to_exitcode(status)
        bg.children_cpu = usage.ru_utime + usage.ru_stime
    if proc.returncode != 0:
        raise CommandFailed(
            f"bench: {' '.join(cmd)} failed ({proc.returncode}):\n{log.read_text()}"
        )
    return {
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_tree_rss_bytes": peak["rss"],
        "peak_tree_pss_bytes": peak["pss"],
        "max_process_rss_bytes": peak["proc"],
        "peak_parent_rss_bytes": peak["root"],
        "max_processes": peak["procs"],
        "background_cores": bg.cores,
        "numba_cache_writes": cache_writes(env, started),
    }


def cache_writes(env: dict, since: float) -> int:
    """Files numba wrote to env's cache directory since `since` (it compiled something)."""
    files = Path(env["NUMBA_CACHE_DIR"]).rglob("*.nb[ci]")
    return sum(1 for f in files if f.stat().st_mtime >= since)


def best_run(runs: list[dict]) -> dict:
    """The fastest of several runs, with every run's wall time kept."""
    best = dict(min(runs, key=lambda r: r["wall_s"]))
    best["runs_wall_s"] = [r["wall_s"] for r in runs]
    return best


def statuses(out: Path) -> dict[str, int]:
    column = pq.read_table(out / "cases.parquet", columns=["status"])["status"].to_pylist()
    return {name: column.count(name) for name in sorted(set(column))}


# ------------------------------------------------------------------ 3. sweeps


def grid_shape(n: int) -> tuple[int, int]:
    """n = a * b, b the largest divisor <= sqrt(n): 1,000 = 40 x 25, 100,000 = 400 x 250."""
    b = math.isqrt(n)
    while n % b:
        b -= 1
    return n // b, b


def sweep_config(n: int, directory: Path, sampling_times: list[float] | None = None) -> Path:
    """configs/paper.yaml (Ts = 5 ms) with an n-case grid of damping.K x payload.force; with
    sampling_times, simulation.sampling_time x a grid of n / len(sampling_times) cases."""
    raw = yaml.safe_load(PAPER.read_text())
    grid: dict = {}
    name = f"bench{n}"
    if sampling_times:
        grid["simulation.sampling_time"] = list(sampling_times)
        name += f"-ts{len(sampling_times)}"
    n_k, n_force = grid_shape(n // len(sampling_times or [0]))
    grid["damping.K"] = {"linspace": [0.0, 1.9, n_k]}
    grid["payload.force"] = {"linspace": [0.0, 40.0, n_force]}
    raw["name"] = name
    raw["sweep"] = {"grid": grid}
    path = directory / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def bench_sweeps(sizes, work: Path, env: dict, jobs: int, repeat: int, case_s: float) -> dict:
    results = []
    for n in sizes:
        config = sweep_config(n, work)
        runs = []
        for i in range(repeat):
            out = work / f"out{n}-{i}"
            cmd = [command_path(), "run", str(config), "--out", str(out), "-j", str(jobs), "-q"]
            run = measure(cmd, env, work / f"run{n}-{i}.log")
            run["status"] = statuses(out)
            shutil.rmtree(out)
            runs.append(run)
        best = best_run(runs)
        best.update({"n_cases": n, "cases_per_s": n / best["wall_s"]})
        best["overhead_cpu_s"] = best["cpu_s"] - n * case_s
        results.append(best)
    n = np.array([r["n_cases"] for r in results], float)
    t = np.array([r["wall_s"] for r in results])
    slope, intercept = np.polyfit(n, t, 1)
    return {
        "jobs": jobs,
        "runs": results,
        "fit_fixed_s": float(intercept),
        "fit_us_per_case": float(slope * 1e6),
        "fit_cases_per_s": float(1.0 / slope),
    }


# ------------------------------------------------------------------ 4. the paper sweep


def paper_command(out: Path) -> list[str]:
    return [command_path(), "run", str(PAPER), "--quiet", "--out", str(out)]


def bench_paper_cold(work: Path, env: dict, repeat: int) -> dict:
    """The paper sweep with an empty numba cache; the last run's cache stays in env's dir."""
    runs = []
    for i in range(repeat):
        cache = work / f"numba-cache-{i}"
        assert not cache.exists(), "the numba cache of a cold run must be empty"
        env["NUMBA_CACHE_DIR"] = str(cache)
        run = measure(paper_command(work / f"paper-cold{i}"), env, work / f"paper-cold{i}.log")
        run["status"] = statuses(work / f"paper-cold{i}")
        runs.append(run)
    return best_run(runs)


def bench_paper_warm(work: Path, env: dict, repeat: int = 5) -> dict:
    runs = [
        measure(paper_command(work / f"paper-warm{i}"), env, work / f"paper-warm{i}.log")
        for i in range(repeat)
    ]
    helps = [measure([command_path(), "--help"], env, work / "help.log") for _ in range(repeat)]
    best = best_run(runs)
    best["median_wall_s"] = float(np.median(best["runs_wall_s"]))
    best["startup"] = best_run(helps)
    return best


# ------------------------------------------------------------------ 6. lockstep mixes


MIX_CASES = 4096
_MIX_BASE = ["sweep={}", "simulation.sampling_time=0.005", "payload.force=20"]
_MIX_SAMPLE = "sweep.sample={{n: {n}, method: random, params: {{{params}}}}}"
_ONE_PLANT = "payload.force: {uniform: [0, 40]}"
_OWN_PLANT = (
    "payload.force: {uniform: [0, 40]}, plant.mass1: {uniform: [4.05, 4.95]}, "
    "plant.mass2: {uniform: [3.42, 4.18]}, plant.mass3: {uniform: [2.88, 3.52]}, "
    "plant.inertia3: {uniform: [0.09, 0.11]}"
)
_GAINS = ["controller.kp=[300, 200, 50]", "controller.kd=[30, 20, 3]", "controller.omega=20"]
_ALL_LAWS = "controller.law: {choice: [impulse, feedforward, pid, computed_torque]}"


def mix_spaces(n: int = MIX_CASES) -> dict:
    """The case spaces of group 6: each pair differs only in what varies per lane."""
    config = str(PAPER)

    def space(params: str, extra=()):
        return load_space(config, [*_MIX_BASE, *extra, _MIX_SAMPLE.format(n=n, params=params)])

    return {
        "one plant": space(_ONE_PLANT),
        "every case its own plant": space(_OWN_PLANT),
        "one law (impulse)": space(_ONE_PLANT, _GAINS),
        "all four laws mixed": space(f"{_ONE_PLANT}, {_ALL_LAWS}", _GAINS),
    }


def bench_mixes(rounds: int = 3) -> dict:
    """Kernel seconds per case (run_chunk's wall_time_s) of 4,096 cases per space, the spaces
    interleaved each round, best of `rounds`; the ratios are the issues' targets (<= 1.3)."""
    spaces = mix_spaces()
    ids = np.arange(MIX_CASES)
    for space in spaces.values():
        run_chunk(space, ids[:32])  # compile outside the timing
    best = dict.fromkeys(spaces, math.inf)
    background = []
    for _ in range(rounds):
        for name, space in spaces.items():
            settle()
            with Background() as bg:
                frame = run_chunk(space, ids)
            background.append(bg.cores)
            best[name] = min(best[name], float(frame["wall_time_s"].iloc[0]))
    return {
        "background_cores": max(background),
        "ms_per_case": {k: v * 1e3 for k, v in best.items()},
        "own_plant_over_one": best["every case its own plant"] / best["one plant"],
        "mixed_laws_over_one": best["all four laws mixed"] / best["one law (impulse)"],
    }


def print_mixes(mix: dict) -> None:
    print(f"6. lockstep mixes ({MIX_CASES:,} paper cases, Ts = 5 ms, kernel ms per case)")
    for name, ms in mix["ms_per_case"].items():
        print(f"   {name:28s} {ms:.4f}")
    print(f"   own plant / one plant: {mix['own_plant_over_one']:.3f} (target <= 1.3)")
    print(f"   four laws / one law:   {mix['mixed_laws_over_one']:.3f} (target <= 1.3)\n")


# ------------------------------------------------------------------ 5. against a baseline commit


def export_baseline(rev: str, work: Path) -> tuple[str, Path]:
    """impulse_sweep/ of commit `rev` (git archive | tar -x) into work/baseline: its short hash
    and the directory to put on PYTHONPATH."""
    git = dict(capture_output=True, text=True, cwd=ROOT)
    found = subprocess.run(["git", "rev-parse", "--verify", "--short", f"{rev}^{{commit}}"], **git)
    if found.returncode != 0:
        sys.exit(f"bench: --baseline {rev}: not a commit of this repository")
    commit = found.stdout.strip()
    src = work / "baseline"
    src.mkdir()
    archive = subprocess.Popen(
        ["git", "archive", commit, "impulse_sweep"], stdout=subprocess.PIPE, cwd=ROOT
    )
    untar = subprocess.run(["tar", "-x", "-C", str(src)], stdin=archive.stdout)
    archive.stdout.close()
    if archive.wait() != 0 or untar.returncode != 0 or not (src / "impulse_sweep").is_dir():
        sys.exit(f"bench: --baseline {rev}: could not export impulse_sweep/ of {commit}")
    return commit, src


class Worker:
    """This script with --worker on one version's snapshot (PYTHONPATH) and numba cache: it
    answers each request with the timings of `time_public`, one JSON line, so that two versions
    are timed in turn while both stay loaded and warm."""

    def __init__(self, src: Path, env: dict, log: Path):
        self.src, self.log_path = src, log
        self.log = open(log, "w")
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, text=True,
            env=dict(env, NUMBA_NUM_THREADS="1"), cwd=ROOT,
        )  # fmt: skip

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            self.log.flush()
            raise CommandFailed(
                f"bench: the worker on {self.src} died:\n{self.log_path.read_text()}"
            )
        return json.loads(line)

    def ready(self) -> None:
        """Wait for the worker's warm-up (compile or cache load, one untimed run)."""
        package = Path(self._read()["package"])
        assert package.is_relative_to(self.src), f"worker runs {package}, not {self.src}"

    def cpu_s(self) -> float:
        t = psutil.Process(self.proc.pid).cpu_times()
        return t.user + t.system

    def time(self, calls: int) -> dict:
        settle()
        with Background() as bg:
            cpu0 = self.cpu_s()
            self.proc.stdin.write(json.dumps({"calls": calls}) + "\n")
            self.proc.stdin.flush()
            answer = self._read()
            bg.children_cpu = self.cpu_s() - cpu0
        answer["background_cores"] = bg.cores
        return answer

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        self.proc.wait()
        self.log.close()


def worker() -> int:
    """--worker: time the public entry points of the package on PYTHONPATH, on request."""
    reply = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # anything else written to stdout goes to the log, not into the replies
    load_package()
    space = load_space(PAPER)
    ids = paper_case_ids(space)  # also the warm-up: compiles or loads this version's kernels
    time_public(space, ids, 1)
    print(json.dumps({"package": impulse_sweep.__file__}), file=reply, flush=True)
    for line in sys.stdin:
        print(
            json.dumps(time_public(space, ids, json.loads(line)["calls"])), file=reply, flush=True
        )
    return 0


def figure(
    name: str, unit: str, runs: dict[str, list[dict]], key: str, scale: float, ident: str
) -> dict:
    """One row of the comparison: the best (minimum) of each version's runs and their ratio;
    `ident` names the row for the issue-13 table."""
    row: dict = {"id": ident, "figure": name, "unit": unit}
    for version, measured in runs.items():
        values = [r[key] * scale for r in measured]
        row[version] = min(values)
        row[f"{version}_runs"] = values
        row[f"{version}_numba_cache_writes"] = sum(r.get("numba_cache_writes", 0) for r in measured)
    row["rounds"] = min(len(m) for m in runs.values())
    row["ratio"] = row["current"] / row["baseline"]
    row["background_cores_max"] = max(r["background_cores"] for m in runs.values() for r in m)
    return row


def bench_baseline(
    work: Path, env: dict, sizes, jobs: int, rounds: int, calls: int, ts_size: int
) -> dict:
    """Groups 2-4's key figures for the baseline and the current snapshot, interleaved: in each
    of `rounds` rounds the baseline, then the current code; each figure the best of its rounds
    (sweeps of LONG_SWEEP cases or more: at most LONG_ROUNDS rounds). Also issue 13's sweep of
    ts_size cases over 4 sampling times, and the cold paper run against the warm one on the
    cold run's cache (the time spent compiling). Only public entry points are used (run_chunk,
    space.cases, the impulse-sweep command), so the comparison holds while the engine's
    internals change."""
    base_src = Path(os.environ["IMPULSE_BENCH_BASELINE"])
    current_src = Path(impulse_sweep.__file__).resolve().parent.parent
    rest = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and Path(p) != current_src]
    envs = {
        "baseline": dict(
            env,
            PYTHONPATH=os.pathsep.join([str(base_src), *rest]),
            NUMBA_CACHE_DIR=str(work / "numba-cache-baseline"),
        ),
        "current": dict(env),  # the cache of groups 3-4, warm
    }
    srcs = {"baseline": base_src, "current": current_src}
    # Warm-up, not timed: the baseline compiles its kernels into its own cache.
    warmup = measure(paper_command(work / "cmp-warmup"), envs["baseline"], work / "cmp-warmup.log")
    shutil.rmtree(work / "cmp-warmup")
    runs: dict[str, dict[str, list[dict]]] = {}

    def interleaved(key: str, one, n_rounds: int = rounds) -> None:
        runs[key] = {"baseline": [], "current": []}
        for i in range(n_rounds):
            for version in ("baseline", "current"):
                runs[key][version].append(one(version, i))

    workers = {v: Worker(srcs[v], envs[v], work / f"worker-{v}.log") for v in envs}
    try:
        for w in workers.values():
            w.ready()
        interleaved("case", lambda version, i: workers[version].time(calls))
    finally:
        for w in workers.values():
            w.close()

    def paper_run(out: Path, run_env: dict, log: Path) -> dict:
        run = measure(paper_command(out), run_env, log)
        run["status"] = statuses(out)
        shutil.rmtree(out)
        return run

    def command(cmd_of, name: str):
        def one(version: str, i: int) -> dict:
            out = work / f"cmp-{name}-{version}-{i}"
            run = measure(cmd_of(out), envs[version], work / f"cmp-{name}-{version}-{i}.log")
            run["status"] = statuses(out)
            shutil.rmtree(out)
            return run

        return one

    def sweep_command(config: Path):
        return lambda out: [
            command_path(), "run", str(config), "--out", str(out), "-j", str(jobs), "-q"
        ]  # fmt: skip

    for n in sizes:
        config = sweep_config(n, work)
        interleaved(f"sweep{n}", command(sweep_command(config), f"sweep{n}"), rounds_for(n, rounds))
    config = sweep_config(ts_size, work, SAMPLING_TIMES)
    interleaved("sweep_ts", command(sweep_command(config), "sweep-ts"), rounds_for(ts_size, rounds))
    interleaved("paper", command(paper_command, "paper"))
    # The time spent compiling: in each round and for each version, a cold run on a fresh,
    # empty numba cache, then a warm run on the cache it filled.
    runs["cold"], runs["warm"] = {"baseline": [], "current": []}, {"baseline": [], "current": []}
    for i in range(rounds):
        for version in ("baseline", "current"):
            cache = work / f"cmp-cold-cache-{version}-{i}"
            assert not cache.exists(), "the numba cache of a cold run must be empty"
            cold_env = dict(envs[version], NUMBA_CACHE_DIR=str(cache))
            for kind in ("cold", "warm"):
                name = f"cmp-{kind}-{version}-{i}"
                run = paper_run(work / name, cold_env, work / f"{name}.log")
                runs[kind][version].append(run)
            shutil.rmtree(cache)

    rows = [
        figure("paper case through run_chunk, all included", "ms/case", runs["case"],
               "run_chunk_s_per_case", 1e3, "case"),
        figure("  of which the kernel: run_chunk's wall_time_s", "ms/case", runs["case"],
               "kernel_s_per_case", 1e3, "case_kernel"),
        figure("  the case table alone: space.cases", "ms/case", runs["case"],
               "case_table_s_per_case", 1e3, "case_table"),
    ]  # fmt: skip
    rows += [
        figure(f"sweep of {n:,} cases, impulse-sweep run -j {jobs}", "s", runs[f"sweep{n}"],
               "wall_s", 1.0, f"sweep{n}")
        for n in sizes
    ]  # fmt: skip
    rows.append(figure(
        f"sweep of {ts_size:,} cases over 4 sampling times (2.5, 5, 10, 20 ms), "
        f"impulse-sweep run -j {jobs}", "s", runs["sweep_ts"], "wall_s", 1.0, "sweep_ts",
    ))  # fmt: skip
    rows.append(
        figure("impulse-sweep run configs/paper.yaml, warm", "s", runs["paper"], "wall_s", 1.0,
               "paper")
    )  # fmt: skip
    cold = figure("impulse-sweep run configs/paper.yaml, cold (an empty numba cache)", "s",
                  runs["cold"], "wall_s", 1.0, "cold")  # fmt: skip
    cold["compiles"] = True  # its cache writes are the point, not a flag
    warm = figure("  warm, on the cache the cold run filled", "s", runs["warm"], "wall_s", 1.0,
                  "warm_after_cold")  # fmt: skip
    compiling = {
        "id": "compile", "figure": "  time spent compiling: best cold - best warm", "unit": "s",
        "rounds": cold["rounds"],
        "background_cores_max": max(cold["background_cores_max"], warm["background_cores_max"]),
    }  # fmt: skip
    for version in ("baseline", "current"):
        compiling[version] = cold[version] - warm[version]
        compiling[f"{version}_numba_cache_writes"] = 0
    compiling["ratio"] = compiling["current"] / compiling["baseline"]
    rows += [cold, warm, compiling]
    not_ok = {
        f"{key} {version}": r["status"]
        for key, by_version in runs.items()
        for version, measured in by_version.items()
        for r in measured
        if set(r.get("status", {"ok": 0})) != {"ok"}
    }
    return {
        "rev": os.environ["IMPULSE_BENCH_BASELINE_REV"],
        "baseline_commit": os.environ["IMPULSE_BENCH_BASELINE_COMMIT"],
        "rounds": rounds,
        "calls_per_round": calls,
        "order": "baseline, current, baseline, current, ...",
        "baseline_cold_warmup_wall_s": warmup["wall_s"],
        "rows": rows,
        "not_all_ok": not_ok,
    }


def baseline_markdown(b: dict, current: str) -> str:
    """The comparison as a Markdown table, with the flags below it."""
    base = b["baseline_commit"]
    lines = [
        f"| figure | baseline {base} | current {current} | current / baseline | busy cores |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for r in b["rows"]:
        digits = 3 if r["unit"] == "ms/case" else 2
        name = r["figure"].strip()
        name = ("- " + name) if r["figure"].startswith("  ") else name
        if r["rounds"] < b["rounds"]:
            name += f", best of {r['rounds']}"
        lines.append(
            f"| {name} ({r['unit']}) | {r['baseline']:.{digits}f} | {r['current']:.{digits}f} "
            f"| {r['ratio']:.3f} | {r['background_cores_max']:.2f} |"
        )
    lines.append(
        "\nbusy cores: the most that other processes kept busy during any one run of the row"
    )
    busy = max(r["background_cores_max"] for r in b["rows"])
    if busy > BUSY:
        lines.append(f"\n! machine busy: other processes used up to {busy:.2f} cores meanwhile")
    compiled = sum(
        r["baseline_numba_cache_writes"] + r["current_numba_cache_writes"]
        for r in b["rows"]
        if not r.get("compiles")
    )
    if compiled:
        lines.append(f"\n! numba wrote {compiled} cache files during timed warm runs: it compiled")
    for what, status in b["not_all_ok"].items():
        lines.append(f"\n! {what}: status {status} (not all ok)")
    return "\n".join(lines) + "\n"


def print_baseline(b: dict, current: str) -> None:
    rev = b["rev"] if b["rev"] == b["baseline_commit"] else f"{b['rev']} ({b['baseline_commit']})"
    title = (
        f"5. against baseline {rev}, interleaved (baseline, current, ...), best of {b['rounds']}"
    )
    print(f"{title}\n{'-' * len(title)}\n\n{b['markdown']}", flush=True)


# ------------------------------------------------------------------ issue 13's targets


def sweep_run(config: Path, jobs: int, env: dict, work: Path, name: str, keep=False) -> dict:
    """One `impulse-sweep run CONFIG -j jobs -q`, measured; its output removed unless keep."""
    out = work / f"out-{name}"
    cmd = [command_path(), "run", str(config), "--out", str(out), "-j", str(jobs), "-q"]
    run = measure(cmd, env, work / f"{name}.log")
    run["status"] = statuses(out)
    if keep:
        run["out"] = str(out)
    else:
        shutil.rmtree(out)
    return run


def bench_scaling(work: Path, env: dict, sizes, jobs: int, rounds: int) -> dict:
    """Issue 13's `-j jobs` against `-j 1` of the current code, on sweep_config's Ts = 5 ms
    grids of each size in `sizes` (logical size -> scaled size): per round -j 1 then -j jobs,
    rounds_for(n) rounds, the best of each; the speed-up is best -j 1 / best -j jobs."""
    out = {}
    for logical, n in sizes.items():
        config = sweep_config(n, work)
        runs: dict[str, list[dict]] = {"j1": [], "jn": []}
        for i in range(rounds_for(n, rounds)):
            runs["j1"].append(sweep_run(config, 1, env, work, f"scaling{n}-j1-{i}"))
            runs["jn"].append(sweep_run(config, jobs, env, work, f"scaling{n}-j{jobs}-{i}"))
        j1, jn = (min(r["wall_s"] for r in runs[k]) for k in ("j1", "jn"))
        out[n] = {
            "n_cases": n, "target_n_cases": logical, "jobs": jobs, "rounds": len(runs["j1"]),
            "rounds_requested": rounds,
            "j1_wall_s": j1, "jn_wall_s": jn, "speedup": j1 / jn,
            "target_speedup": SCALING_TARGETS[logical],
            "j1_runs_wall_s": [r["wall_s"] for r in runs["j1"]],
            "jn_runs_wall_s": [r["wall_s"] for r in runs["jn"]],
            "status": [r["status"] for v in runs.values() for r in v],
            "numba_cache_writes": sum(r["numba_cache_writes"] for v in runs.values() for r in v),
            "background_cores_max": max(r["background_cores"] for v in runs.values() for r in v),
        }  # fmt: skip
    return out


def bench_million(work: Path, env: dict, jobs: int) -> dict:
    """Issue 13's 10^6 cases: sweep_config's Ts = 5 ms grid of MILLION (scaled) cases, one run
    of `impulse-sweep run -j jobs`; the peaks of the tree's and the parent's RSS, and the
    Parquet file's shape (from its metadata) for the size of the table held whole."""
    n = scaled(MILLION)
    run = sweep_run(sweep_config(n, work), jobs, env, work, f"million{n}", keep=True)
    out = Path(run.pop("out"))
    meta = pq.ParquetFile(out / "cases.parquet").metadata
    run.update({
        "n_cases": n, "jobs": jobs, "parquet_rows": meta.num_rows,
        "parquet_columns": meta.num_columns, "parquet_row_groups": meta.num_row_groups,
        "parquet_bytes": (out / "cases.parquet").stat().st_size,
        "table_bytes_8_per_cell": meta.num_rows * meta.num_columns * 8,
    })  # fmt: skip
    shutil.rmtree(out)
    return run


def ts_size(quick: bool) -> int:
    """Cases of issue 13's sweep over 4 sampling times: 100,000 (--quick: 10,000), scaled."""
    return scaled(10_000 if quick else 100_000, len(SAMPLING_TIMES))


STREAMED = 0.25  # the parent's RSS may grow by at most this share of the table held whole
LINEAR = 1.25  # the 10^5 -> 10^6 marginal cost per case may be at most this times 10^4 -> 10^5


def issue13_rows(
    b: dict | None,
    scaling: dict,
    sweeps: dict,
    million: dict | str,
    mixes: dict,
    quick: bool,
    jobs: int,
) -> list[dict]:
    """The rows of issue 13's table, from groups 3, 5 and 6 and the two measurements above:
    figure, target, baseline, current, value (a ratio or a value), verdict, busy cores."""
    rows: list[dict] = []

    def row(figure, target, baseline, current, value, met, busy, **numbers) -> None:
        verdict = {True: "met", False: "missed", None: ""}.get(met, met)
        rows.append({
            "figure": figure, "target": target, "baseline": baseline, "current": current,
            "value": value, "verdict": verdict, "busy_cores": busy, **numbers,
        })  # fmt: skip

    by_id = {r["id"]: r for r in b["rows"]} if b else {}
    no_base = "n/a (no baseline)" if b is None else ""

    def compared(ident, figure, target, limit, digits, unit):
        r = by_id.get(ident)
        if r is None:
            row(figure, target, no_base, "", "", no_base or None, None)
            return
        rounds = f", best of {r['rounds']}" if r["rounds"] < b["rounds"] else ""
        row(f"{figure}{rounds}", target, f"{r['baseline']:.{digits}f} {unit}",
            f"{r['current']:.{digits}f} {unit}", f"{r['ratio']:.3f}x",
            None if limit is None else r["ratio"] <= limit, r["background_cores_max"],
            ratio=r["ratio"])  # fmt: skip

    compared("case", "paper case, `run -j 1`, per case: run_chunk all included, one thread",
             "<= 0.6x baseline", 0.6, 3, "ms")  # fmt: skip
    compared("case_kernel", "- of which the kernel (run_chunk's wall_time_s)", "", None, 3, "ms")
    compared("case_table", "- the case table alone (space.cases)", "", None, 3, "ms")
    n_ts = ts_size(quick)
    name = f"{n_ts:,} cases over 4 sampling times (2.5, 5, 10, 20 ms)"
    if quick:
        name += " (--quick: not 100,000)"
    compared("sweep_ts", f"{name}, `run -j {jobs}`, wall", "<= 0.6x baseline", 0.6, 2, "s")
    for s in scaling.values():
        row(f"`-j {s['jobs']}` against `-j 1`, {s['n_cases']:,} cases (Ts 5 ms)"
            + (f", best of {s['rounds']}" if s["rounds"] < s["rounds_requested"] else ""),
            f">= {s['target_speedup']}x faster", "-",
            f"-j 1 {s['j1_wall_s']:.2f} s, -j {s['jobs']} {s['jn_wall_s']:.2f} s",
            f"{s['speedup']:.2f}x (-j 1 / -j {s['jobs']})", s["speedup"] >= s["target_speedup"],
            s["background_cores_max"], speedup=s["speedup"])  # fmt: skip
    if isinstance(million, str):
        row(f"{scaled(MILLION):,} cases, `run -j {jobs}`",
            "linear from 10^4 on, <= 1 GiB summed RSS, the Parquet file streamed", "-", million,
            "", "", None)  # fmt: skip
    else:
        by_n = {r["n_cases"]: r for r in sweeps["runs"]}
        points = [by_n.get(scaled(10_000)), by_n.get(scaled(100_000)), million]
        if None in points:
            row(f"{million['n_cases']:,} cases, `run -j {jobs}`: wall", "linear from 10^4 on",
                "-", f"{million['wall_s']:.1f} s", "group 3 lacks 10^4 or 10^5", "",
                None)  # fmt: skip
        else:
            n = [p["n_cases"] for p in points]
            t = [p["wall_s"] for p in points]
            m1 = (t[1] - t[0]) / (n[1] - n[0]) * 1e6
            m2 = (t[2] - t[1]) / (n[2] - n[1]) * 1e6
            busy = max(p["background_cores"] for p in points)
            row(f"{n[0]:,} / {n[1]:,} / {n[2]:,} cases, `run -j {jobs}`: wall, and the "
                "marginal cost per case between them",
                f"linear: the 2nd marginal <= {LINEAR}x the 1st", "-",
                f"{t[0]:.2f} / {t[1]:.2f} / {t[2]:.1f} s",
                f"{m1:.0f} -> {m2:.0f} us/case ({m2 / m1:.2f}x)",
                "met (linear)" if m2 <= LINEAR * m1 else "missed (not linear)", busy,
                marginal_us_per_case=[m1, m2])  # fmt: skip
        rss, pss = million["peak_tree_rss_bytes"], million["peak_tree_pss_bytes"]
        row(f"- {million['n_cases']:,} cases: peak summed RSS of the tree (PSS beside)",
            "<= 1 GiB", "-", f"{rss / GiB:.2f} GiB (PSS {pss / GiB:.2f} GiB)",
            f"{rss / GiB:.2f} GiB", rss <= GiB, million["background_cores"])  # fmt: skip
        small = points[0]
        if small is not None:
            grow = million["peak_parent_rss_bytes"] - small["peak_parent_rss_bytes"]
            whole = million["table_bytes_8_per_cell"]
            row(f"- the Parquet file streamed: the parent's peak RSS at {small['n_cases']:,} "
                f"-> {million['n_cases']:,} cases", f"grows by < {STREAMED:g} of the table "
                "held whole (rows x columns x 8 B)", "-",
                f"{small['peak_parent_rss_bytes'] / MiB:.0f} -> "
                f"{million['peak_parent_rss_bytes'] / MiB:.0f} MiB",
                f"{grow / MiB:+.0f} MiB of {whole / MiB:.0f} MiB ({grow / whole:.2f})",
                grow < STREAMED * whole, million["background_cores"])  # fmt: skip
    for figure, one, mixed, key in (
        ("a sweep mixing all 4 controller laws, against one law (impulse)", "one law (impulse)",
         "all four laws mixed", "mixed_laws_over_one"),
        ("every case its own plant, against one plant", "one plant", "every case its own plant",
         "own_plant_over_one"),
    ):  # fmt: skip
        ms = mixes["ms_per_case"]
        row(f"{figure}: kernel per case, {MIX_CASES:,} cases", "<= 1.3x", "-",
            f"{ms[mixed]:.4f} vs {ms[one]:.4f} ms", f"{mixes[key]:.3f}x", mixes[key] <= 1.3,
            mixes.get("background_cores"), ratio=mixes[key])  # fmt: skip
    compared("compile", "first `make paper`: time spent compiling, cold - warm "
             "`run configs/paper.yaml`", "<= 1.0x baseline", 1.0, 2, "s")  # fmt: skip
    return rows


def issue13_markdown(rows: list[dict], base: str, current: str) -> str:
    lines = [
        f"| figure | target | baseline {base} | current {current} | ratio or value | verdict "
        "| busy cores |",
        "| --- | --- | ---: | ---: | ---: | --- | ---: |",
    ]
    for r in rows:
        busy = "" if r["busy_cores"] is None else f"{r['busy_cores']:.2f}"
        lines.append(
            f"| {r['figure']} | {r['target']} | {r['baseline']} | {r['current']} | {r['value']} "
            f"| {r['verdict']} | {busy} |"
        )
    lines.append(
        "\nbusy cores: the most that other processes kept busy during any one run of the row"
    )
    busy = max((r["busy_cores"] for r in rows if r["busy_cores"] is not None), default=0.0)
    if busy > BUSY:
        lines.append(f"\n! machine busy: other processes used up to {busy:.2f} cores meanwhile")
    return "\n".join(lines) + "\n"


def print_issue13(markdown: str) -> None:
    title = "issue 13 targets"
    print(f"{title}\n{'-' * len(title)}\n\n{markdown}", flush=True)


# ------------------------------------------------------------------ report


def git_commit() -> str:
    """Short HEAD commit, '+dirty' when impulse_sweep/ has uncommitted changes."""
    try:
        run = dict(capture_output=True, text=True, cwd=ROOT)
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], **run).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "impulse_sweep"], **run).stdout
    except OSError:
        return "unknown"
    return commit + ("+dirty" if dirty.strip() else "")


def machine() -> dict:
    model = platform.processor() or "unknown"
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    import llvmlite
    import pandas
    import pyarrow

    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "memory_gib": round(psutil.virtual_memory().total / GiB, 1),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
        "numpy": np.__version__,
        "pandas": pandas.__version__,
        "pyarrow": pyarrow.__version__,
        "platform": platform.platform(),
        "commit": os.environ.get("IMPULSE_BENCH_COMMIT") or git_commit(),
    }


def table(title: str, rows: list[tuple[str, str]], background: list[float], compiled=0) -> str:
    width = max(len(name) for name, _ in rows)
    lines = [title, "-" * len(title)]
    lines += [f"  {name:<{width}}  {value}".rstrip() for name, value in rows]
    worst = max(background)
    if worst > BUSY:
        lines.append(f"  ! machine busy: other processes used up to {worst:.2f} cores meanwhile")
    if compiled:
        lines.append(f"  ! numba wrote {compiled} cache files during warm runs: it compiled")
    return "\n".join(lines) + "\n"


def verdict(value: float, target: float) -> str:
    return f"{'met' if value <= target else 'MISSED'} (target <= {target:g})"


def fmt(value: float | None, spec: str, unit: str = "") -> str:
    """value formatted, or NA where the internals that measure it are gone or changed."""
    return NA if value is None else f"{value:{spec}}{' ' + unit if unit else ''}"


def print_dynamics(d: dict) -> None:
    rows = [
        ("scalar joint_accelerations (libm sin/cos):", ""),
        ("  independent states (throughput)", fmt(d["ns_per_eval_independent"], "6.1f", "ns/eval")),
        ("  chained, as in scalar RK4 (latency)", fmt(d["ns_per_eval_chained"], "6.1f", "ns/eval")),
        ("  link_trig alone (3 sin/cos pairs)", fmt(d["ns_per_link_trig"], "6.1f", "ns")),
    ]
    for width, ns in d["ns_per_lane_eval_lockstep"].items():
        rows.append(
            (f"lockstep accelerations_lanes, {width} lanes", fmt(ns, "6.1f", "ns/eval/case"))
        )
    if not d["ns_per_lane_eval_lockstep"]:
        rows.append(("lockstep accelerations_lanes", NA))
    title = "1. dynamics evaluation (sin/cos, M, h, g, the 3x3 solve), jitted, one thread"
    print(table(title, rows, [d["background_cores"]]), flush=True)


def print_case(c: dict) -> None:
    jit = c["ms_per_paper_case_jit"]
    met = "" if jit is None else f"  {verdict(jit, TARGETS['ms_per_paper_case'])}"
    title = "2. one paper case (Ts 5 ms, 1 ms RK4 steps, 2 s), single-threaded"
    print(table(title, [
        (f"jitted engine, {c['cases_per_timing']} cases ({c['lanes']}-lane blocks)"
         if c["cases_per_timing"] else "jitted engine (simulate_many)",
         fmt(jit, "8.3f", "ms/case") + met),
        ("  per RK4 step of a case (all included)", fmt(c["ns_per_rk4_step_jit"], "8.0f", "ns")),
        ("jitted, one case alone (simulate)", fmt(c["ms_one_case_alone_jit"], "8.3f", "ms")),
        ("jitted, simulate_many(the 60 paper-sweep cases)",
         fmt(c["ms_per_case_paper_sweep60_jit"], "8.3f", "ms/case")),
        (f"run_chunk (public), {c['public_cases_per_timing']} cases, all included",
         fmt(c["ms_per_paper_case_run_chunk"], "8.3f", "ms/case")),
        ("  of which the kernel (its wall_time_s)",
         fmt(c["ms_per_paper_case_run_chunk_kernel"], "8.3f", "ms/case")),
        ("  the case table alone (space.cases)",
         fmt(c["ms_per_paper_case_case_table"], "8.3f", "ms/case")),
        (f"NumPy reference (mean of {c['reference_cases_timed']} cases)",
         fmt(c["ms_per_paper_case_reference"], "8.1f", "ms/case")),
        ("ratio reference / jitted", fmt(c["ratio_reference_over_jit"], "8.0f", "x")),
        ("max relative difference of metrics", fmt(c["max_rel_diff_jit_vs_reference"], "8.1e")),
    ], [c["background_cores"], c["background_cores_reference"]]), flush=True)  # fmt: skip


def print_sweeps(s: dict) -> None:
    title = f"3. sweeps through impulse-sweep run -j {s['jobs']} (whole command)"
    header = (
        f"  {'cases':>8} {'wall s':>7} {'cases/s':>8} {'CPU s':>6} {'overhead':>8}  "
        f"{'tree RSS':>8} {'tree PSS':>8} {'max proc RSS':>12}"
    )
    lines = [title, "-" * len(title), header]
    for r in s["runs"]:
        lines.append(
            f"  {r['n_cases']:>8,} {r['wall_s']:7.2f} {r['cases_per_s']:8,.0f} {r['cpu_s']:6.1f} "
            f"{r['overhead_cpu_s']:7.1f}s  {r['peak_tree_rss_bytes'] / MiB:4.0f} MiB "
            f"{r['peak_tree_pss_bytes'] / MiB:4.0f} MiB {r['max_process_rss_bytes'] / MiB:8.0f} MiB"
        )
    rows = [(
        "linear fit  wall = a + b n",
        f"a = {s['fit_fixed_s']:.2f} s, b = {s['fit_us_per_case']:.0f} us/case "
        f"({s['fit_cases_per_s']:,.0f} cases/s marginal)",
    )]  # fmt: skip
    big = s["runs"][-1]
    if big["n_cases"] == 100_000:
        rss = big["peak_tree_rss_bytes"] / GiB
        rows.append(("100,000 cases: wall (s)", verdict(big["wall_s"], TARGETS["sweep_100k_s"])))
        rows.append(("100,000 cases: tree RSS (GiB)", verdict(rss, TARGETS["sweep_100k_rss_gib"])))
    for r in s["runs"]:
        if set(r["status"]) != {"ok"}:
            rows.append((f"{r['n_cases']:,} cases: status", f"{r['status']} (not all ok)"))
    background = [r["background_cores"] for r in s["runs"]]
    compiled = sum(r["numba_cache_writes"] for r in s["runs"])
    body = table("", rows, background, compiled).split("\n", 2)[2]
    print("\n".join(lines) + "\n" + body, flush=True)


def print_paper(p: dict) -> None:
    cold, warm, start = p["cold"], p["warm"], p["warm"]["startup"]
    print(table("4. impulse-sweep run configs/paper.yaml (60 cases, end to end)", [
        (f"cold, empty numba cache (best of {len(cold['runs_wall_s'])})",
         f"{cold['wall_s']:6.2f} s  {verdict(cold['wall_s'], TARGETS['paper_cold_s'])}"),
        (f"warm (best of {len(warm['runs_wall_s'])}; median {warm['median_wall_s']:.2f} s)",
         f"{warm['wall_s']:6.2f} s  {verdict(warm['wall_s'], TARGETS['paper_warm_s'])}"),
        ("start-up alone (impulse-sweep --help)", f"{start['wall_s']:6.2f} s"),
        ("max proc RSS cold / warm", f"{cold['max_process_rss_bytes'] / MiB:.0f} / "
                                     f"{warm['max_process_rss_bytes'] / MiB:.0f} MiB"),
    ], [cold["background_cores"], warm["background_cores"]],
       warm["numba_cache_writes"] + start["numba_cache_writes"]), flush=True)  # fmt: skip


PARETO_ROWS = 1_000_000


def bench_pareto(rows: int = PARETO_ROWS, repeats: int = 3, seed: int = 9) -> dict:
    """Group 7: seconds for the Pareto front and the best case of `rows` random cases."""
    import pandas as pd

    from impulse_sweep.results import Constraint, Objective, best, pareto_front, pareto_mask

    rng = np.random.default_rng(seed)
    keys = rng.random((rows, 3)).round(4)
    status = np.where(rng.random(rows) < 0.01, "diverged", "ok")
    frame = pd.DataFrame({
        "case_id": rng.permutation(rows), "status": status,
        "peak_err_x": np.where(status == "ok", keys[:, 0], np.nan),
        "correction_impulse": np.where(status == "ok", keys[:, 1], np.nan),
        "peak_err_y": np.where(status == "ok", keys[:, 2], np.nan),
    })  # fmt: skip
    objectives = [Objective("peak_err_x"), Objective("correction_impulse")]
    limit = [Constraint("peak_err_y", "<=", 0.5)]

    background = []

    def timed(fn) -> tuple[float, object]:
        settle()
        times, out = [], None
        with Background() as bg:
            for _ in range(repeats):
                start = time.perf_counter()
                out = fn()
                times.append(time.perf_counter() - start)
        background.append(bg.cores)
        return min(times), out

    mask2_s, mask2 = timed(lambda: pareto_mask(keys[:, :2]))
    mask3_s, mask3 = timed(lambda: pareto_mask(keys))
    front_s, front = timed(lambda: pareto_front(frame, objectives, limit))
    best_s, _ = timed(lambda: best(frame, objectives[0], limit))
    return {
        "rows": rows, "repeats": repeats,
        "pareto_mask_2_s": mask2_s, "front_2_points": int(mask2.sum()),
        "pareto_mask_3_s": mask3_s, "front_3_points": int(mask3.sum()),
        "pareto_front_frame_s": front_s, "front_frame_points": len(front.front),
        "best_frame_s": best_s, "background_cores": max(background),
    }  # fmt: skip


def print_pareto(p: dict) -> None:
    title = f"7. Pareto front and best of {p['rows']:,} random cases (best of {p['repeats']})"
    print(table(title, [
        ("pareto_mask, 2 objectives (one sort)",
         f"{p['pareto_mask_2_s']:6.3f} s  ({p['front_2_points']} on the front)"),
        ("pareto_mask, 3 objectives",
         f"{p['pareto_mask_3_s']:6.3f} s  ({p['front_3_points']} on the front)"),
        ("pareto_front of the DataFrame, 2 objectives, 1 constraint",
         f"{p['pareto_front_frame_s']:6.3f} s  ({p['front_frame_points']} on the front)"),
        ("best of the DataFrame, 1 constraint", f"{p['best_frame_s']:6.3f} s"),
    ], [p["background_cores"]]), flush=True)  # fmt: skip


def snapshot_and_reexec(argv: list[str], baseline: str | None) -> None:
    """Copy impulse_sweep/ to a temporary directory and re-run this script against the copy;
    with a baseline, export that commit's impulse_sweep/ beside it first."""
    work = Path(tempfile.mkdtemp(prefix="impulse-bench-"))
    src = work / "src"
    shutil.copytree(
        ROOT / "impulse_sweep", src / "impulse_sweep", ignore=shutil.ignore_patterns("__pycache__")
    )
    env = dict(
        os.environ,
        IMPULSE_BENCH_WORK=str(work),
        IMPULSE_BENCH_COMMIT=git_commit(),
        NUMBA_CACHE_DIR=str(work / "numba-cache-bench"),
        PYTHONPATH=os.pathsep.join(filter(None, [str(src), os.environ.get("PYTHONPATH")])),
    )
    if baseline:
        try:
            commit, base_src = export_baseline(baseline, work)
        except BaseException:
            shutil.rmtree(work, ignore_errors=True)
            raise
        env.update(
            IMPULSE_BENCH_BASELINE=str(base_src),
            IMPULSE_BENCH_BASELINE_REV=baseline,
            IMPULSE_BENCH_BASELINE_COMMIT=commit,
        )
    sys.stdout.flush()
    os.execve(sys.executable, [sys.executable, str(Path(__file__).resolve()), *argv], env)


OPTIMIZE_BUDGET = 21_000  # 50 generations of configs/paper-fit.yaml (105 candidates x 4 cases)


def bench_optimize(budget: int = OPTIMIZE_BUDGET, repeats: int = 3) -> dict:
    """Group 8: `optimize` against `run` of the very cases it simulated, on one thread.

    configs/paper-fit.yaml with `budget` cases (de, 105 candidates x 4 scenarios a
    generation, every generation written to parts/ and merged at the end), against
    `runner.run(CaseTable, jobs=1)` of the same cases (the candidates' variables and the
    scenarios' K, given per row): the same kernel work through the sweep's own path, chunks,
    parts and merge included. CPU seconds of this process, best of `repeats` (one thread; its
    CPU time is what the work costs, where the wall time of a shared machine is noise), and
    the kernel's share of the search (`simulate_many` timed inside it). Also the wall time of
    each with every core (optimize: threads per generation; run: worker processes).
    """
    import pandas as pd

    from impulse_sweep import config as cfg
    from impulse_sweep import optimize as search
    from impulse_sweep import runner
    from impulse_sweep.cases import CaseTable

    config = ROOT / "configs" / "paper-fit.yaml"
    space = load_space(config, [f"optimize.budget={budget}"])
    work = Path(tempfile.mkdtemp(prefix="bench-optimize-"))
    found = search.optimize(space, work / "search", jobs=1, overwrite=True)  # warm-up
    cases = pd.read_parquet(work / "search" / "cases.parquet")
    paths = [*space.config.optimize.variables, "damping.K"]
    values = {p: cases[p.replace(".", "_")].tolist() for p in paths}
    base = cfg.validate(
        space.config.model_dump(mode="json", exclude={"optimize", "sweep"}), str(config)
    )
    kernel_s = [0.0]

    def timed_kernel(blocks, metrics, status):
        start = time.process_time()
        simulate_many(blocks, metrics, status)
        kernel_s[0] += time.process_time() - start

    def cpu(fn) -> float:
        start = time.process_time()
        fn()
        return time.process_time() - start

    def as_run(jobs):
        table = CaseTable(base, values, str(config))
        table.check()
        runner.run(table, work / "run", jobs=jobs, overwrite=True)

    settle()
    with Background() as bg:
        run_s = min(cpu(lambda: as_run(1)) for _ in range(repeats))
        optimize_s = min(
            cpu(lambda: search.optimize(space, work / "search", jobs=1, overwrite=True))
            for _ in range(repeats)
        )
        search.optimize(space, work / "search", jobs=1, overwrite=True, kernel=timed_kernel)
        ran = pd.read_parquet(work / "run" / "cases.parquet")
        same = all(np.array_equal(ran[m].to_numpy(), cases[m].to_numpy(), equal_nan=True)
                   for m in L.METRIC_NAMES)  # fmt: skip
        start = time.perf_counter()
        as_run(None)
        run_wall = time.perf_counter() - start
        start = time.perf_counter()
        search.optimize(space, work / "search", overwrite=True)
        optimize_wall = time.perf_counter() - start
    shutil.rmtree(work, ignore_errors=True)
    return {
        "budget": budget, "cases": len(cases), "generations": found.generations,
        "run_cpu_s": run_s, "optimize_cpu_s": optimize_s, "ratio": optimize_s / run_s,
        "kernel_cpu_s": kernel_s[0], "same_metrics": same, "run_wall_s": run_wall,
        "optimize_wall_s": optimize_wall, "cores": os.cpu_count(), "background_cores": bg.cores,
    }  # fmt: skip


def print_optimize(o: dict) -> None:
    title = (f"8. optimize against run of the same {o['cases']:,} cases "
             f"(configs/paper-fit.yaml, {o['generations']} generations)")  # fmt: skip
    print(table(title, [
        ("run (CaseTable of the cases, -j 1), CPU", f"{o['run_cpu_s']:6.2f} s"),
        ("optimize (-j 1), CPU", f"{o['optimize_cpu_s']:6.2f} s  "
                                 f"(x{o['ratio']:.2f} of run; target <= 1.3)"),
        ("  of it the kernel", f"{o['kernel_cpu_s']:6.2f} s"),
        ("the same metric bits", str(o["same_metrics"])),
        (f"wall, all {o['cores']} cores: run (processes) / optimize (threads)",
         f"{o['run_wall_s']:6.2f} / {o['optimize_wall_s']:.2f} s"),
    ], [o["background_cores"]]), flush=True)  # fmt: skip


class _Done(Exception):
    """Raised to skip the remaining groups (--pareto, --optimize)."""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--quick", action="store_true",
        help="skip the 100,000- and 10^6-case sweeps (issue 13's over 4 Ts: 10,000 cases)",
    )  # fmt: skip
    parser.add_argument(
        "--no-million", action="store_true",
        help="skip issue 13's 10^6-case sweep (minutes) in a full run",
    )  # fmt: skip
    parser.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    parser.add_argument("--jobs", type=int, default=2, help="workers for the sweeps [2]")
    parser.add_argument("--repeat", type=int, default=1, help="runs per sweep and cold run [1]")
    parser.add_argument("--keep", action="store_true", help="keep the temporary directory")
    parser.add_argument(
        "--baseline",
        metavar="REV",
        help="also time the key figures of commit REV and of the current code, interleaved",
    )
    parser.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="rounds of the baseline comparison (baseline, current each round; best kept) [3]",
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)  # see Worker
    parser.add_argument("--pareto", action="store_true", help="only group 7 (Pareto, best)")
    parser.add_argument("--optimize", action="store_true", help="only group 8 (optimize)")
    parser.add_argument(
        "--settle", type=float, default=0.0, metavar="SECONDS",
        help="before each measurement, wait up to this long for other processes to go quiet",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    SETTLE["seconds"] = args.settle
    if args.worker:
        return worker()
    if "IMPULSE_BENCH_WORK" not in os.environ:
        snapshot_and_reexec(argv, args.baseline)  # does not return
    work = Path(os.environ["IMPULSE_BENCH_WORK"])
    load_package()
    assert Path(impulse_sweep.__file__).is_relative_to(work), "not running on the snapshot"

    results: dict = {"machine": machine(), "quick": args.quick, "repeat": args.repeat}
    results["settle_s"] = args.settle
    m = results["machine"]
    print(
        f"impulse-sweep bench ({m['commit']}): {m['cpu']}, {m['cores']} cores, "
        f"Python {m['python']}, numba {m['numba']}, numpy {m['numpy']}\n",
        flush=True,
    )
    try:
        if args.pareto:
            results["pareto"] = bench_pareto()
            print_pareto(results["pareto"])
            raise _Done
        if args.optimize:
            results["optimize"] = bench_optimize()
            print_optimize(results["optimize"])
            raise _Done
        all60, paper = paper_blocks()
        results["dynamics"] = bench_dynamics(paper)
        print_dynamics(results["dynamics"])
        results["case"] = bench_case(all60, paper)
        print_case(results["case"])
        results["modes"] = bench_modes()
        print_modes(results["modes"])
        results["internals_changed"] = list(CHANGED)
        if CHANGED:
            reasons = "".join(f"\n  {why}" for why in dict.fromkeys(CHANGED))
            print(f"n/a: the engine internals of these rows are gone or changed:{reasons}\n")

        env = dict(os.environ)
        # Cold paper runs first: the last one's fresh cache serves the sweeps and warm runs.
        cold = bench_paper_cold(work, env, args.repeat)
        sizes = [scaled(n) for n in (SWEEP_SIZES[:2] if args.quick else SWEEP_SIZES)]
        case = results["case"]
        case_ms = case["ms_per_paper_case_jit"] or case["ms_per_paper_case_run_chunk_kernel"]
        results["sweeps"] = bench_sweeps(sizes, work, env, args.jobs, args.repeat, case_ms / 1e3)
        print_sweeps(results["sweeps"])
        if args.quick or args.no_million:
            million = f"skipped ({'--quick' if args.quick else '--no-million'})"
        else:
            million = bench_million(work, env, args.jobs)
            print(f"issue 13: {million['n_cases']:,} cases, run -j {args.jobs}: "
                  f"{million['wall_s']:.1f} s\n", flush=True)  # fmt: skip
        results["million"] = million
        results["paper"] = {"cold": cold, "warm": bench_paper_warm(work, env)}
        print_paper(results["paper"])
        results["mixes"] = bench_mixes()
        print_mixes(results["mixes"])
        results["pareto"] = bench_pareto()
        print_pareto(results["pareto"])
        results["optimize"] = bench_optimize()
        print_optimize(results["optimize"])
        b = None
        if args.baseline:
            compared = [scaled(n) for n in ((10_000,) if args.quick else SWEEP_SIZES[1:])]
            calls = 20 if args.quick else 40
            try:
                b = bench_baseline(
                    work, env, compared, args.jobs, args.rounds, calls, ts_size(args.quick)
                )
            except CommandFailed as error:  # e.g. the baseline refuses today's configs
                results["baseline"] = {"rev": args.baseline, "error": str(error)}
                print(f"5. against baseline {args.baseline}: failed\n{error}", flush=True)
                b = None
            else:
                b["markdown"] = baseline_markdown(b, m["commit"])
                results["baseline"] = b
                print_baseline(b, m["commit"])
        targets = {n: scaled(n) for n in SCALING_TARGETS if not (args.quick and n > 20_000)}
        scaling = bench_scaling(work, env, targets, args.jobs, args.rounds)
        rows = issue13_rows(
            b, scaling, results["sweeps"], million, results["mixes"], args.quick, args.jobs
        )
        base = b["baseline_commit"] if b else (args.baseline or "(none)")
        results["issue13"] = {
            "scaling": {str(k): v for k, v in scaling.items()},
            "rows": rows,
            "markdown": issue13_markdown(rows, base, m["commit"]),
        }
        print_issue13(results["issue13"]["markdown"])
    except _Done:
        pass
    except CommandFailed as error:
        sys.exit(str(error))
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)

    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

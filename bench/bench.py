"""Benchmark of impulse-sweep (issue 5, section 1): the four groups of figures, on this machine.

    python bench/bench.py [--quick] [--repeat N] [--settle SECONDS] [--json FILE] [--jobs 2]

1. ns per dynamics evaluation: `core.dynamics.joint_accelerations` (sin/cos of the link angles,
   M, h, g, tip-force load and the closed-form 3x3 solve) called from a jitted loop over 4,096
   states (q, qd, feedforward torque) taken from a paper case's trajectory, 409,600 calls per
   timing, best of 10. What is timed is the whole loop divided by the number of calls: loading
   a state's 11 inputs from an array, the call (inlined by LLVM) and adding its 3 outputs to an
   accumulator so the work cannot be dropped. Nothing is subtracted. "independent": states
   from the array, so successive calls may overlap in the out-of-order core (a throughput
   figure); "chained": each call's result feeds the next call's angles and rates, as the 4
   stages of an RK4 step do (a latency figure). `link_trig` alone (the 3 sin/cos pairs) is
   timed the same way, for scale. Where the engine advances cases in lockstep
   (`accelerations_lanes`: the same formulas over (6, n) state arrays, polynomial sin/cos,
   vectorized by LLVM), that is timed too, per call of its block width (engine.LANES) and of
   4,096 lanes, as ns per evaluation per case.
2. ms per paper case (Ts = 5 ms, max_step = 1 ms, 2 s: 2,000 RK4 steps, trajectory generation,
   control and metrics), single-threaded: `core.engine.simulate_many` over the paper sweep's 20
   Ts = 5 ms cases repeated to whole lockstep blocks (80 cases for 16 lanes), best of 15 calls,
   divided by the number of cases; also one case alone (`simulate`, which runs a whole block)
   and simulate_many over the 60 cases of configs/paper.yaml as they come. The NumPy reference
   (`tests/naive.py`, imported by path) runs 2 of the cases once each; their ratio, and the
   largest relative difference of the metrics of the two implementations.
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

Snapshot and numba caches: the script first copies impulse_sweep/ into a temporary directory
and re-executes itself with PYTHONPATH pointing there, so every figure measures the same code
even if the tree is edited during the run. Its own kernels (groups 1-2) compile into a private
NUMBA_CACHE_DIR; the subprocesses of groups 3-4 use another one, empty before the cold run of
group 4, which runs first and so warms it for group 3. The repository's __pycache__ is never
read or written. A measurement during which numba wrote new cache files (it compiled) is
flagged.

Background load: the machine may be shared. For each measurement the script records the CPU
time used by other processes (system-wide busy time minus this script's and the command's) as
an average number of busy cores; the tables flag measurements where it exceeds 0.1 core.
Subprocess figures are the minimum over --repeat runs (default 1; warm paper runs: 5). On a
shared machine, --settle SECONDS waits before each measurement (up to that long) until other
processes use less than 0.1 core.
"""

from __future__ import annotations

import argparse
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

# The package is imported by `load_package`, after the re-exec onto the snapshot.
impulse_sweep = load_space = params_of = L = engine = None
arm_constants = joint_accelerations = link_trig = simulate = simulate_many = None
accelerations_lanes = None  # the engine's lockstep form, where it has one

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper.yaml"
SWEEP_SIZES = (1_000, 10_000, 100_000)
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


def load_package() -> None:
    """Import impulse_sweep (the snapshot) into this module's globals, where the jitted loops
    below find `joint_accelerations` and `link_trig` when they compile."""
    global impulse_sweep, load_space, params_of, L, engine
    global arm_constants, joint_accelerations, link_trig, simulate, simulate_many
    global accelerations_lanes
    import impulse_sweep
    from impulse_sweep.api import load_space
    from impulse_sweep.cases import params_of
    from impulse_sweep.core import dynamics, engine
    from impulse_sweep.core import layout as L
    from impulse_sweep.core.dynamics import arm_constants, joint_accelerations, link_trig
    from impulse_sweep.core.engine import simulate, simulate_many

    accelerations_lanes = getattr(dynamics, "accelerations_lanes", None)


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
def _lanes(k, X, E, C, out, repeats):
    acc = 0.0
    for _ in range(repeats):
        accelerations_lanes(k, X, E, C, out)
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


def paper_params() -> tuple[np.ndarray, np.ndarray]:
    """Parameter rows of the paper sweep: all 60, and the 20 paper cases with Ts = 5 ms."""
    table = load_space(PAPER).table()
    params = params_of(table)
    return params, params[table["sampling_time"].to_numpy() == 0.005]


def bench_dynamics(row: np.ndarray) -> dict:
    """States (q, qd, tau) of the paper case's own trajectory, tiled to 4,096."""
    trajectory = np.empty((int(row[L.N_SAMPLES]) + 1, L.N_TRAJECTORY_COLUMNS))
    simulate(row, np.empty(L.N_METRICS), trajectory)
    col = {name: i for i, name in enumerate(L.TRAJECTORY_COLUMNS)}
    samples = trajectory[:-1]  # the last sample has no torque
    pick = np.arange(4096) % len(samples)
    n = len(pick)
    states = np.zeros((n, 11))
    states[:, 0:3] = samples[pick, col["q1"] : col["q1"] + 3]
    states[:, 3:6] = samples[pick, col["qd1"] : col["qd1"] + 3]
    states[:, 6:9] = samples[pick, col["tau_ff1"] : col["tau_ff1"] + 3]
    states[:, 10] = -row[L.PAYLOAD_FORCE]  # tip force (0, -W)
    k = arm_constants(row)
    repeats = 100
    calls = n * repeats
    settle()
    with Background() as bg:
        independent = best_of(lambda: _dynamics_independent(k, states, repeats), 10)
        chained = best_of(lambda: _dynamics_chained(k, states[0], calls), 10)
        trig = best_of(lambda: _trig_only(states, repeats), 10)
        lanes = {}
        if accelerations_lanes is not None:  # (6, n) states, (5, n) torque and force, (3, n) C
            for width in (lanes_of_engine(), n):
                X = np.ascontiguousarray(states[:width, 0:6].T)
                E = np.ascontiguousarray(states[:width, 6:11].T)
                C = np.zeros((3, width))
                out = np.empty((6, width))
                reps = calls // width
                t = best_of(lambda: _lanes(k, X, E, C, out, reps), 10)  # noqa: B023
                lanes[width] = t / (reps * width) * 1e9
    return {
        "ns_per_eval_independent": independent / calls * 1e9,
        "ns_per_eval_chained": chained / calls * 1e9,
        "ns_per_link_trig": trig / calls * 1e9,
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


def bench_case(all60: np.ndarray, paper: np.ndarray) -> dict:
    def run(rows):
        metrics = np.empty((len(rows), L.N_METRICS))
        status = np.empty(len(rows), dtype=np.int64)
        simulate_many(rows, metrics, status)
        return metrics, status

    jit_metrics, status = run(paper)
    assert (status == L.STATUS_OK).all(), "a paper case diverged"
    lanes = lanes_of_engine()
    width = math.lcm(len(paper), lanes)  # whole lockstep blocks of paper cases: 80 for 16 lanes
    block = np.tile(paper, (width // len(paper), 1))
    one_metrics = np.empty(L.N_METRICS)
    no_trajectory = np.empty((0, L.N_TRAJECTORY_COLUMNS))
    settle()
    with Background() as bg:
        engine_s = best_of(lambda: run(block), 15) / width
        engine60 = best_of(lambda: run(all60), 15) / len(all60)
        single = best_of(lambda: simulate(paper[0], one_metrics, no_trajectory), 15)

    naive = load_reference()
    times, worst = [], 0.0
    with Background() as bg_ref:
        for i in (0, len(paper) - 1):  # K = 0 and K = 1.9
            t0 = time.perf_counter()
            ref_metrics, _, _ = naive.simulate(paper[i])
            times.append(time.perf_counter() - t0)
            rel = np.abs(ref_metrics - jit_metrics[i]) / np.maximum(np.abs(ref_metrics), 1e-300)
            worst = max(worst, float(np.max(rel)))
    reference = float(np.mean(times))
    steps = paper[0, L.N_SAMPLES] * paper[0, L.N_SUB]
    return {
        "lanes": lanes,
        "cases_per_timing": width,
        "ms_per_paper_case_jit": engine_s * 1e3,
        "ms_one_case_alone_jit": single * 1e3,
        "ms_per_case_paper_sweep60_jit": engine60 * 1e3,
        "ms_per_paper_case_reference": reference * 1e3,
        "reference_cases_timed": len(times),
        "ratio_reference_over_jit": reference / engine_s,
        "max_rel_diff_jit_vs_reference": worst,
        "rk4_steps_per_case": int(steps),
        "ns_per_rk4_step_jit": engine_s / steps * 1e9,
        "background_cores": bg.cores,
        "background_cores_reference": bg_ref.cores,
    }


# ------------------------------------------------------------------ subprocess measurement


def command_path() -> str:
    local = Path(sys.executable).with_name("impulse-sweep")
    return str(local) if local.exists() else (shutil.which("impulse-sweep") or "impulse-sweep")


def measure(cmd: list[str], env: dict, log: Path) -> dict:
    """Run cmd: wall time, peak tree RSS, PSS and process RSS (polled), CPU (wait4)."""
    settle()
    peak = {"rss": 0, "pss": 0, "proc": 0, "procs": 0}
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
        sys.exit(f"bench: {' '.join(cmd)} failed ({proc.returncode}):\n{log.read_text()}")
    return {
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_tree_rss_bytes": peak["rss"],
        "peak_tree_pss_bytes": peak["pss"],
        "max_process_rss_bytes": peak["proc"],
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


def sweep_config(n: int, directory: Path) -> Path:
    """configs/paper.yaml (Ts = 5 ms) with an n-case grid of damping.K x payload.force."""
    raw = yaml.safe_load(PAPER.read_text())
    n_k, n_force = grid_shape(n)
    raw["name"] = f"bench{n}"
    raw["sweep"] = {
        "grid": {
            "damping.K": {"linspace": [0.0, 1.9, n_k]},
            "payload.force": {"linspace": [0.0, 40.0, n_force]},
        }
    }
    path = directory / f"bench{n}.yaml"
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


def print_dynamics(d: dict) -> None:
    rows = [
        ("scalar joint_accelerations (libm sin/cos):", ""),
        ("  independent states (throughput)", f"{d['ns_per_eval_independent']:6.1f} ns/eval"),
        ("  chained, as in scalar RK4 (latency)", f"{d['ns_per_eval_chained']:6.1f} ns/eval"),
        ("  link_trig alone (3 sin/cos pairs)", f"{d['ns_per_link_trig']:6.1f} ns"),
    ]
    for width, ns in d["ns_per_lane_eval_lockstep"].items():
        rows.append((f"lockstep accelerations_lanes, {width} lanes", f"{ns:6.1f} ns/eval/case"))
    title = "1. dynamics evaluation (sin/cos, M, h, g, the 3x3 solve), jitted, one thread"
    print(table(title, rows, [d["background_cores"]]), flush=True)


def print_case(c: dict) -> None:
    jit = c["ms_per_paper_case_jit"]
    title = "2. one paper case (Ts 5 ms, 1 ms RK4 steps, 2 s), single-threaded"
    print(table(title, [
        (f"jitted engine, {c['cases_per_timing']} cases ({c['lanes']}-lane blocks)",
         f"{jit:8.3f} ms/case  {verdict(jit, TARGETS['ms_per_paper_case'])}"),
        ("  per RK4 step of a case (all included)", f"{c['ns_per_rk4_step_jit']:8.0f} ns"),
        ("jitted, one case alone (simulate)", f"{c['ms_one_case_alone_jit']:8.3f} ms"),
        ("jitted, simulate_many(the 60 paper-sweep cases)",
         f"{c['ms_per_case_paper_sweep60_jit']:8.3f} ms/case"),
        (f"NumPy reference (mean of {c['reference_cases_timed']} cases)",
         f"{c['ms_per_paper_case_reference']:8.1f} ms/case"),
        ("ratio reference / jitted", f"{c['ratio_reference_over_jit']:8.0f} x"),
        ("max relative difference of metrics", f"{c['max_rel_diff_jit_vs_reference']:8.1e}"),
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


def snapshot_and_reexec(argv: list[str]) -> None:
    """Copy impulse_sweep/ to a temporary directory and re-run this script against the copy."""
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
    sys.stdout.flush()
    os.execve(sys.executable, [sys.executable, str(Path(__file__).resolve()), *argv], env)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="skip the 100,000-case sweep")
    parser.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    parser.add_argument("--jobs", type=int, default=2, help="workers for the sweeps [2]")
    parser.add_argument("--repeat", type=int, default=1, help="runs per sweep and cold run [1]")
    parser.add_argument("--keep", action="store_true", help="keep the temporary directory")
    parser.add_argument(
        "--settle", type=float, default=0.0, metavar="SECONDS",
        help="before each measurement, wait up to this long for other processes to go quiet",
    )  # fmt: skip
    args = parser.parse_args(argv)
    SETTLE["seconds"] = args.settle
    if "IMPULSE_BENCH_WORK" not in os.environ:
        snapshot_and_reexec(argv)  # does not return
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
        all60, paper = paper_params()
        results["dynamics"] = bench_dynamics(paper[0])
        print_dynamics(results["dynamics"])
        results["case"] = bench_case(all60, paper)
        print_case(results["case"])

        env = dict(os.environ)
        # Cold paper runs first: the last one's fresh cache serves the sweeps and warm runs.
        cold = bench_paper_cold(work, env, args.repeat)
        sizes = SWEEP_SIZES[:2] if args.quick else SWEEP_SIZES
        case_s = results["case"]["ms_per_paper_case_jit"] / 1e3
        results["sweeps"] = bench_sweeps(sizes, work, env, args.jobs, args.repeat, case_s)
        print_sweeps(results["sweeps"])
        results["paper"] = {"cold": cold, "warm": bench_paper_warm(work, env)}
        print_paper(results["paper"])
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

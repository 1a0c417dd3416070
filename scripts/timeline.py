"""Run a command with IMPULSE_SWEEP_TIMELINE set and print its timeline.

    python scripts/timeline.py impulse-sweep run CONFIG -j 2 --overwrite

Prints every mark (seconds from the launch, the process: parent or worker N, the event),
from the launch to the exit; the marks are `impulse_sweep.timeline.mark` calls.
"""

import os
import subprocess
import sys
import tempfile
import time


def main(command: list[str]) -> int:
    with tempfile.NamedTemporaryFile("r", suffix=".timeline") as log:
        env = {**os.environ, "IMPULSE_SWEEP_TIMELINE": log.name}
        launch = time.time()
        process = subprocess.Popen(command, env=env)
        code = process.wait()
        end = time.time()
        lines = [line.split(" ", 2) for line in log.read().splitlines()]
    marks = sorted((float(t), int(pid), event) for t, pid, event in lines)
    marks = [(launch, process.pid, "launch"), *marks, (end, process.pid, "exit")]
    names = {process.pid: "parent"}
    for _, pid, _ in marks:
        names.setdefault(pid, f"worker {len(names)}")
    for t, pid, event in marks:
        print(f"{t - launch:8.3f}  {names[pid]:<9}  {event}")
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Merging parts into cases.parquet: streamed when the parts are ordered ranges, else sorted.

Specification: sweep-runner issue section 2 (parts merged into one cases.parquet, one row per
case, sorted by case_id) and speed issue section 2 (memory stays flat: the usual merge streams
part by part instead of holding every row).
"""

from __future__ import annotations

import pyarrow.parquet as pq

from impulse_sweep import load_space, runner

SHORT = ["trajectory.duration=0.5", "simulation.t_end=0.5"]
SWEEP = "sweep={grid: {damping.K: [0.0, 0.5, 1.0, 1.5, 2.0], payload.force: [0.0, 20.0]}}"


def test_streamed_and_sorted_merges_give_the_same_file(tmp_path, monkeypatch):
    space = load_space("configs/paper.yaml", [*SHORT, SWEEP])
    streamed, resumed = tmp_path / "streamed", tmp_path / "resumed"
    runner.run(space, streamed, jobs=1, chunk_size=3)
    assert pq.ParquetFile(streamed / "cases.parquet").metadata.num_row_groups == 4  # one a part

    # A run stopped after three chunks (ids 0-2, 3-5, 6-8) whose middle part is lost, resumed
    # with another chunk size: its new part (3, 4, 5, 9) interleaves with 6-8, so the merge
    # must sort in memory.
    def stop_after_three_parts(done, total):
        if done >= 9:
            raise KeyboardInterrupt

    try:
        runner.run(space, resumed, jobs=1, chunk_size=3, progress=stop_after_three_parts)
    except KeyboardInterrupt:
        pass
    (resumed / "parts" / "part-0000000003-0000000005.parquet").unlink()
    runner.run(space, resumed, jobs=1, chunk_size=4)
    assert pq.ParquetFile(resumed / "cases.parquet").metadata.num_row_groups == 1  # sorted
    a = pq.read_table(streamed / "cases.parquet").drop(["wall_time_s"])
    b = pq.read_table(resumed / "cases.parquet").drop(["wall_time_s"])
    assert a.column("case_id").to_pylist() == list(range(10))
    assert a.equals(b)

"""Local batch sweeps through the packed engine: records the same for any --threads and --workers,
and a sweep killed with SIGKILL and resumed loses nothing and runs nothing twice."""

import json
import os
import signal

import pytest
from helpers import headless, kill_group, quiet, recorded, run_headless, wait_for_lines

from tmaze import batch

SPEC = """
output = "results.jsonl"
repeats = 2
[mazes]
generate = { sizes = "9:41:8", kind = "paper" }
[config]
preset = "table2"
heuristic = ["default", "greedy-deadend"]
episodes = 2500
"""
JOBS = 5 * 2 * 2
DROP = ("learning_time_s", "compile_time_s", "moves_per_s", "time", "machine")


def write(folder, text=SPEC):
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def outcomes(path) -> dict:
    """job_id -> record without its timings (and the host's machine block)."""
    out = {}
    for line in path.read_text().splitlines():
        record = json.loads(line)
        assert record["status"] == "ok"
        assert record["job_id"] not in out  # none twice
        out[record["job_id"]] = {k: v for k, v in record.items() if k not in DROP}
    return out


SMALL = SPEC.replace('"9:41:8"', '"7:15:4"').replace("2500", "150")


@pytest.mark.slow
def test_records_are_the_same_for_any_threads_and_workers(tmp_path):
    got = []
    for threads, workers in ((1, 1), (2, 1), (2, 2)):
        folder = tmp_path / f"t{threads}w{workers}"
        folder.mkdir()
        spec = batch.load_spec(write(folder, SMALL))
        summary = batch.run_sweep(spec, workers=workers, threads=threads, progress=quiet())
        assert summary.ran == 3 * 2 * 2 and summary.failed == 0
        got.append(outcomes(folder / "results.jsonl"))
    assert got[0] == got[1] == got[2]
    assert {r["threads"] for r in got[0].values()} == {1}


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sigkilled_packed_sweep_resumes_without_loss_or_duplicates(tmp_path):
    spec = write(tmp_path)
    results = tmp_path / "results.jsonl"
    proc = headless(["batch", spec, "--threads", "2"])
    try:
        wait_for_lines(results, 2, proc, timeout=120)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        kill_group(proc)
    assert proc.returncode == -signal.SIGKILL
    before = recorded(results)
    assert 2 <= len(before) < JOBS
    code, out, err = run_headless(["batch", spec, "--threads", "1"], timeout=240)
    assert code == 0, err
    assert f"{len(before)} already in" in err
    resumed = outcomes(results)
    assert sorted(resumed) == sorted(j.job_id for j in batch.load_spec(spec).jobs)
    # the runs of the first, killed sweep are the ones a whole sweep gives
    whole = tmp_path / "whole"
    whole.mkdir()
    assert batch.run_sweep(batch.load_spec(write(whole)), progress=quiet()).failed == 0
    assert outcomes(whole / "results.jsonl") == resumed

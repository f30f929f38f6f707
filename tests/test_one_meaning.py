"""One meaning for a job: a spec's records are the same field by field wherever its jobs run (one
process on one or two threads, shards, a real Dask cluster of one or two worker processes), for
every kind of job (the heuristics, replay, frontier starts, until covered and until optimal, with a
timeout), timings and the host aside."""

import json

import pytest
from test_batch import quiet

from tmaze import batch
from tmaze.batch.jobs import Spec

SPEC = """
output = "unused.jsonl"
timeout_s = 300
seeds = [3]
[mazes]
generate = {{ sizes = "9:13:4", kind = "{kind}" }}
[config]
preset = "table2"
{config}
"""
CONFIGS = [
    'heuristic = ["default", "deadend", "greedy"]\nepisodes = 150',
    'heuristic = "deadend"\nstart = "varied"\nreplay = "trail"\ntrail_length = 16\nepisodes = 150',
    'start = "frontier"\nreplay = "respawn"\nepisodes = 150',
    'heuristic = "deadend"\nstart = "varied"\nuntil = ["covered", "optimal"]\nepisodes = 4000',
]
APART = ("learning_time_s", "compile_time_s", "moves_per_s", "time", "machine", "host", "worker")


def spec_of(folder, output: str) -> Spec:
    """Every kind of job on paper and perfect mazes, in one spec writing `output`."""
    jobs = []
    for kind in ("paper", "perfect"):
        for k, config in enumerate(CONFIGS):
            path = folder / f"{kind}{k}.toml"
            path.write_text(SPEC.format(kind=kind, config=config))
            jobs += batch.load_spec(path).jobs
    return Spec(path=str(folder / "all.toml"), output=str(folder / output), jobs=jobs)


def records(path) -> dict:
    out = {}
    for line in path.read_text().splitlines():
        record = json.loads(line)
        assert record["status"] == "ok", record.get("error")
        assert record["job_id"] not in out
        out[record["job_id"]] = {k: v for k, v in record.items() if k not in APART}
    return out


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_records_are_the_same_wherever_the_jobs_run(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the cluster extra is not installed")
    spec = spec_of(tmp_path, "threads1.jsonl")
    n = len(spec.jobs)
    assert n == 2 * 2 * (3 + 1 + 1 + 2)
    got = {}
    for name, kw in {"threads1": dict(threads=1), "threads2": dict(threads=2)}.items():
        s = spec_of(tmp_path, f"{name}.jsonl")
        assert batch.run_sweep(s, progress=quiet(), **kw).failed == 0
        got[name] = records(tmp_path / f"{name}.jsonl")
    s = spec_of(tmp_path, "workers2.jsonl")
    assert batch.run_sweep(s, workers=2, progress=quiet()).failed == 0
    got["workers2"] = records(tmp_path / "workers2.jsonl")
    s = spec_of(tmp_path, "shards.jsonl")
    for k in (1, 2):
        assert batch.run_sweep(batch.shard(s, k, 2), progress=quiet()).failed == 0
    got["shards"] = records(tmp_path / "shards.jsonl")
    for workers in (1, 2):
        with distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=2,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster:
            s = spec_of(tmp_path, f"dask{workers}.jsonl")
            summary = batch.run_sweep(s, scheduler=cluster.scheduler_address, progress=quiet())
            assert summary.failed == 0
        got[f"dask{workers}"] = records(tmp_path / f"dask{workers}.jsonl")
    first = got["threads1"]
    assert len(first) == n
    reasons = {r["stop_reason"] for r in first.values()}
    assert {"budget", "greedy", "covered", "optimal"} <= reasons, reasons
    assert {r["engine"] for r in first.values()} == {"packed"}
    for name, other in got.items():
        assert other == first, name

"""Frontier starts against replay with varied starts: perfect mazes learned to 100 % coverage; the
whole command's wall seconds against its learning seconds, moves per free cell, moves/s and peak
memory of each run.

Each run is `tmaze train MAZE --json` in a fresh process (its wall time and peak RSS are its own:
interpreter start, maze loading, Taichi's start, the BFS and the result included), on the maze
`tmaze generate N --seed SEED --max-cells CELLS` writes (CELLS: 70,000,000, or N x N above it):

  frontier:        --start frontier --heuristic deadend --replay --max-moves 1000 --until covered
  replay-varied:   --start varied   --heuristic deadend --replay --until covered

Each train follows its maze's `tmaze generate` (--repeats times, the sizes in turn each round),
and a row gives the medians of its repeats, the wall / learning ratio with its range. Replay-varied
runs stop at --cap seconds of learning (its big mazes take far longer): the table then shows the
coverage reached. Prints a Markdown table (bench/README.md holds some), with the load average
before and after: on a shared machine the seconds are pessimistic.

Run: .venv/bin/python bench/frontier_scale.py [--sizes 2001,4001,8001] [--only frontier]
     [--seed 5] [--cap 300] [--repeats 3]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMON = ["--heuristic", "deadend", "--replay", "--until", "covered"]
VARIANTS = {
    "frontier": ["--start", "frontier", "--max-moves", "1000"],
    "replay-varied": ["--start", "varied"],
}


def run(argv: list[str]) -> tuple[dict, float, float]:
    """(the JSON record, wall seconds, peak RSS in MiB) of one `tmaze` process."""
    t = time.perf_counter()
    cmd = [sys.executable, "-m", "tmaze.cli", *argv]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}")
    return json.loads(out), time.perf_counter() - t, usage.ru_maxrss / 1024


def load() -> str:
    return " / ".join(f"{x:.1f}" for x in os.getloadavg())


def generate(n: int, seed: int, tmp: Path) -> tuple[str, list[str]]:
    """(the file, the --max-cells option) of the perfect maze of size n that `tmaze generate`
    writes into tmp."""
    path = str(tmp / f"perfect{n}.txt")
    cells = ["--max-cells", str(max(n * n, 70_000_000))]
    subprocess.run(
        [sys.executable, "-m", "tmaze.cli", "generate", str(n), "--seed", str(seed)]
        + [*cells, "-o", path],
        check=True,
    )
    return path, cells


def train(path: str, cells: list[str], name: str, cap: float) -> tuple[dict, float, float]:
    """run() of variant `name`'s `tmaze train` of the maze file."""
    argv = ["train", path, *cells, *COMMON, *VARIANTS[name], "--json", "-q"]
    if name == "replay-varied":
        argv += ["--time-limit", str(cap)]
    return run(argv)


def row(n: int, name: str, done: list[tuple[dict, float, float]]) -> str:
    """The table's row of a size and variant: medians of its runs (two threads: the moves differ
    from run to run), the wall / learning ratio with its range."""
    recs = [rec for rec, _, _ in done]
    learning = [max(rec["learning_time_s"], 1e-9) for rec in recs]
    walls = [wall for _, wall, _ in done]
    ratios = [wall / t for wall, t in zip(walls, learning, strict=True)]
    free = recs[0]["maze"]["free_cells"]
    moves = statistics.median(rec["moves"] for rec in recs)
    coverage = statistics.median(rec["coverage_pct"] for rec in recs)
    capped = " (cap)" if any(rec["stop_reason"] == "time_limit" for rec in recs) else ""
    optimal = sum(bool(rec["optimal"]) for rec in recs)
    spread = f" ({min(ratios):.2f}-{max(ratios):.2f})" if len(done) > 1 else ""
    return (
        f"| {n} | {free:,} | {name} | {coverage:.1f}{capped} | "
        f"{'yes' if optimal == len(recs) else f'{optimal} of {len(recs)}'} | "
        f"{statistics.median(learning):.1f} | {statistics.median(walls):.1f} | "
        f"{statistics.median(ratios):.2f}{spread} | {moves:,.0f} | {moves / free:,.1f} | "
        f"{statistics.median(rec['moves_per_s'] for rec in recs) / 1e6:.1f} | "
        f"{statistics.median(rss for _, _, rss in done):,.0f} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="101,201,401,1001,2001,4001")
    ap.add_argument("--seed", type=int, default=5, help="the mazes' seed")
    ap.add_argument("--cap", type=float, default=300.0, help="replay-varied time limit (s)")
    ap.add_argument("--only", choices=sorted(VARIANTS), help="one variant only")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each size and variant")
    args = ap.parse_args()
    variants = [args.only] if args.only else list(VARIANTS)
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"load average before: {load()} ({os.cpu_count()} cores)\n")
    runs = {(n, name): [] for n in sizes for name in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for n in sizes:
                for name in variants:
                    path, cells = generate(n, args.seed, Path(tmp))
                    runs[n, name].append(train(path, cells, name, args.cap))
                    print(f"{n} {name}: wall {runs[n, name][-1][1]:.1f} s", file=sys.stderr)
    print(
        "| size | free cells | variant | coverage % | optimal | learning s | wall s "
        "| wall / learning | moves | moves / free cell | M moves/s | peak RSS MiB |"
    )
    print("|---:|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for (n, name), done in runs.items():
        print(row(n, name, done))
    print(f"\n({time.strftime('%Y-%m-%d %H:%M')}; load average after: {load()})")


if __name__ == "__main__":
    main()

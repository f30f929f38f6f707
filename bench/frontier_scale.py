"""Frontier starts against replay with varied starts: perfect mazes learned to 100 % coverage; the
whole command's wall seconds against its learning seconds, moves per free cell, moves/s and peak
memory of each run.

Each run is `tmaze train MAZE --json` in a fresh process (its wall time and peak RSS are its own:
interpreter start, maze loading, Taichi's start, the BFS and the result included), on the maze
`tmaze generate N --seed SEED --max-cells CELLS` writes (CELLS: 70,000,000, or N x N above it):

  frontier:        --start frontier --heuristic deadend --replay --max-moves 1000 --until covered
  replay-varied:   --start varied   --heuristic deadend --replay --until covered

Replay-varied runs stop at --cap seconds of learning (its big mazes take far longer): the table
then shows the coverage reached. Prints a Markdown table (bench/README.md holds some), with the
load average before and after: on a shared machine the seconds are pessimistic.

Run: .venv/bin/python bench/frontier_scale.py [--sizes 2001,4001,8001] [--only frontier]
     [--seed 5] [--cap 300]
"""

import argparse
import json
import os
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="101,201,401,1001,2001,4001")
    ap.add_argument("--seed", type=int, default=5, help="the mazes' seed")
    ap.add_argument("--cap", type=float, default=300.0, help="replay-varied time limit (s)")
    ap.add_argument("--only", choices=sorted(VARIANTS), help="one variant only")
    args = ap.parse_args()
    variants = [args.only] if args.only else list(VARIANTS)
    print(f"load average before: {load()} ({os.cpu_count()} cores)\n")
    print(
        "| size | free cells | variant | coverage % | optimal | learning s | wall s "
        "| wall / learning | moves | moves / free cell | M moves/s | peak RSS MiB |"
    )
    print("|---:|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            path = str(Path(tmp) / f"perfect{n}.txt")
            cells = ["--max-cells", str(max(n * n, 70_000_000))]
            subprocess.run(
                [sys.executable, "-m", "tmaze.cli", "generate", str(n), "--seed", str(args.seed)]
                + [*cells, "-o", path],
                check=True,
            )
            for name in variants:
                argv = ["train", path, *cells, *COMMON, *VARIANTS[name], "--json", "-q"]
                if name == "replay-varied":
                    argv += ["--time-limit", str(args.cap)]
                rec, wall, rss = run(argv)
                free = rec["maze"]["free_cells"]
                learning = max(rec["learning_time_s"], 1e-9)
                capped = " (cap)" if rec["stop_reason"] == "time_limit" else ""
                print(
                    f"| {n} | {free:,} | {name} | {rec['coverage_pct']:.1f}{capped} | "
                    f"{'yes' if rec['optimal'] else 'no'} | {learning:.1f} | {wall:.1f} | "
                    f"{wall / learning:.2f} | {rec['moves']:,} | {rec['moves'] / free:,.1f} | "
                    f"{rec['moves_per_s'] / 1e6:.1f} | {rss:,.0f} |",
                    flush=True,
                )
    print(f"\n({time.strftime('%Y-%m-%d %H:%M')}; load average after: {load()})")


if __name__ == "__main__":
    main()

"""Frontier starts against replay with varied starts: perfect mazes from 101 x 101 to 4001 x 4001
learned to 100 % coverage; seconds, moves per free cell and peak memory of each run.

Each run is `tmaze train MAZE --json` in a fresh process (its peak RSS is its own, maze loading
and BFS included), on the maze `tmaze generate N --seed 0` writes:

  frontier:        --start frontier --heuristic deadend --replay --max-moves 1000 --until covered
  replay-varied:   --start varied   --heuristic deadend --replay --until covered

Replay-varied runs stop at --cap seconds of learning (its big mazes take far longer): the table
then shows the coverage reached. Prints a Markdown table (bench/README.md holds one).

Run: .venv/bin/python bench/frontier_scale.py [--sizes 101,201,...] [--cap 300] [--only frontier]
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="101,201,401,1001,2001,4001")
    ap.add_argument("--cap", type=float, default=300.0, help="replay-varied time limit (s)")
    ap.add_argument("--only", choices=sorted(VARIANTS), help="one variant only")
    args = ap.parse_args()
    variants = [args.only] if args.only else list(VARIANTS)
    print(
        "| size | free cells | variant | coverage % | learning s | moves | moves / free cell "
        "| peak RSS MiB | process s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            path = str(Path(tmp) / f"perfect{n}.txt")
            subprocess.run(
                [sys.executable, "-m", "tmaze.cli", "generate", str(n), "-o", path], check=True
            )
            for name in variants:
                argv = ["train", path, *COMMON, *VARIANTS[name], "--json", "-q"]
                if name == "replay-varied":
                    argv += ["--time-limit", str(args.cap)]
                rec, wall, rss = run(argv)
                cells = rec["maze"]["free_cells"]
                capped = " (cap)" if rec["stop_reason"] == "time_limit" else ""
                print(
                    f"| {n} | {cells:,} | {name} | {rec['coverage_pct']:.1f}{capped} | "
                    f"{rec['learning_time_s']:.1f} | {rec['moves']:,} | "
                    f"{rec['moves'] / cells:,.1f} | {rss:,.0f} | {wall:.0f} |",
                    flush=True,
                )
    print(f"\n({time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()

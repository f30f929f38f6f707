"""Big maze files: `tmaze generate N -o FILE` and loading FILE, wall seconds and peak memory.

Each measurement is a fresh process, timed from outside (interpreter start to exit, writing the
file included), with its own peak RSS. `--reference` also runs the same command with the carve
forced to the pure-Python walk (tmaze.core.generate.KERNEL_MIN_ROOMS raised), interleaved with the
default runs: the ratio is what to read on a loaded machine. `--before DIR` does the same with the
tmaze package found in DIR (e.g. `git worktree add /tmp/before COMMIT`). Figures are medians of
`--repeat`.

Run: .venv/bin/python bench/big_files.py --sizes 1001,2001,4001 [--kind paper] [--reference]
     [--before /tmp/before]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GENERATE = "from tmaze.cli import main; raise SystemExit(main({argv!r}))"
PYTHON_WALK = "import tmaze.core.generate as g; g.KERNEL_MIN_ROOMS = 1 << 62\n" + GENERATE
LOAD = "from tmaze.core.maze import load; load({path!r})"
BEFORE = "import sys; sys.path.insert(0, {tree!r})\n" + GENERATE


def measure(code: str) -> tuple[float, float]:
    """(wall seconds, peak RSS MB) of `python -c code` in a fresh process."""
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"big_files: {code!r} exited {proc.returncode}")
    return seconds, usage.ru_maxrss / 1024


def median_of(runs: list[tuple[float, float]]) -> tuple[float, float]:
    return statistics.median(s for s, _ in runs), max(mb for _, mb in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1001,2001,4001")
    ap.add_argument("--kind", default="perfect", choices=["perfect", "paper"])
    ap.add_argument("--braid", type=float, default=0.0)
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure (median; default 3)")
    ap.add_argument(
        "--reference", action="store_true", help="also time the pure-Python walk, interleaved"
    )
    ap.add_argument("--before", metavar="DIR", help="also time the tmaze package in DIR")
    args = ap.parse_args()
    print(
        "size   generate s  peak MB"
        + ("   python walk s  peak MB  ratio" if args.reference else "")
        + ("   before s  peak MB  ratio" if args.before else "")
        + "   load s  peak MB   file MB"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            path = str(Path(tmp) / f"m{n}.txt")
            argv = ["generate", str(n), "--kind", args.kind, "-o", path]
            argv += ["--braid", str(args.braid)] if args.braid else []
            gen, ref, old = [], [], []
            for _ in range(args.repeat):
                gen.append(measure(GENERATE.format(argv=argv)))
                if args.reference:
                    ref.append(measure(PYTHON_WALK.format(argv=argv)))
                if args.before:
                    old.append(measure(BEFORE.format(tree=args.before, argv=argv)))
            load = median_of([measure(LOAD.format(path=path)) for _ in range(args.repeat)])
            gen_s, gen_mb = median_of(gen)
            line = f"{n:<6} {gen_s:10.2f} {gen_mb:8.0f}"
            if args.reference:
                ref_s, ref_mb = median_of(ref)
                line += f" {ref_s:15.2f} {ref_mb:8.0f} {ref_s / gen_s:6.1f}"
            if args.before:
                old_s, old_mb = median_of(old)
                line += f" {old_s:10.2f} {old_mb:8.0f} {old_s / gen_s:6.1f}"
            line += f" {load[0]:8.2f} {load[1]:8.0f} {os.path.getsize(path) / 1e6:9.1f}"
            print(line, flush=True)
    when = time.strftime("%Y-%m-%d %H:%M")
    print(
        f"(wall seconds of each whole process, median of {args.repeat}; peak RSS the largest; "
        f"{args.kind}{f' braid {args.braid:g}' if args.braid else ''}; {when})"
    )


if __name__ == "__main__":
    main()

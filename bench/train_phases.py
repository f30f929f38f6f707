"""Where one `tmaze train` process spends its wall time: time stamps around the steps of the
command (reading the maze, Taichi's import and start, the kernels' loading, the engine's arrays,
the BFS, or a child process's: when the learning found it answered, and any wait for it; the
learning, the record), as a Markdown table.

The command runs in a child `python -c` process, as the console script would run it; the
interpreter's start before the first stamp and the exit after the last are measured from outside
(the process's wall time against its last stamp). The arrays are built in a thread beside Taichi's
start, so rows overlap: each says when the step began and how long it took.

Run: .venv/bin/python bench/train_phases.py MAZE [tmaze train options...]
  e.g. .venv/bin/python bench/train_phases.py huge.txt --max-cells 70000000 --start frontier \\
       --heuristic deadend --replay --max-moves 1000 --until covered
"""

import json
import os
import subprocess
import sys
import time

CHILD = r"""
import functools, importlib, json, sys, time
T0 = time.perf_counter()
stamps = []

def stamp(module, attr, label):
    owner = importlib.import_module(module)
    *path, name = attr.split(".")
    for part in path:
        owner = getattr(owner, part)
    f = getattr(owner, name)

    @functools.wraps(f)
    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            stamps.append((label, t - T0, time.perf_counter() - t))

    setattr(owner, name, timed)

import tmaze.cli
from tmaze.engine import async_engine, runtime

stamps.append(("interpreter's imports (numpy, the CLI)", 0.0, time.perf_counter() - T0))
for module, attr, label in [
    ("tmaze.core.maze", "load", "read and parse the maze"),
    ("tmaze.engine.runtime", "taichi", "import taichi"),
    ("tmaze.engine.runtime", "init", "import taichi and ti.init"),
    ("tmaze.engine.async_engine", "Engine.__init__", "engine: Taichi, kernels, arrays"),
    ("tmaze.engine.async_engine", "_initial_arrays", "  the arrays (thread)"),
    ("tmaze.engine.async_engine", "Engine.compile", "  load the kernels (stand-in)"),
    ("tmaze.core.metrics", "reach", "BFS: shortest path, reachable cells"),
    ("tmaze.core.background", "prepare", "the BFS child started, before the maze is read"),
    ("tmaze.learning.learner", "Learner._make_result", "result"),
    ("tmaze.records.record", "make_record", "JSON record (maze digest)"),
]:
    stamp(module, attr, label)
from tmaze.core import background

call_child = background.Later.__call__
seen_ready = background.Later.ready

def waited(self):
    t = time.perf_counter()
    try:
        return call_child(self)
    finally:
        waited_s = time.perf_counter() - t
        stamps.append((f"{self._fn.__name__} in a child process: the wait", t - T0, waited_s))

def ready(self):
    answered = seen_ready(self)
    if answered and not getattr(self, "stamped", False):
        self.stamped = True
        label = f"{self._fn.__name__} in a child process: answered by"
        stamps.append((label, time.perf_counter() - T0, 0.0))
    return answered

background.Later.__call__ = waited
background.Later.ready = ready
walks = []
greedy = async_engine.Engine.greedy_path

def greedy_path(self, *a):
    t = time.perf_counter()
    try:
        return greedy(self, *a)
    finally:
        walks.append(time.perf_counter() - t)

async_engine.Engine.greedy_path = greedy_path
sys.argv = ["tmaze", *sys.argv[1:]]
status = tmaze.cli.main()
sys.stdout.flush()
end = time.perf_counter() - T0
longest = {}  # per step its longest call (the engine's, not its stand-in's)
for label, start, seconds in stamps:
    if seconds >= longest.get(label, (0, -1))[1]:
        longest[label] = (start, seconds)
rows = sorted(longest.items(), key=lambda item: item[1][0])
print(json.dumps({"rows": rows, "walks": walks, "end": end}), file=sys.stderr)
runtime.exit_now(status)  # as the console script ends
sys.exit(status)
"""


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        raise SystemExit(__doc__)
    argv = ["train", *sys.argv[1:], "--json", "-q"]
    print(f"load average before: {' / '.join(f'{x:.1f}' for x in os.getloadavg())}")
    t = time.time()
    proc = subprocess.run([sys.executable, "-c", CHILD, *argv], capture_output=True, text=True)
    done = time.time()
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    record = json.loads(proc.stdout)
    phases = json.loads(proc.stderr.strip().splitlines()[-1])
    wall = done - t
    print(
        f"\nwall {wall:.2f} s, learning {record['learning_time_s']:.2f} s "
        f"(wall / learning {wall / record['learning_time_s']:.2f})\n"
    )
    print("| step | from s | seconds |")
    print("|---|---:|---:|")
    for label, (start, seconds) in phases["rows"]:
        print(f"| {label} | {start:.2f} | {seconds:.3f} |")
    walks = phases["walks"]
    print(f"| greedy path walks outside the learning ({len(walks)}) | | {sum(walks):.3f} |")
    print(f"| learning (`learning_time_s`) | | {record['learning_time_s']:.3f} |")
    print(f"| interpreter start and exit (wall - last stamp) | | {wall - phases['end']:.3f} |")


if __name__ == "__main__":
    main()

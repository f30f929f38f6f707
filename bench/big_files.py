"""Big maze files: `tmaze generate N -o FILE` and loading FILE, wall seconds and peak memory.

Each measurement runs in a fresh process, so its peak RSS is its own. `--reference` also times,
in the same run, the list-based carve tmaze used before (a neighbour list per room, a candidate
list per step): the ratio is what to read on a loaded machine.

Run: .venv/bin/python bench/big_files.py --sizes 1001,2001,4001 [--reference]
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
t = time.perf_counter()
{body}
seconds = time.perf_counter() - t
rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({{"s": seconds, "rss_mb": rss_mb}}))
"""

GENERATE = "from tmaze.cli import main; assert main(['generate', '{n}', '-o', '{path}']) == 0"
LOAD = "from tmaze.maze import load; load('{path}')"
REFERENCE = """
import numpy as np
rows = cols = ({n} - 1) // 2
nbrs = []
for i in range(rows):
    for j in range(cols):
        k = i * cols + j
        nbrs.append(tuple(m for ok, m in ((i > 0, k - cols), (i < rows - 1, k + cols),
                                          (j > 0, k - 1), (j < cols - 1, k + 1)) if ok))
buf = np.random.Generator(np.random.PCG64(0)).random(rows * cols).tolist()[::-1]
visited = bytearray(rows * cols)
visited[0] = 1
unvisited = [len(n) for n in nbrs]
for m in nbrs[0]:
    unvisited[m] -= 1
stack, src, dst = [0], [], []
while stack:
    cur = stack[-1]
    if not unvisited[cur]:
        stack.pop()
        continue
    cand = [m for m in nbrs[cur] if not visited[m]]
    nxt = cand[int(buf.pop() * len(cand))]
    src.append(cur)
    dst.append(nxt)
    visited[nxt] = 1
    for m in nbrs[nxt]:
        unvisited[m] -= 1
    stack.append(nxt)
"""


def measure(body: str) -> dict:
    code = CHILD.format(body=body)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1001,2001,4001")
    ap.add_argument("--reference", action="store_true", help="also time the old list-based carve")
    args = ap.parse_args()
    print(
        "size   generate s  peak MB   load s  peak MB   file MB"
        + ("   old carve s  ratio" if args.reference else "")
    )
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            path = Path(tmp) / f"m{n}.txt"
            gen = measure(GENERATE.format(n=n, path=path))
            load = measure(LOAD.format(path=path))
            line = (
                f"{n:<6} {gen['s']:10.2f} {gen['rss_mb']:8.0f} {load['s']:8.2f} "
                f"{load['rss_mb']:8.0f} {path.stat().st_size / 1e6:9.1f}"
            )
            if args.reference:
                ref = measure(REFERENCE.format(n=n))
                line += f" {ref['s']:13.2f} {ref['s'] / gen['s']:6.1f}"
            print(line, flush=True)
            path.unlink()
    when = time.strftime("%Y-%m-%d %H:%M")
    print(f"(wall seconds inside each process, from importing tmaze to done; {when})")


if __name__ == "__main__":
    main()

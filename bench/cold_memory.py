"""The whole `tmaze train` command on fresh memory and on memory used a moment ago: frontier_scale's
frontier run of one size, each train right after its maze's `tmaze generate` (cold), against the
same with this process touching and freeing --warm-mib of memory between the two (warm), the two
alternating, medians of --rounds each.

On a VM whose balloon device reports free pages to the host (virtio-balloon free page reporting:
said at the start, from /sys), memory no process used in the last seconds goes back to the host,
and touching it again costs a host-side fault per page; memory freed a moment ago is still the
guest's. A train at 8001 x 8001 maps 1.4 GB, so the difference between the two rows is what this
machine's memory adds to the command's wall, the code being the same.

Run: .venv/bin/python bench/cold_memory.py [--size 8001] [--rounds 5] [--seed 5] [--warm-mib 1600]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from frontier_scale import generate, load, row, train

BALLOON, FREE_PAGE_REPORTING = "0x0005", 5
"""The virtio device id of a balloon, and the feature bit of its free page reporting."""


def free_page_reporting(devices: Path = Path("/sys/bus/virtio/devices")) -> str:
    """Whether a virtio balloon among `devices` reports free pages to the host: yes, no, or
    unknown (no such folder)."""
    if not devices.is_dir():
        return "unknown"
    for dev in devices.iterdir():
        try:
            if (dev / "device").read_text().strip() == BALLOON:
                return "yes" if (dev / "features").read_text()[FREE_PAGE_REPORTING] == "1" else "no"
        except (OSError, IndexError):
            continue
    return "no"


TOUCH = "import sys, numpy; numpy.ones(int(sys.argv[1]) << 20, numpy.uint8)"
"""A process writing argv[1] MiB, which it gives back as it exits (in a process of its own: a
train's peak RSS counts the image of the process it was started from)."""


def touch_and_free(mib: int) -> None:
    """Memory written and freed just before the next process maps its own."""
    subprocess.run([sys.executable, "-c", TOUCH, str(mib)], check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=8001)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=5, help="the maze's seed")
    ap.add_argument("--warm-mib", type=int, default=1600, help="memory touched before warm runs")
    args = ap.parse_args()
    print(f"virtio-balloon free page reporting: {free_page_reporting()}")
    print(f"load average before: {load()} ({os.cpu_count()} cores)\n")
    runs = {"frontier, cold": [], "frontier, warm": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for mode, done in runs.items():
                path, cells = generate(args.size, args.seed, Path(tmp))
                if mode.endswith("warm"):
                    touch_and_free(args.warm_mib)
                done.append(train(path, cells, "frontier", 0))
                print(f"{mode}: wall {done[-1][1]:.1f} s", file=sys.stderr)
    print(
        "| size | free cells | run | coverage % | optimal | learning s | wall s "
        "| wall / learning | moves | moves / free cell | M moves/s | peak RSS MiB |"
    )
    print("|---:|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for mode, done in runs.items():
        print(row(args.size, mode, done))
    print(f"\n({time.strftime('%Y-%m-%d %H:%M')}; load average after: {load()})")


if __name__ == "__main__":
    main()

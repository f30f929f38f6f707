"""What a tiled value layout could save: random walks over an (N, N, 4) i32 value array laid out
row-major and in 8 x 8-cell tiles, the engine's access pattern without its algorithm.

Each walker reads the four values of its cell and writes one (an atomic min, as the exact update
does), then steps to a random neighbour (clamped at the edges); every L moves it jumps to a cell
drawn uniformly (L = 8: episodes as short as frontier episodes are, each starting somewhere new;
L = 1000: long walks; L = 1: every access a jump, the worst case). Prints nanoseconds per move of
both layouts at each size, each on an array with numpy's transparent huge pages (2 MB, what the
engine's arrays get) and on one without (4 KB pages: what the TLB costs), all measured in the same
run, interleaved, the median of --repeat rounds.
The machine exposes no hardware cache counters (`perf stat -e instructions true` says not
supported), so this stands in for counting misses.

Run: .venv/bin/python bench/value_locality.py [--sizes 55,1001,4001,8001] [--threads 1]
"""

import argparse
import os
import statistics
import time

import numpy as np

from tmaze.engine import runtime

ti = runtime.taichi()
i32, i64, u64 = ti.i32, ti.i64, ti.u64
nd = ti.types.ndarray
TILE = 8


@ti.func
def index(r, c, a, width, tiled: ti.template()):
    """The value slot of action a at cell (r, c): row-major, or 8 x 8-cell tiles of 4 actions."""
    k = 0
    if ti.static(tiled):
        tiles_per_row = (width + TILE - 1) // TILE
        tile = (r // TILE) * tiles_per_row + c // TILE
        k = (tile * TILE * TILE + (r % TILE) * TILE + c % TILE) * 4 + a
    else:
        k = (r * width + c) * 4 + a
    return k


@ti.func
def xorshift(z):
    z ^= z << u64(13)
    z ^= z >> u64(7)
    z ^= z << u64(17)
    return z


@ti.kernel
def walk(
    value: nd(dtype=i32, ndim=1),
    seeds: nd(dtype=u64, ndim=1),
    width: i32,
    moves: i64,
    jump_every: i64,
    tiled: ti.template(),
) -> i64:
    total = i64(0)
    for w in range(seeds.shape[0] * 1024):  # one walker per 1024 iterations: every thread works
        if w % 1024 == 0:
            z = seeds[w // 1024]
            r, c = 0, 0
            acc = i64(0)
            k = i64(0)
            while k < moves:
                if k % jump_every == 0:
                    z = xorshift(z)
                    r = ti.cast((z >> u64(32)) % u64(width), i32)
                    c = ti.cast(z % u64(width), i32)
                v = value[index(r, c, 0, width, tiled)]
                for a in ti.static(range(1, 4)):
                    v = ti.min(v, value[index(r, c, a, width, tiled)])
                z = xorshift(z)
                a = ti.cast(z & u64(3), i32)
                ti.atomic_min(value[index(r, c, a, width, tiled)], v + 1)
                if a == 0:
                    r = ti.max(r - 1, 0)
                elif a == 1:
                    r = ti.min(r + 1, width - 1)
                elif a == 2:
                    c = ti.max(c - 1, 0)
                else:
                    c = ti.min(c + 1, width - 1)
                acc += v
                k += 1
            total += acc
    return total


def ns_per_move(value, seeds, n, moves, jump, tiled) -> float:
    t = time.perf_counter()
    walk(value, seeds, n, moves, jump, tiled)
    return (time.perf_counter() - t) * 1e9 / (moves * seeds.size)


def allocate(cells: int, huge_pages: bool) -> np.ndarray:
    """The value array, with or without numpy's transparent huge pages (2 MB instead of 4 KB,
    where the kernel allows them: numpy asks for them by default for big arrays)."""
    from numpy._core import multiarray

    before = multiarray._get_madvise_hugepage()
    multiarray._set_madvise_hugepage(huge_pages)
    try:
        return np.full(cells * 4, 2**30, np.int32)
    finally:
        multiarray._set_madvise_hugepage(before)


VARIANTS = [(True, False), (True, True), (False, False), (False, True)]
"""(huge pages, tiled): the engine's case first."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="55,1001,4001,8001")
    ap.add_argument("--jumps", default="1,8,1000", help="moves between jumps")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--moves", type=int, default=2_000_000, help="per walker and round")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    runtime.init(args.threads)
    seeds = np.arange(1, args.threads + 1, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    print(f"load average before: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)\n")
    print(f"{args.threads} walker(s), ns per move, median of {args.repeat}\n")
    print(
        "| size | value MiB | moves between jumps | row-major ns | tiled 8 x 8 ns "
        "| row-major, 4 KB pages | tiled, 4 KB pages |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n in (int(s) for s in args.sizes.split(",")):
        padded = -(-n // TILE) * TILE  # tiles cover whole rows and columns
        arrays = {huge: allocate(padded * padded, huge) for huge in (True, False)}
        for jump in (int(j) for j in args.jumps.split(",")):
            times = {v: [] for v in VARIANTS}
            for huge, tiled in VARIANTS:
                ns_per_move(arrays[huge], seeds, n, 1000, jump, tiled)  # compile, touch
            for _ in range(args.repeat):
                for huge, tiled in VARIANTS:
                    ns = ns_per_move(arrays[huge], seeds, n, args.moves, jump, tiled)
                    times[huge, tiled].append(ns)
            cols = " | ".join(f"{statistics.median(times[v]):.1f}" for v in VARIANTS)
            mib = arrays[True].nbytes / 2**20
            print(f"| {n} | {mib:,.0f} | {jump} | {cols} |", flush=True)
        del arrays
    print(f"\n({time.strftime('%Y-%m-%d %H:%M')}; load average after: {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()

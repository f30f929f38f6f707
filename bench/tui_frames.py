"""Frame cost of the TUI's maze view, and frames/s vs learning speed of the live app.

    .venv/bin/python bench/tui_frames.py [SIZE ...]      (default: 55 201)

Part 1 draws one frame of a learned SIZE x SIZE perfect maze the way the compositor does (update the
snapshot, render every line of the view): cold (empty strip cache, every row new) and warm (the next
frame of the same run). Part 2 runs the real app headless for a few seconds with an endless budget
and reports the frames the UI received per second and the learner's moves/s, next to `Learner.run()`
alone on the same thread budget.
"""

import asyncio
import sys
import time

from tmaze.generate import generate
from tmaze.learn import Learner, make_config
from tui.app import make_app

TERMINAL = (160, 50)


def learned_snapshots(maze, n=10):
    """n snapshots of consecutive 20 ms chunks, from a run a few chunks old."""
    learner = Learner(maze, make_config(episodes=10**9, heuristic="deadend", start="varied"))
    events = learner.run(chunk_s=0.02, coverage=True, snapshot=True)
    snaps = [next(events).snapshot for _ in range(10 + n)][-n:]
    events.close()
    return snaps


async def frame_cost(size: int, terminal=TERMINAL) -> None:
    maze = generate(size, size, seed=1)
    snaps = learned_snapshots(maze)
    app = make_app(maze, make_config(episodes=1), autostart=False)
    async with app.run_test(size=terminal):
        view = app.view
        # cold: every row drawn anew; warm: consecutive frames, rows unchanged since the last
        # frame come from the strip cache (what the running app does)
        for label, clear in (("cold", True), ("warm", False)):
            view._strips.clear()
            view.update_snapshot(snaps[0])
            times = []
            for snap in snaps[1:]:
                if clear:
                    view._strips.clear()
                t = time.perf_counter()
                view.update_snapshot(snap)
                for y in range(view.content_size.height):
                    view.render_line(y)
                times.append(time.perf_counter() - t)
            times.sort()
            print(f"{size}x{size} frame ({label}, {view.scale_text}, terminal "
                  f"{terminal[0]}x{terminal[1]}): median {times[len(times) // 2] * 1e3:.1f} ms, "
                  f"max {times[-1] * 1e3:.1f} ms")


async def live(size: int, seconds: float = 4.0) -> None:
    maze = generate(size, size, seed=1)
    config = make_config(episodes=10**9, heuristic="deadend", start="varied")
    app = make_app(maze, config)
    async with app.run_test(size=TERMINAL) as pilot:
        while app.progress is None:
            await pilot.pause(0.05)
        f0, m0, t0 = app.frames, app.progress.moves, time.perf_counter()
        await pilot.pause(seconds)
        f1, m1, t1 = app.frames, app.progress.moves, time.perf_counter()
    ui_rate = (m1 - m0) / (t1 - t0)
    print(f"{size}x{size} live app: {(f1 - f0) / (t1 - t0):.1f} frames/s, "
          f"{ui_rate / 1e6:.1f} M moves/s")
    learner = Learner(maze, config)
    events = learner.run(chunk_s=0.02)
    first = next(events)
    t = time.perf_counter()
    while time.perf_counter() - t < seconds:
        last = next(events)
    events.close()
    rate = (last.moves - first.moves) / (time.perf_counter() - t)
    print(f"{size}x{size} headless Learner: {rate / 1e6:.1f} M moves/s")


async def main(sizes):
    for size in sizes:
        await frame_cost(size)
        if size // 2 + 3 > TERMINAL[1]:
            await frame_cost(size, (size + 50, size // 2 + 4))  # a terminal big enough for 1:1
        await live(size)


if __name__ == "__main__":
    asyncio.run(main([int(a) for a in sys.argv[1:]] or [55, 201]))

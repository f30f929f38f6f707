"""Frame cost of the TUI's maze view, frames/s vs learning speed of the live app, and how long the
UI thread is blocked when `n` makes a new big maze.

    .venv/bin/python bench/tui_frames.py [SIZE ...]      (default: 55 201)
    .venv/bin/python bench/tui_frames.py --new-maze [SIZE] [ROUNDS]   (default: 1001, 3)

Part 1 draws one frame of a learned SIZE x SIZE perfect maze the way the compositor does (update the
snapshot, render every line of the view): cold (empty strip cache, every row new) and warm (the next
frame of the same run). Part 2 runs the real app headless for a few seconds with an endless budget
and reports the frames the UI received per second and the learner's moves/s, next to `Learner.run()`
alone on the same thread budget.

`--new-maze` learns a SIZE x SIZE maze in the app, presses `n`, and measures the UI event loop's
longest stall (a task that sleeps 2 ms and records the gaps between its wake-ups: a key waits at
most that long) from the key press until the new maze is learning and has shown a frame. The
reference, in the same round, is the same window of plain learning with no key pressed.
"""

import asyncio
import os
import sys
import threading
import time

from tmaze.core.generate import generate
from tmaze.learning.learner import Learner, make_config
from tui.app import make_app

# The app draws as in a true-colour terminal whatever TERM the shell has (TERM=xterm alone means
# 16 colours: the glyph drawing, which is another frame cost).
os.environ.setdefault("COLORTERM", "truecolor")
TERMINAL = (160, 50)
DEBUG = False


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
            print(
                f"{size}x{size} frame ({label}, {view.scale_text}, terminal "
                f"{terminal[0]}x{terminal[1]}): median {times[len(times) // 2] * 1e3:.1f} ms, "
                f"max {times[-1] * 1e3:.1f} ms"
            )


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
    print(
        f"{size}x{size} live app: {(f1 - f0) / (t1 - t0):.1f} frames/s, "
        f"{ui_rate / 1e6:.1f} M moves/s"
    )
    learner = Learner(maze, config)
    events = learner.run(chunk_s=0.02)
    first = next(events)
    t = time.perf_counter()
    while time.perf_counter() - t < seconds:
        last = next(events)
    events.close()
    rate = (last.moves - first.moves) / (time.perf_counter() - t)
    print(f"{size}x{size} headless Learner: {rate / 1e6:.1f} M moves/s")


class KeyProbe:
    """Latencies of key-like events: a thread (like Textual's input thread) hands the UI's loop a
    callback every few ms, as a terminal's key is handed to it, and records how long it took to
    run. It needs the GIL to post and the loop to be free to run, as a key does."""

    def __init__(self, loop: asyncio.AbstractEventLoop, every_s: float = 0.005) -> None:
        self.loop, self.every_s = loop, every_s
        self.phase = "learning"
        self.latencies: dict[str, list[float]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            handled = threading.Event()
            t, phase = time.perf_counter(), self.phase

            def record(t=t, phase=phase, handled=handled):
                self.latencies.setdefault(phase, []).append(time.perf_counter() - t)
                handled.set()

            self.loop.call_soon_threadsafe(record)
            handled.wait(10.0)

    def take(self) -> dict[str, list[float]]:
        taken, self.latencies = self.latencies, {}
        return taken

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


async def loop_gaps(probe: KeyProbe, seconds: float | None = None, phase=None, tick_s=0.002):
    """({phase: gaps (s)} between wake-ups of a task sleeping tick_s, {phase: probe latencies}),
    for `seconds`, or until phase() returns None."""
    gaps: dict[str, list[float]] = {}
    probe.take()
    start = last = time.perf_counter()
    name = phase() if phase else "learning"
    while name is not None and (seconds is None or last - start < seconds):
        probe.phase = name
        await asyncio.sleep(tick_s)
        now = time.perf_counter()
        gaps.setdefault(name, []).append(now - last - tick_s)
        if DEBUG and now - last > 0.1:
            print(f"  {name}: {1e3 * (now - last):.0f} ms stall at +{now - start:.2f} s")
        last = now
        assert now - start < 120.0, f"timed out in {name}"
        name = phase() if phase else "learning"
    return gaps, probe.take()


def gap_summary(gaps: dict) -> str:
    parts = []
    for name, values in gaps.items():
        values = sorted(values)
        p99 = values[min(len(values) - 1, int(0.99 * len(values)))]
        parts.append(f"{name}: max {values[-1] * 1e3:.0f} ms, p99 {p99 * 1e3:.0f} ms")
    return "; ".join(parts)


def longest(measures: dict) -> float:
    return max(max(values) for values in measures.values())


AFTER_FIRST_FRAME_S = 1.0
"""How long the window after `n` goes on once the new maze has shown its first frame."""


async def new_maze_round(app, pilot, probe: KeyProbe, label: str) -> tuple[dict, tuple]:
    """3 s of plain learning, then `n` and the window until the new maze has learned for
    AFTER_FIRST_FRAME_S: ({measure: longest}, (moves/s, frames/s) of the plain learning)."""
    await pilot.pause(0.5)
    m0, f0, t0 = app.progress.moves, app.frames, time.perf_counter()
    plain, plain_keys = await loop_gaps(probe, 3.0)
    seconds = time.perf_counter() - t0
    rates = ((app.progress.moves - m0) / seconds, (app.frames - f0) / seconds)
    generation = app.generation
    t = time.perf_counter()
    app.simulate_key("n")  # as a terminal would: the key event is queued, not awaited
    shown = []

    def phase(g=generation):
        if app.generation == g:
            return "generating"
        if app.learner is None:
            return "new learner"
        if app.progress is None:
            return "first frame"
        if not shown:
            shown.append(time.perf_counter())
        return "learning" if time.perf_counter() - shown[0] < AFTER_FIRST_FRAME_S else None

    gaps, keys = await loop_gaps(probe, phase=phase)
    print(
        f"{label}: `n` -> new maze shown after {shown[0] - t:.1f} s. UI loop stalls: "
        f"{gap_summary(gaps)}. Key latency: {gap_summary(keys)}. Plain learning before: "
        f"{gap_summary(plain)}; key latency {gap_summary(plain_keys)}"
    )
    longest_of = {
        "loop stall after `n`": longest(gaps),
        "key latency after `n`": longest(keys),
        "loop stall, plain learning": longest(plain),
        "key latency, plain learning": longest(plain_keys),
    }
    return longest_of, rates


async def new_maze(size: int, rounds: int) -> None:
    maze = generate(size, size, seed=1)
    config = make_config(episodes=10**9, heuristic="deadend", start="varied")
    app = make_app(maze, config, kind="perfect", maze_seed=1)
    worst: dict[str, list[float]] = {}
    rates = []
    async with app.run_test(size=(170, 55)) as pilot:
        probe = KeyProbe(asyncio.get_running_loop())
        try:
            while app.progress is None:
                await pilot.pause(0.05)
            for r in range(rounds):
                label = f"round {r + 1}: {size}x{size}"
                longest_of, rate = await new_maze_round(app, pilot, probe, label)
                for name, value in longest_of.items():
                    worst.setdefault(name, []).append(value)
                rates.append(rate)
        finally:
            probe.close()
    for name, values in worst.items():
        values = sorted(values)
        print(
            f"longest {name}, over {rounds} rounds: median {values[len(values) // 2] * 1e3:.0f}"
            f" ms, max {values[-1] * 1e3:.0f} ms"
        )
    moves, frames = (sorted(x)[len(x) // 2] for x in zip(*rates, strict=True))
    print(f"plain learning in the app: median {moves / 1e6:.1f} M moves/s, {frames:.1f} frames/s")


async def main(sizes):
    for size in sizes:
        await frame_cost(size)
        if size // 2 + 3 > TERMINAL[1]:
            await frame_cost(size, (size + 50, size // 2 + 4))  # a terminal big enough for 1:1
        await live(size)


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--new-maze"]:
        numbers = [int(a) for a in args[1:]]
        asyncio.run(new_maze(*(numbers + [1001, 3][len(numbers) :])))
    else:
        asyncio.run(main([int(a) for a in args] or [55, 201]))

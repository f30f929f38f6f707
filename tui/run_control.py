"""Run control: pause, step and speed, and the pacing of the learner worker against the UI.

The UI thread calls `run`, `pause`, `step`, `faster`, `slower` and `ui_drew`; the worker thread
calls `drive(learner, ...)`, which asks the Learner's `run()` generator for one chunk at a time
(pause = not asking, step = asking once) and hands progress to the UI at a capped frame rate.
A Taichi kernel holds the GIL while it runs, so chunks are short, and after a frame or a key the
worker waits until the UI has drawn before it starts the next chunk. Before each GIL-heavy step
(a chunk, a frame's rows) it also waits until the UI thread has finished what it was doing (a
paint, a plot's redraw, a key's handler): the two share one GIL, so the UI's work is done first
and in one go instead of in slices between kernels (bench/tui_frames.py --new-maze).
"""

import threading
import time
from collections.abc import Callable

from tmaze.learning.learner import Progress

SPEEDS = [
    # (chunk budget s, pause after each chunk s): the learner sizes a chunk's moves by wall time,
    # at least one move per agent, so the tiny budgets are slow motion.
    (1e-6, 0.2),
    (1e-5, 0.05),
    (1e-4, 0.02),
    (0.001, 0.005),
    (0.005, 0.001),
    (0.01, 0.001),
    (0.02, 0.001),
    (0.05, 0.001),
]
DEFAULT_SPEED = 6
DRAW_WAIT_S = 0.25
"""The longest the worker waits for the UI to draw (a hidden or busy screen must not stall it)."""


def default_learner_factory(maze, config, *, shortest: int | None):
    """The Learner of one run (the apps take another factory for tests)."""
    from tmaze.learning.learner import Learner

    return Learner(maze, config, shortest=shortest)


def auto_fps(cells: int) -> float:
    """20 frames/s, 10 for big mazes: each frame costs the learner a snapshot, which grows
    with the maze."""
    return 20.0 if cells <= 128 * 128 else 10.0


def speed_text(level: int) -> str:
    chunk_s, pause_s = SPEEDS[level]
    chunk = f"{chunk_s * 1e3:g} ms" if chunk_s >= 1e-3 else f"{chunk_s * 1e6:g} µs"
    text = f"{level + 1}/{len(SPEEDS)}: {chunk} chunks"
    return text + (f" + {pause_s * 1e3:g} ms pause" if pause_s > 0.002 else "")


class RunControl:
    """What the keys ask of the running learner, and the handshake that keeps the UI fluid."""

    def __init__(self, *, running: bool = True, speed: int = DEFAULT_SPEED) -> None:
        self.speed = max(0, min(len(SPEEDS) - 1, speed))
        self._go = threading.Event()
        if running:
            self._go.set()
        self._wake = threading.Event()
        self._suspended = threading.Event()
        """Set while a new maze is being made: the learner waits (a frame of a big maze holds the
        GIL for a long time, and its run is about to be discarded)."""
        self._drawn = threading.Event()
        """Set once the UI has drawn the last frame posted (the worker waits for it)."""
        self._drawn.set()
        self._steps = 0
        self._steps_lock = threading.Lock()
        self._refresh = threading.Event()
        """Set when the UI wants the last frame again (the inspector moved while paused)."""
        self.engine_lock = threading.Lock()
        """One learner at a time: a cancelled worker finishes its chunk and lets go first."""
        self.call_on_ui: Callable[[Callable[[], None]], object] | None = None
        """Schedules a callable on the UI thread's event loop (set by the app once it runs)."""

    # -- the UI's side ---------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._go.is_set()

    def run(self) -> None:
        self._go.set()
        self._wake.set()

    def pause(self) -> None:
        self._go.clear()
        self._wake.set()

    def step(self) -> None:
        """Pause, and learn one more chunk."""
        self._go.clear()
        with self._steps_lock:
            self._steps += 1
        self._wake.set()

    def new_run(self) -> None:
        """A restart drops the steps asked of the old run and wakes the old worker to leave."""
        with self._steps_lock:
            self._steps = 0
        self._wake.set()

    def refresh(self) -> None:
        """Have the worker post its last frame again, made anew (it reads the inspector's cell
        on its own thread, where the learner runs)."""
        self._refresh.set()
        self._wake.set()

    def suspend(self) -> None:
        self._suspended.set()

    def resume(self) -> None:
        self._suspended.clear()
        self._wake.set()

    def faster(self) -> None:
        self.speed = min(self.speed + 1, len(SPEEDS) - 1)

    def slower(self) -> None:
        self.speed = max(self.speed - 1, 0)

    def hold(self) -> None:
        """Keep the worker from starting its next chunk until `ui_drew` (after a key or frame)."""
        self._drawn.clear()

    def ui_drew(self) -> None:
        self._drawn.set()

    # -- the worker's side -----------------------------------------------------------------------
    def wait_for_ui(self) -> None:
        """Block until the UI's event loop has run what was queued before (at most DRAW_WAIT_S):
        a paint or handler in progress ends before the worker takes the GIL again."""
        if self.call_on_ui is None:
            return
        idle = threading.Event()
        try:
            self.call_on_ui(idle.set)
        except RuntimeError:  # the loop has closed
            return
        idle.wait(DRAW_WAIT_S)

    def _wait_turn(
        self, cancelled: Callable[[], bool], repost: Callable[[], None] = lambda: None
    ) -> tuple[bool, bool]:
        """Block until running or a step is asked for, and not suspended; (go on, this chunk is a
        single step). repost() when a refresh is asked for meanwhile."""
        while not cancelled():
            if self._refresh.is_set() and not self._suspended.is_set():
                self._refresh.clear()
                repost()
            if not self._suspended.is_set():
                if self._go.is_set():
                    return True, False
                with self._steps_lock:
                    if self._steps > 0:
                        self._steps -= 1
                        return True, True
            self._wake.wait(0.05)
            self._wake.clear()
        return False, False

    def drive(
        self,
        learner,
        *,
        fps: float,
        post: Callable[[Progress], None],
        cancelled: Callable[[], bool],
    ) -> bool:
        """Run the learner chunk by chunk as the keys say, calling post(progress) for each frame
        (at most fps a second, always for a step, a pause and the last one); True when the run
        ended, False when cancelled."""
        return self.drive_many(
            [learner], fps=fps, post=lambda _, progress: post(progress), cancelled=cancelled
        )

    def drive_many(
        self,
        learners: list,
        *,
        fps: float,
        post: Callable[[int, Progress], None],
        cancelled: Callable[[], bool],
    ) -> bool:
        """`drive` for several learners on this one thread (compare mode): one chunk of each in
        turn with the same time budget, so each gets the same share of the cores whatever its
        speed. The keys act on all of them (a step is one chunk of each). post(i, progress) for
        learner i's frames; True when every run ended, False when cancelled."""
        runs = [
            learner.run(chunk_s=SPEEDS[self.speed][0], coverage=True, snapshot=True)
            for learner in learners
        ]
        frame_s = 1.0 / fps
        last_post = [0.0] * len(runs)
        pending: list[Progress | None] = [None] * len(runs)  # the newest progress not shown yet
        shown: list[Progress | None] = [None] * len(runs)  # the last progress posted
        active = list(range(len(runs)))

        def repost() -> None:
            for i, progress in enumerate(shown):
                if progress is not None:
                    post(i, progress)

        try:
            while active:
                if not self._go.is_set():
                    for i, progress in enumerate(pending):
                        if progress is not None:
                            post(i, progress)  # show where it paused
                            shown[i], pending[i] = progress, None
                go, single = self._wait_turn(cancelled, repost)
                if not go:
                    for learner in learners:
                        learner.cancel()
                    return False
                self._drawn.wait(DRAW_WAIT_S)
                chunk_s, pause_s = SPEEDS[self.speed]
                dropped = False
                for i in list(active):
                    learner = learners[i]
                    # Coverage and a snapshot cost milliseconds: only for chunks that end a frame.
                    due = single or time.monotonic() + chunk_s >= last_post[i] + frame_s
                    learner.chunk_s = chunk_s
                    learner.want_coverage = learner.want_snapshot = due
                    self.wait_for_ui()
                    if self._suspended.is_set() and not single:
                        dropped = True  # a new maze came while waiting: the run is to be dropped
                        break
                    progress = next(runs[i], None)
                    if progress is None:
                        active.remove(i)
                        continue
                    if due or progress.done:
                        self._drawn.clear()
                        self.wait_for_ui()  # post computes the frame's rows: numpy over the maze
                        post(i, progress)
                        last_post[i], pending[i], shown[i] = time.monotonic(), None, progress
                    else:
                        pending[i] = progress
                    if progress.done:
                        active.remove(i)
                if active and not dropped:
                    time.sleep(pause_s)  # the UI thread gets the GIL
            return True
        finally:
            for run in runs:
                run.close()

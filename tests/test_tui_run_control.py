"""RunControl's pacing of the learner worker against the UI thread, with a fake learner and a fake
UI loop (no Textual, no Taichi)."""

import threading
from dataclasses import dataclass

import pytest

from tui import run_control
from tui.run_control import RunControl

WAIT_S = 10.0  # longer than any test needs: a wait that ends early ended for its reason


@dataclass
class FakeProgress:
    done: bool = False


class FakeLearner:
    """run() yields one progress per chunk and logs it; the last of `chunks` is done."""

    def __init__(self, log: list, chunks: int) -> None:
        self.log, self.chunks = log, chunks
        self.chunk_s = 0.0
        self.want_coverage = self.want_snapshot = False

    def run(self, chunk_s, coverage, snapshot):
        for i in range(self.chunks):
            self.log.append("chunk")
            yield FakeProgress(done=i == self.chunks - 1)

    def cancel(self) -> None:
        self.log.append("cancel")


def test_wait_for_ui_blocks_until_the_ui_loop_has_run_its_callback(monkeypatch):
    monkeypatch.setattr(run_control, "DRAW_WAIT_S", WAIT_S)
    control = RunControl()
    queued, queued_event = [], threading.Event()
    control.call_on_ui = lambda callback: (queued.append(callback), queued_event.set())
    returned = threading.Event()
    worker = threading.Thread(target=lambda: (control.wait_for_ui(), returned.set()))
    worker.start()
    assert queued_event.wait(WAIT_S)
    assert not returned.wait(0.05)  # the UI is busy: its callback has not run yet
    queued[0]()  # the UI loop gets to it
    assert returned.wait(WAIT_S)
    worker.join()


def test_wait_for_ui_returns_at_once_without_a_loop_or_with_a_closed_one():
    control = RunControl()
    control.wait_for_ui()  # before the app runs: nothing to wait for

    def closed(callback):
        raise RuntimeError("Event loop is closed")

    control.call_on_ui = closed
    control.wait_for_ui()


def test_drive_asks_the_ui_before_every_chunk_and_every_posted_frame():
    control = RunControl()
    log = []
    control.call_on_ui = lambda callback: (log.append("ui"), callback())
    ended = control.drive(
        FakeLearner(log, chunks=3),
        fps=1e9,  # every chunk ends a frame
        post=lambda progress: (log.append("post"), control.ui_drew()),
        cancelled=lambda: False,
    )
    assert ended
    assert log == ["ui", "chunk", "ui", "post"] * 3


@pytest.mark.parametrize("learners", [1, 2])
def test_a_chunk_is_dropped_when_a_new_maze_comes_while_the_worker_waits(learners):
    """drive (one learner) and drive_many (compare mode) alike."""
    control = RunControl()
    log, cancelled = [], threading.Event()

    def ui_call(callback):
        log.append("ui")
        control.suspend()  # `n` pressed while the worker waited for the UI
        cancelled.set()  # and the app then drops this run
        callback()

    control.call_on_ui = ui_call
    ended = control.drive_many(
        [FakeLearner(log, chunks=3) for _ in range(learners)],
        fps=1e9,
        post=lambda i, progress: log.append("post"),
        cancelled=cancelled.is_set,
    )
    # no chunk of the run about to be dropped
    assert not ended and log == ["ui"] + ["cancel"] * learners


class NamedLearner(FakeLearner):
    def __init__(self, log: list, chunks: int, name: str) -> None:
        super().__init__(log, chunks)
        self.name = name
        self.budgets = []

    def run(self, chunk_s, coverage, snapshot):
        for i in range(self.chunks):
            self.budgets.append(self.chunk_s)
            self.log.append(self.name)
            yield FakeProgress(done=i == self.chunks - 1)


def test_drive_many_gives_every_learner_one_chunk_of_the_same_budget_in_turn():
    """Compare mode's fairness: round robin, the same chunk budget, the finished ones left out."""
    control = RunControl()
    log, posts = [], []
    control.call_on_ui = lambda callback: callback()
    learners = [NamedLearner(log, 3, "a"), NamedLearner(log, 1, "b"), NamedLearner(log, 2, "c")]
    ended = control.drive_many(
        learners,
        fps=1e9,
        post=lambda i, progress: (posts.append(i), control.ui_drew()),
        cancelled=lambda: False,
    )
    assert ended
    assert log == ["a", "b", "c", "a", "c", "a"]
    assert posts == [0, 1, 2, 0, 2, 0]
    budgets = {budget for learner in learners for budget in learner.budgets}
    assert budgets == {run_control.SPEEDS[control.speed][0]}


def test_drive_many_steps_every_learner_once_and_cancels_all():
    control = RunControl(running=False)
    log, cancelled = [], threading.Event()
    control.call_on_ui = lambda callback: callback()
    learners = [NamedLearner(log, 5, "a"), NamedLearner(log, 5, "b")]
    control.step()
    thread = threading.Thread(
        target=control.drive_many,
        args=(learners,),
        kwargs=dict(
            fps=1e9,
            post=lambda i, progress: control.ui_drew(),
            cancelled=cancelled.is_set,
        ),
    )
    thread.start()
    deadline = threading.Event()
    while log.count("a") + log.count("b") < 2 and not deadline.wait(0.01):
        pass
    cancelled.set()
    control.pause()
    thread.join(WAIT_S)
    assert not thread.is_alive()
    assert [entry for entry in log if entry in "ab"] == ["a", "b"]  # one step: one chunk each
    assert log.count("cancel") == 2

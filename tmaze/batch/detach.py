"""`tmaze batch SPEC --detach`: the sweep in a session of its own, so that it outlives the terminal
or SSH connection that started it, and the command returns at once.

The child is `python -m tmaze.cli batch ...` started with `start_new_session` (no controlling
terminal, so no hang-up from one), SIGHUP ignored (inherited across exec, and the sweep respects an
inherited SIG_IGN), stdin from /dev/null and stdout + stderr appended to a log beside the results.
Nothing of the caller's terminal or pipes stays open in it: `ssh host 'tmaze batch s.toml
--detach'` returns as soon as the sweep has started. The child's pid goes to a pidfile beside the
results (removed by the child when it ends).
"""

import contextlib
import os
import signal
import subprocess
import sys
import time

from tmaze.core.errors import TmazeError

START_WAIT_S = 1.0
"""How long --detach watches the child for an early failure (a lock held, a bad spec) before
returning."""


def log_and_pid_paths(output) -> tuple[str, str]:
    """`results.log` and `results.pid` beside `results.jsonl`."""
    stem = os.path.splitext(os.fspath(output))[0]
    return stem + ".log", stem + ".pid"


def _tail(path, lines: int = 3) -> str:
    try:
        with open(path, "rb") as f:
            text = f.read()[-4000:].decode("utf-8", "replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-lines:])


def start(argv: list[str], output) -> tuple[int, str, str]:
    """Start `tmaze batch *argv` detached; (pid, log, pidfile). An early failure of the child
    raises TmazeError with the end of its log."""
    from tmaze.core.io import atomic_write

    log_path, pid_path = log_and_pid_paths(output)
    try:
        log = open(log_path, "ab")
    except OSError as e:
        raise TmazeError(f"{log_path}: cannot write the log: {e.strerror or e}") from None
    hup = getattr(signal, "SIGHUP", None)
    old = signal.signal(hup, signal.SIG_IGN) if hup else None  # inherited by the child
    env = dict(os.environ, TMAZE_PIDFILE=os.path.abspath(pid_path))
    try:
        with log:
            child = subprocess.Popen(
                [sys.executable, "-m", "tmaze.cli", "batch", *argv],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                start_new_session=True,
                close_fds=True,
                env=env,
            )
    finally:
        if hup:
            signal.signal(hup, old)
    atomic_write(pid_path, f"{child.pid}\n")
    deadline = time.monotonic() + START_WAIT_S
    while time.monotonic() < deadline:
        if child.poll() is not None:
            if child.returncode == 0:
                break  # nothing to do: it already finished
            raise TmazeError(
                f"the detached sweep stopped at once (exit {child.returncode}); "
                f"{log_path} says: {_tail(log_path)}"
            )
        time.sleep(0.05)
    return child.pid, log_path, pid_path


@contextlib.contextmanager
def pidfile_of_this_process():
    """In the detached child: remove the pidfile its parent wrote when the sweep ends."""
    path = os.environ.pop("TMAZE_PIDFILE", None)
    try:
        yield
    finally:
        if path:
            with contextlib.suppress(OSError, ValueError):
                with open(path) as f:
                    mine = int(f.read().strip() or 0) == os.getpid()
                if mine:
                    os.unlink(path)

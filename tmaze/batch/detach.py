"""`tmaze batch SPEC --detach`: the sweep in a session of its own, so that it outlives the terminal
or SSH connection that started it, and the command returns once it has started.

The hand-over holds the results file's lock from start to end, so two `--detach` of one spec
started together cannot both start a sweep:
1. the starting command takes the lock (a sweep already writing the file: refused at once);
2. it starts the child, which inherits the lock's open file (a flock belongs to the open file,
   so the lock stays held while either process has it) and two pipes;
3. it writes the pidfile (the child's pid) and only then tells the child to go; a pidfile that
   cannot be written ends the child before it does anything;
4. the child adopts the inherited lock, opens the results file and says it is ready; the starting
   command then prints `started pid ...` and returns 0. A child that ends before it is ready (a
   bad spec, a full disk) is reported with its exit status and the end of its log.

The child is `python -m tmaze.cli batch ...` started with `start_new_session` (no controlling
terminal, so no hang-up from one), SIGHUP ignored (inherited across exec, and the sweep respects an
inherited SIG_IGN), stdin from /dev/null and stdout + stderr appended to a log beside the results.
Nothing of the caller's terminal or pipes stays open in it: `ssh host 'tmaze batch s.toml
--detach'` returns as soon as the sweep has started. The child removes the pidfile when it ends,
if the pidfile still names it.
"""

import contextlib
import os
import select
import signal
import subprocess
import sys
import time

from tmaze.core.errors import TmazeError
from tmaze.core.io import open_regular, read_regular

READY_WAIT_S = 60.0
"""How long --detach waits for the child to load the spec and open the results file before it
returns anyway (the child is running, only slow to start)."""

HANDOVER_ENV = "TMAZE_DETACH_FDS"
"""`LOCK:GO:READY`: the inherited lock's descriptor and the two pipes of the hand-over."""


def log_and_pid_paths(output) -> tuple[str, str]:
    """`results.log` and `results.pid` beside `results.jsonl`."""
    stem = os.path.splitext(os.fspath(output))[0]
    return stem + ".log", stem + ".pid"


def _tail(path, lines: int = 3) -> str:
    try:  # a regular file only: a FIFO in its place must not hang the hand-over
        with open_regular(path, what="log") as f:
            f.seek(max(0, os.fstat(f.fileno()).st_size - 4000))
            text = f.read(4000).decode("utf-8", "replace")
    except (OSError, TmazeError):
        return ""
    return " / ".join(text.strip().splitlines()[-lines:])


def _wait_ready(fd: int, timeout_s: float) -> bool | None:
    """True when the child said it is ready, False when it closed its end first (it ended),
    None when it said nothing within `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    data = b""
    while b"ok" not in data:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        readable, _, _ = select.select([fd], [], [], left)
        if not readable:
            continue
        chunk = os.read(fd, 16)
        if not chunk:
            return False
        data += chunk
    return True


def _early_end(child, log_path: str) -> TmazeError:
    code = child.wait()
    error = TmazeError(
        f"the detached sweep ended before it started (exit {code}); {log_path} says: "
        f"{_tail(log_path) or 'nothing'}"
    )
    error.exit_status = code if code in (1, 2) else 1
    return error


def start(argv: list[str], output, lock_fd: int) -> tuple[int, str, str]:
    """Start `tmaze batch *argv` detached, handing it the lock held on `lock_fd`; (pid, log,
    pidfile) once it has opened the results file. TmazeError (exit 2, or the child's own exit
    status) when it cannot start or ends before it is ready."""
    from tmaze.batch.results import open_for_append
    from tmaze.core.io import atomic_write, check_output

    log_path, pid_path = log_and_pid_paths(output)
    check_output(pid_path, "pid file")  # before anything starts
    try:
        log = os.fdopen(open_for_append(log_path), "ab")
    except OSError as e:
        raise TmazeError(f"{log_path}: cannot write the log: {e.strerror or e}") from None
    go_r, go_w = os.pipe()
    ready_r, ready_w = os.pipe()
    hup = getattr(signal, "SIGHUP", None)
    old = signal.signal(hup, signal.SIG_IGN) if hup else None  # inherited by the child
    env = dict(
        os.environ,
        TMAZE_PIDFILE=os.path.abspath(pid_path),
        **{HANDOVER_ENV: f"{lock_fd}:{go_r}:{ready_w}"},
    )
    try:
        with log:
            child = subprocess.Popen(
                [sys.executable, "-m", "tmaze.cli", "batch", *argv],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                start_new_session=True,
                pass_fds=(lock_fd, go_r, ready_w),
                env=env,
            )
    except OSError as e:
        for fd in (go_r, go_w, ready_r, ready_w):
            os.close(fd)
        raise TmazeError(f"cannot start the detached sweep: {e.strerror or e}") from None
    finally:
        if hup:
            signal.signal(hup, old)
    os.close(go_r)
    os.close(ready_w)
    try:
        try:
            atomic_write(pid_path, f"{child.pid}\n")
        except BaseException:
            os.close(go_w)  # no "go": the child ends without running anything
            go_w = None
            child.wait()
            raise
        with contextlib.suppress(BrokenPipeError):  # the child is gone already: it says so below
            os.write(go_w, b"go")
        os.close(go_w)
        go_w = None
        ready = _wait_ready(ready_r, READY_WAIT_S)
    finally:
        if go_w is not None:
            os.close(go_w)
        os.close(ready_r)
    if ready is False:
        error = _early_end(child, log_path)
        _remove_pidfile(pid_path, child.pid)
        raise error
    return child.pid, log_path, pid_path


class Handover:
    """The detached child's side: the inherited lock, and the pipes to the starting command."""

    def __init__(self, lock_fd: int, go_fd: int, ready_fd: int):
        self.lock_fd, self.go_fd, self.ready_fd = lock_fd, go_fd, ready_fd

    @classmethod
    def from_environment(cls) -> "Handover | None":
        """The hand-over of a detached child (the variable is removed: not for grandchildren)."""
        text = os.environ.pop(HANDOVER_ENV, None)
        if text is None:
            return None
        try:
            lock_fd, go_fd, ready_fd = (int(x) for x in text.split(":"))
        except ValueError:
            return None
        return cls(lock_fd, go_fd, ready_fd)

    def wait_for_go(self) -> bool:
        """Block until the starting command has written the pidfile; False when it gave up."""
        data = b""
        with contextlib.suppress(OSError):
            while len(data) < 2:
                chunk = os.read(self.go_fd, 2 - len(data))
                if not chunk:
                    break
                data += chunk
        with contextlib.suppress(OSError):
            os.close(self.go_fd)
        return data == b"go"

    def ready(self) -> None:
        """Tell the starting command that the sweep has opened its results file."""
        with contextlib.suppress(OSError):
            os.write(self.ready_fd, b"ok")
        self.close()

    def close(self) -> None:
        if self.ready_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.ready_fd)
            self.ready_fd = None


def _remove_pidfile(path: str, pid: int) -> None:
    with contextlib.suppress(OSError, ValueError):  # TmazeError is a ValueError
        mine = int(read_regular(path, 64, "pidfile").strip() or 0) == pid
        if mine:
            os.unlink(path)


@contextlib.contextmanager
def pidfile_of_this_process():
    """In the detached child: remove the pidfile its parent wrote when the sweep ends."""
    path = os.environ.pop("TMAZE_PIDFILE", None)
    try:
        yield
    finally:
        if path:
            _remove_pidfile(path, os.getpid())

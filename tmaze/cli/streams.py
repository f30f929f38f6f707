"""Standard streams that a caller closed (`tmaze batch spec >&- 2>&-`, a daemon's start-up).

A closed descriptor 0, 1 or 2 is a trap: the next file the process opens gets that number, and
whatever writes to "stderr" (Python, Taichi's C++ runtime, a child process) then writes into that
file, a results file or a lock. So every closed one is pointed at /dev/null before anything is
opened. Then, in Python:
- a closed stderr takes the progress and messages silently (nobody can read them);
- a closed stdout raises OSError(EBADF) on the first write, which the CLI reports as one line
  (exit 1): a command asked for output it cannot deliver fails, one that writes nothing to stdout
  (a sweep) runs as usual.
"""

import errno
import io
import os
import sys


class ClosedStdout(io.TextIOBase):
    """sys.stdout when descriptor 1 was closed: nothing to flush, every write an EBADF."""

    def write(self, text: str) -> int:
        if not text:
            return 0
        raise OSError(errno.EBADF, "it was closed", "stdout")

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        return False

    def fileno(self) -> int:
        return 1  # /dev/null: writes below Python's level (a child process) go nowhere

    def reconfigure(self, **kwargs) -> None:
        """Nothing to reconfigure (as TextIOWrapper.reconfigure, for code that sets errors)."""


def ensure_std_streams() -> set[int]:
    """Point closed descriptors 0, 1, 2 at /dev/null and give Python usable sys.stdout and
    sys.stderr for them; returns the descriptors that were closed."""
    closed = set()
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDONLY if fd == 0 else os.O_WRONLY)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
            closed.add(fd)
    # sys.__stdout__ too: Taichi takes a sys.stdout that is not sys.__stdout__ for a notebook's
    if 1 in closed or sys.stdout is None:
        sys.stdout = sys.__stdout__ = ClosedStdout()
    if 2 in closed or sys.stderr is None:
        sys.stderr = sys.__stderr__ = open(2, "w", closefd=False)  # noqa: SIM115 (fd 2 itself)
    return closed

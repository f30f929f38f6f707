"""On a host of `tmaze batch --hosts`: run a Dask process, and end it when its SSH session ends.

    python -m tmaze.batch.on_host -m distributed.cli.dask_spec SCHEDULER --spec '{...}'

runs the module after `-m` as `python -m` would, with a watch on stdin. Dask's SSH deployment
starts each remote process in an SSH session without a terminal, so nothing tells the process when
that session ends: OpenSSH's sshd ignores the signal Dask sends at teardown, and a sweep killed
with SIGKILL sends nothing at all. Stdin is the session's channel, though, and it reaches EOF as
soon as the session is gone. Then the process is asked to stop (SIGTERM: Dask closes its workers)
and, if it is still there a few seconds later, ends at once. The worker processes a Dask nanny
started end with it (Dask's own watch on their parent).
"""

import os
import runpy
import signal
import sys
import threading

GRACE_S = 5.0
"""How long a process whose session ended may take to close its workers."""


def _watch_stdin() -> None:
    try:
        while os.read(0, 4096):
            pass
    except OSError:
        pass
    os.kill(os.getpid(), signal.SIGTERM)
    threading.Timer(GRACE_S, os._exit, args=(1,)).start()


def main(argv: list[str]) -> None:
    if len(argv) < 2 or argv[0] != "-m":
        sys.exit("usage: python -m tmaze.batch.on_host -m MODULE [ARGS...]")
    threading.Thread(target=_watch_stdin, daemon=True).start()
    sys.argv = [argv[1], *argv[2:]]
    runpy.run_module(argv[1], run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main(sys.argv[1:])

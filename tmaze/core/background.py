"""A function run in a child process while this one goes on: a sweep's mazes and shortest paths
are made there while this process starts Taichi and compiles its kernel, and so is a big maze's
BFS while a run's engine is first built (both single-threaded Python, so another core does the
work meanwhile).

    later = background.start(fn, *args)
    ...                      # other work here
    later.ready()            # has the child answered? (never waits)
    result = later()         # waits for the child; re-raises what fn raised

The child is a fresh interpreter (`python -m tmaze.core.background`) fed (fn, args) as a pickle on
stdin: never a fork (this process may hold Taichi's threads), and unlike multiprocessing's spawn
it does not re-run the caller's main script (a script without a __main__ guard would run its
sweep again in the child).

A caller that knows a child will be wanted can start it ahead, before it has the arguments:
`prepare("module:function")` starts the next start()'s child now and has it run that function
(say, start Taichi) while this process goes on.
"""

import atexit
import importlib
import os
import pickle
import subprocess
import sys
import threading

_prepared: subprocess.Popen | None = None
"""The child prepare() started, until a start() takes it."""


def prepare(warm: str) -> None:
    """Start the next start()'s child now; it runs `warm` ("module:function", no arguments)
    and then waits for its call. A child that is never called ends with this process."""
    global _prepared
    if _prepared is None:
        _prepared = _spawn(warm)


def start(fn, *args) -> "Later":
    """fn(*args) in a child process (the prepared one, if any); returns a Later that waits for
    the result. fn must be importable by name, args and result picklable. When no child can
    start or it fails, the result is computed in this process when asked."""
    global _prepared
    payload = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
    proc, _prepared = _prepared, None
    if proc is None or proc.poll() is not None:  # none prepared, or it died warming up
        proc = _spawn()
    if proc is None:
        return Later(fn, args, None)
    return Later(fn, args, proc, payload)


def _spawn(*warm: str) -> subprocess.Popen | None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "tmaze.core.background", *warm],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    except OSError:  # no processes here (limits, a sandbox)
        return None


@atexit.register
def _end_unused() -> None:
    if _prepared is not None:
        _prepared.kill()
        _prepared.wait()


class Later:
    """fn(*args), made by the child process `proc` (None: made here, when called)."""

    def __init__(self, fn, args, proc, payload=b""):
        self._fn, self._args = fn, args
        self._out = {}
        self._talk = None
        if proc is not None:
            # the pipe takes 64 KB at a time: a thread feeds it and collects the answer
            def talk():
                self._out["answer"] = proc.communicate(payload)[0]

            self._talk = threading.Thread(target=talk)
            self._talk.start()

    def ready(self) -> bool:
        """Calling waits for no child: it has answered or died, or there is none (the call
        then makes the result here)."""
        return self._talk is None or not self._talk.is_alive()

    def __call__(self):
        if self._talk is None:
            return self._fn(*self._args)
        self._talk.join()
        try:
            ok, value = pickle.loads(self._out["answer"])
        except (KeyError, EOFError, pickle.UnpicklingError):  # the child died or said nothing
            return self._fn(*self._args)
        if not ok:
            raise value
        return value


def _child() -> None:
    if len(sys.argv) > 1:
        module, name = sys.argv[1].split(":")
        try:
            getattr(importlib.import_module(module), name)()
        except Exception:  # noqa: BLE001 (the call meets the same trouble and hands it over)
            pass
    try:
        fn, args = pickle.load(sys.stdin.buffer)
    except EOFError:  # prepared, and never called
        return
    try:
        answer = (True, fn(*args))
    except Exception as e:  # noqa: BLE001 (handed to the parent, which raises it)
        answer = (False, e)
    pickle.dump(answer, sys.stdout.buffer, protocol=pickle.HIGHEST_PROTOCOL)


if __name__ == "__main__":
    _child()

"""A function run in a child process while this one goes on: a sweep's mazes and shortest paths
are made there while this process starts Taichi and compiles its kernel, and so is a big maze's
BFS while a run's engine is first built (both single-threaded Python, so another core does the
work meanwhile).

    later = background.start(fn, *args)
    ...                      # other work here
    result = later()         # waits for the child; re-raises what fn raised

The child is a fresh interpreter (`python -m tmaze.core.background`) fed (fn, args) as a pickle on
stdin: never a fork (this process may hold Taichi's threads), and unlike multiprocessing's spawn
it does not re-run the caller's main script (a script without a __main__ guard would run its
sweep again in the child).
"""

import os
import pickle
import subprocess
import sys
import threading


def start(fn, *args):
    """fn(*args) in a child process; returns a function that waits for the result. fn must be
    importable by name, args and result picklable. When no child can start or it fails, the
    result is computed in this process when asked."""
    payload = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tmaze.core.background"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    except OSError:  # no processes here (limits, a sandbox)
        return lambda: fn(*args)
    out = {}
    # the pipe takes 64 KB at a time: a thread feeds it and collects the answer
    talk = threading.Thread(target=lambda: out.update(answer=proc.communicate(payload)[0]))
    talk.start()

    def result():
        talk.join()
        try:
            ok, value = pickle.loads(out["answer"])
        except (KeyError, EOFError, pickle.UnpicklingError):  # the child died or said nothing
            return fn(*args)
        if not ok:
            raise value
        return value

    return result


def _child() -> None:
    fn, args = pickle.load(sys.stdin.buffer)
    try:
        answer = (True, fn(*args))
    except Exception as e:  # noqa: BLE001 (handed to the parent, which raises it)
        answer = (False, e)
    pickle.dump(answer, sys.stdout.buffer, protocol=pickle.HIGHEST_PROTOCOL)


if __name__ == "__main__":
    _child()

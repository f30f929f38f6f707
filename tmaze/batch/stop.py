"""Stopping a sweep: SIGINT, SIGTERM and SIGHUP set a flag that the executors poll between chunks.

A hang-up that the sweep's parent chose to ignore (`nohup`, or `--detach`, which starts the sweep
in a session of its own) stays ignored: the inherited SIG_IGN is respected, never replaced.
"""

import contextlib
import signal
import threading

SIGNAL_HUP = getattr(signal, "SIGHUP", signal.SIGTERM)
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, SIGNAL_HUP: 128 + SIGNAL_HUP}
"""Exit status after each stop signal (128 + its number, as shells report it)."""


class Stop:
    """Set by SIGINT / SIGTERM / SIGHUP (or by hand); executors poll it between chunks."""

    def __init__(self):
        self.signum = None
        self._event = threading.Event()

    def set(self, signum=None) -> None:
        if self.signum is None:
            self.signum = signum
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    @property
    def exit_status(self) -> int | None:
        return SIGNAL_EXIT.get(self.signum, 128 + self.signum) if self.signum else None

    @contextlib.contextmanager
    def on_signals(self):
        """Route the stop signals to this flag while inside (main thread only; else a no-op).
        A signal ignored on entry (nohup's SIGHUP) is left ignored."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {}

        def handler(signum, frame):
            self.set(signum)

        for sig in SIGNAL_EXIT:
            if signal.getsignal(sig) is signal.SIG_IGN:
                continue
            old[sig] = signal.signal(sig, handler)
        try:
            yield self
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)

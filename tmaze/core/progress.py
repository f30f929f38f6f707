"""Progress on stderr, shared by train, bench and batch: a bar redrawn in place on a terminal, plain
periodic lines on a log (a pipe, SSH without -t, cron, a detached sweep's log file), never both;
nothing at all when quiet.

When the stream breaks (the SSH session that read it is gone: EPIPE, or a full disk), the line goes
silent and points the stream's descriptor at /dev/null, so that neither the run nor Python's flush
at exit fails because nobody reads the progress any more."""

import contextlib
import os
import sys
import time


def silence(stream) -> None:
    """Point `stream`'s descriptor at /dev/null: later writes and the flush at exit succeed."""
    with contextlib.suppress(Exception):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, stream.fileno())
        os.close(null)


class ProgressLine:
    """Report `fraction` done with a short text. On a TTY the line is redrawn at most `tty_every_s`;
    elsewhere a full line is printed at most every `log_every_s`. `message()` prints a line of its
    own (even when quiet if `always`) without breaking the bar."""

    def __init__(
        self,
        label: str,
        stream=None,
        quiet: bool = False,
        log_every_s: float = 5.0,
        tty_every_s: float = 0.1,
        tty: bool | None = None,
    ):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        if tty is None:
            tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.tty = tty
        self.every_s = tty_every_s if self.tty else log_every_s
        self._last = -float("inf")
        self._bar = ""  # the bar last drawn on a terminal, redrawn after a message
        self.broken = False

    def _write(self, text: str) -> None:
        if self.broken:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # EPIPE, ENOSPC, a closed file
            self.broken = True
            silence(self.stream)

    def due(self) -> bool:
        """Whether update() would draw now: a caller skips making a costly text otherwise."""
        return not self.quiet and time.monotonic() - self._last >= self.every_s

    def update(self, fraction: float, text: str, force: bool = False) -> None:
        now = time.monotonic()
        if self.quiet or (not force and now - self._last < self.every_s):
            return
        self._last = now
        fraction = min(max(fraction, 0.0), 1.0)
        if self.tty:
            width = 24
            filled = int(round(fraction * width))
            bar = "#" * filled + "-" * (width - filled)
            self._bar = f"{self.label} [{bar}] {100 * fraction:5.1f}% {text}"
            self._write(f"\r\x1b[2K{self._bar}")
        else:
            self._write(f"{self.label}: {100 * fraction:5.1f}% {text}\n")

    def message(self, text: str, always: bool = False) -> None:
        """A line of its own, `label: text`; on a terminal the bar is drawn again below it."""
        if self.quiet and not always:
            return
        if self.tty:
            redraw = self._bar if not self.quiet else ""
            self._write(f"\r\x1b[2K{self.label}: {text}\n{redraw}")
        else:
            self._write(f"{self.label}: {text}\n")

    def close(self) -> None:
        """End the bar's line (on a TTY) so what follows starts on a fresh line."""
        if self._bar and not self.quiet:
            self._write("\n")
        self._bar = ""


def clock(seconds: float) -> str:
    """Seconds as H:MM:SS."""
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"

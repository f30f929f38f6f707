"""Progress on stderr: a bar redrawn in place on a terminal, plain periodic lines on a log (a pipe,
SSH without -t, cron), never both; nothing at all when quiet."""

import sys
import time


class ProgressLine:
    """Report `fraction` done with a short text. On a TTY the line is redrawn at most `tty_every_s`;
    elsewhere a full line is printed at most every `log_every_s`."""

    def __init__(self, label: str, stream=None, quiet: bool = False, log_every_s: float = 5.0,
                 tty_every_s: float = 0.1):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_s = tty_every_s if self.tty else log_every_s
        self._last = -float("inf")
        self._drawn = False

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
            self.stream.write(f"\r\x1b[2K{self.label} [{bar}] {100 * fraction:5.1f}% {text}")
            self._drawn = True
        else:
            self.stream.write(f"{self.label}: {100 * fraction:5.1f}% {text}\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (on a TTY) so what follows starts on a fresh line."""
        if self._drawn and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

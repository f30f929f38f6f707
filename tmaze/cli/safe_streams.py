"""What the CLI prints passes through here (tmaze.core.printable): every write to stdout and stderr
has its control characters escaped and keeps to the stream's encoding, so a string from a file
cannot clear the screen and an ASCII-only stream (`PYTHONIOENCODING=ascii`, `LC_ALL=C
PYTHONUTF8=0`) never raises UnicodeEncodeError.
"""

import codecs
import contextlib
import sys

from tmaze.core.printable import encodable, escape_controls, one_line

__all__ = ["SafeStream", "one_line", "safe_streams"]


class SafeStream:
    """A text stream writing through to `stream`, escaping control characters and keeping to its
    encoding; everything else (flush, fileno, isatty, buffer, ...) is the wrapped stream's."""

    def __init__(self, stream):
        self._stream = stream
        encoding = getattr(stream, "encoding", None) or "utf-8"
        try:
            codecs.lookup(encoding)
        except LookupError:
            encoding = "utf-8"
        self._encoding = encoding

    def write(self, text) -> int:
        if not isinstance(text, str):
            return self._stream.write(text)
        self._stream.write(encodable(escape_controls(text), self._encoding))
        return len(text)

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def safe_streams():
    """sys.stdout and sys.stderr as SafeStreams for the block (the originals back after)."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = (None if s is None else SafeStream(s) for s in saved)
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved

"""The exceptions the CLI turns into one line `tmaze: error: ...`, and the "did you mean" hint."""

import difflib
import signal

from tmaze.core.printable import one_line


class TmazeError(ValueError):
    """A user-facing problem (bad file, impossible option). Its message is one line, shown as is.

    A ValueError, so that Python callers of the API can catch a bad argument the usual way.
    `exit_status` is 2 (bad input); subclasses for failures of the environment use 1."""

    exit_status = 2

    def __init__(self, message="", *args):
        # one line, whatever a file name or a value inside it holds (tmaze.core.printable)
        super().__init__(one_line(message), *args)


class TmazeTypeError(TmazeError, TypeError):
    """An argument of the wrong type (a str where a LearnConfig goes, a float cell): both a
    TmazeError (one line, exit 2) and the TypeError Python callers expect."""


class EnvironmentFailure(TmazeError):
    """The machine failed us, not the input: a full disk, an I/O error (exit status 1)."""

    exit_status = 1


class Terminated(BaseException):
    """Raised by the CLI's SIGTERM (and SIGHUP) handler, so `finally` blocks and temporary-file
    cleanups run. `signum` is the signal; the exit status is 128 + signum (143, 129)."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return 128 + self.signum

    @property
    def verb(self) -> str:
        """What the CLI says: 'terminated', or 'hung up' for SIGHUP."""
        return "hung up" if self.signum == getattr(signal, "SIGHUP", None) else "terminated"


def did_you_mean(name: str, known) -> str:
    """' (did you mean X?)' for the known name closest to `name`, or '' when none is close."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""

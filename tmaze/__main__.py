"""`python -m tmaze` and the `tmaze` console script (pyproject.toml's project.scripts).

It imports nothing of tmaze before its signal handlers are in place, so that even a signal during
the CLI's first imports ends in one line."""

import signal
import sys


def main() -> None:
    """Run the command line. A Ctrl-C, SIGTERM or SIGHUP outside a command (while the CLI's
    modules load, numpy's import say, or its parser is built, or as the process exits) ends as
    one inside does: one line, exit 130, 143 or 129, no traceback."""
    _raise_on_sigterm()
    try:
        from tmaze.cli import entry

        entry()
    except KeyboardInterrupt:
        _exit("interrupted", 130)
    except _terminated() as e:  # evaluated only once an exception gets here
        _exit(e.verb, e.exit_status)


def _terminated() -> type:
    from tmaze.core.errors import Terminated

    return Terminated


def _raise_on_sigterm() -> None:
    """SIGTERM and SIGHUP raise Terminated; a SIGHUP ignored on entry (nohup) stays ignored. A
    command's own handlers replace these while it runs (tmaze.cli's; the TUI's, Textual's)."""

    def terminated(signum, frame):
        raise _terminated()(signum)

    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None and signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, terminated)


def _exit(verb: str, status: int) -> None:
    try:
        sys.stderr.write(f"tmaze: {verb}\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):  # stderr closed or gone: the status still says
        pass
    raise SystemExit(status) from None


if __name__ == "__main__":
    main()

"""The `tmaze` command line: argument parsing and exit codes only, thin over the library.

Exit status: 0 success, 2 bad input or usage (`tmaze: error: ...` on stderr, no traceback), 1 a
failure of the environment (a full disk, an I/O error; a closed pipe exits 1 quietly), 130 on
Ctrl-C, 143 on SIGTERM. Each command lives in a module of this package; the library modules behind
a command (and so taichi) are imported lazily inside its `cmd_*` function, so `tmaze --help` starts
instantly.

Adding a command: write `add_<cmd>_parser(subparsers)` (which sets `func=cmd_<cmd>`) and
`cmd_<cmd>(args) -> int` in a module here, then append the add function to COMMANDS.
"""

import argparse
import errno
import os
import re
import signal
import sys

import tmaze
from tmaze.cli.batch_command import add_batch_parser
from tmaze.cli.bench_command import add_bench_parser
from tmaze.cli.common import PROG, check_paths
from tmaze.cli.maze_commands import add_generate_parser, add_info_parser, add_solve_parser
from tmaze.cli.report_command import add_report_parser
from tmaze.cli.safe_streams import one_line, safe_streams
from tmaze.cli.train_command import add_train_parser
from tmaze.cli.tui_command import add_tui_parser
from tmaze.core.errors import Terminated, TmazeError, did_you_mean

# One add_<cmd>_parser per command, in the order --help lists them.
COMMANDS = [
    add_info_parser,
    add_generate_parser,
    add_train_parser,
    add_solve_parser,
    add_tui_parser,
    add_bench_parser,
    add_batch_parser,
    add_report_parser,
]


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one line, as every other error of the CLI, with a "did you
    mean" on a mistyped choice (argparse 3.12+ does this for some)."""

    def error(self, message):
        m = re.match(r"argument .*: invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if m and "did you mean" not in message:
            message += did_you_mean(m.group(1), re.findall(r"'([^']*)'", m.group(2)))
        if "did you mean" not in message:
            message += f" (see `{self.prog} --help`)"
        # argparse's own prints the whole usage first: a dozen lines around the one that matters
        self.exit(2, f"{PROG}: error: {message}\n")

    def _print_message(self, message, file=None):
        # argparse swallows OSError here: `tmaze --help > /dev/full` would exit 0 having printed
        # nothing. Let main() report it like any other write error.
        if message:
            (file or sys.stderr).write(message)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=PROG,
        description="Learn to navigate grid mazes with tabular Q-learning (many agents in Taichi "
        "kernels on the CPU).",
        epilog="examples:\n"
        "  tmaze tui mazes/maze55.txt                     # watch agents learn, live\n"
        "  tmaze train mazes/maze41.txt --json            # learn headless, one JSON result\n"
        "  tmaze bench                                    # the paper's Figures 3 and 4\n"
        "  tmaze batch sweep.toml -o results.jsonl        # a resumable sweep\n"
        "  tmaze info mazes/maze21.txt\n"
        "  tmaze generate 21x35 --seed 3 -o mazes/mine.txt\n"
        "\nRun `tmaze COMMAND --help` for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {tmaze.__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for add in COMMANDS:
        add(subparsers)
    return parser


# errno values of a write that failed because of the machine (disk, device), not of the input
_ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EIO, errno.EFBIG, errno.EDQUOT, errno.EROFS}


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (argparse usage errors exit 2 through SystemExit).
    Everything it prints passes through tmaze.cli.safe_streams: control characters from files
    escaped, and any stream encoding (ASCII included) served."""
    from tmaze.cli.streams import ensure_std_streams

    ensure_std_streams()  # before any file is opened: none may take descriptor 0, 1 or 2
    with safe_streams():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        return _parse_and_run(argv)
    except TmazeError as e:
        _say(f"{PROG}: error: {one_line(e)}")
        return e.exit_status
    except KeyboardInterrupt:
        _say(f"{PROG}: interrupted")
        return 130
    except Terminated as e:
        _say(f"{PROG}: {e.verb}")
        return e.exit_status
    except BrokenPipeError:
        # `tmaze generate 1001 | head`: the reader went away; Unix tools exit quietly.
        _silence(sys.stdout)
        return 1
    except OSError as e:
        if e.errno == errno.EBADF and e.filename == "stdout":  # tmaze.cli.streams.ClosedStdout
            _say(f"{PROG}: error: stdout: cannot write: it was closed")
            return 1
        if e.errno not in _ENVIRONMENT_ERRNOS:
            raise  # a bug, or a failure no one planned for: keep the traceback
        _silence(sys.stdout)  # so the interpreter's final flush does not fail again
        where = f"{e.filename}: " if e.filename else ""
        _say(f"{PROG}: error: {where or 'output: '}cannot write: {e.strerror or e}")
        return 1


def _parse_and_run(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args, extras = parser.parse_known_args(argv)
        if extras:
            _refuse_unknown(parser, args, extras)
    except SystemExit:
        sys.stdout.flush()  # --help into a full disk fails here, inside main's handlers
        raise
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    args.argv = list(sys.argv[1:] if argv is None else argv)  # `tui --serve` runs them again
    previous = _raise_on_sigterm(args.command != "tui")  # Textual handles its own signals
    try:
        check_paths(args)  # every output refused now, not after the work
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a write error on stdout surfaces here, not at interpreter exit
        sys.stderr.flush()
        return status
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _refuse_unknown(parser: argparse.ArgumentParser, args, extras: list[str]) -> None:
    """The usage error for unrecognized arguments, naming the closest known option."""
    sub = _subparsers(parser).get(getattr(args, "command", None), parser)
    known = [s for a in sub._actions for s in a.option_strings if s.startswith("--")]
    hint = next((did_you_mean(x.split("=")[0], known) for x in extras if x.startswith("--")), "")
    sub.error(f"unrecognized arguments: {' '.join(extras)}{hint}")


def _subparsers(parser: argparse.ArgumentParser) -> dict:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def _raise_on_sigterm(wanted: bool) -> dict:
    """Make SIGTERM and SIGHUP raise Terminated (so temporary files are removed and a command
    can keep what it finished); {signal: old handler} of those replaced. A SIGHUP ignored on
    entry (nohup) stays ignored."""
    if not wanted:
        return {}

    def terminated(signum, frame):
        # A library's bare `except:` may swallow the exception: a second signal then ends us.
        signal.signal(signum, signal.SIG_DFL)
        raise Terminated(signum)

    previous = {}
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is None or signal.getsignal(sig) is signal.SIG_IGN:
            continue
        try:
            previous[sig] = signal.signal(sig, terminated)
        except ValueError:  # not the main thread (main() called from a worker): leave them
            break
    return previous


def _say(line: str) -> None:
    """One line on stderr, if stderr can still take it (it may be the full disk or closed pipe)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        _silence(sys.stderr)


def _silence(stream) -> None:
    """Point a real standard stream at /dev/null, so the interpreter's final flush cannot fail."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):  # a test's capture object: nothing to protect
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def entry() -> None:
    """The console script once its modules are in (tmaze.__main__): main(), and a process that ran
    Taichi ends through tmaze.engine.runtime.exit_now."""
    from tmaze.engine import runtime

    status = main()
    runtime.exit_now(status)
    sys.exit(status)

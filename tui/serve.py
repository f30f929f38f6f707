"""`tmaze tui ... --serve`: the same app in a web browser, through textual-serve (the optional
extra `web`; tui/web_server.py holds its server). The server runs the command again, without
--serve, for every browser that presses the page's Start button, under Textual's web driver
(tui/terminal.py lets that one through the no-terminal check)."""

import ipaddress
import shlex
import signal
import socket
import sys

from tmaze.core.errors import Terminated, TmazeError

LOOPBACK = "127.0.0.1"
SERVE_OPTIONS = {"--serve": 0, "--port": 1, "--host": 1}
"""The options that are the server's own (and how many values each takes)."""


def app_command(argv: list[str]) -> str:
    """The shell command that runs the app in the browser: `exec` (so the process textual-serve
    starts is the app, not a shell, and killing it ends the app), this Python, `-m tmaze.cli`, and
    the command line less the server's options."""
    kept, skip = [], 0
    for arg in argv:
        if skip:
            skip -= 1
            continue
        name = arg.split("=", 1)[0]
        if name in SERVE_OPTIONS:
            skip = SERVE_OPTIONS[name] if "=" not in arg else 0
            continue
        kept.append(arg)
    return "exec " + shlex.join([sys.executable, "-m", "tmaze.cli", *kept])


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_port(host: str, port: int) -> None:
    """Refuse (one line) a port that cannot be bound, before the server says it serves."""
    if not 1 <= port <= 65535:
        raise TmazeError(f"--port must be in 1..65535, not {port}")
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((host, port))
    except OSError as error:
        raise TmazeError(f"--serve: cannot listen on {host}:{port} ({error.strerror})") from None


def serve(argv: list[str], host: str, port: int) -> int:
    """Serve the app on host:port until a signal ends it, then raise what the CLI turns into
    its one line and exit status: KeyboardInterrupt for SIGINT, Terminated for SIGTERM and
    SIGHUP (the apps have ended by then)."""
    try:
        import textual_serve.server  # noqa: F401 (tui.web_server needs it)
    except ImportError:
        raise TmazeError(
            "--serve needs textual-serve: pip install 'tmaze[web]' (the optional extra web)"
        ) from None
    check_port(host, port)
    if not is_loopback(host):
        print(
            f"tmaze: warning: serving on {host}:{port}: anyone who can reach it can run the app",
            file=sys.stderr,
        )
    from tui.web_server import TmazeServer

    server = TmazeServer(app_command(argv), host=host, port=port, title="tmaze")
    server.serve()
    if server.signum == signal.SIGINT:
        raise KeyboardInterrupt
    if server.signum is not None:
        raise Terminated(server.signum)
    return 0

"""What the terminal can show, and leaving it in order on a signal.

Colours: "full" (256 colours or true colour: the heat map in half blocks and braille), "16" (a
16-colour terminal: the glyph drawing on the nearest standard colours) or "mono" (NO_COLOR, or a
terminal without colours: glyphs only). The glyph drawing tells walls, path, agents, start and goal
apart by their characters, so it reads with any palette or none.
"""

import os
import signal
import threading
from collections.abc import Callable, Mapping

COLOURS = ("full", "16", "mono")
MONO_TERMS = ("dumb", "vt100", "vt102", "vt220", "ansi-m", "linux-m")

SIGNAL_EXITS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
"""The exit status of `tmaze tui` ended by each signal (128 + its number, the shell's rule)."""


def app_colours(app, asked: str | None) -> str:
    """The colours an app draws with: `asked` if given, else "mono" where the app saw NO_COLOR
    (Textual takes it out of the environment it keeps: the app's own reading first), else the
    terminal's colour_level."""
    return asked or ("mono" if app.no_color else colour_level())


def colour_level(environ: Mapping[str, str] | None = None) -> str:
    """The colours to draw with, from NO_COLOR, COLORTERM and TERM (as rich, which Textual draws
    through, reads them: TERM=xterm without COLORTERM gets 16 colours)."""
    env = os.environ if environ is None else environ
    if "NO_COLOR" in env:  # the convention: present means no colour
        return "mono"
    if under_web_driver(env):  # a browser's terminal (textual-serve): true colour
        return "full"
    term = env.get("TERM", "").strip().lower()
    if term in MONO_TERMS or term.endswith(("-mono", "-m")):
        return "mono"
    if env.get("COLORTERM", "").strip().lower() in ("truecolor", "24bit"):
        return "full"
    forced = env.get("TEXTUAL_COLOR_SYSTEM", "").strip().lower()
    if forced in ("truecolor", "256"):
        return "full"
    if forced == "standard":
        return "16"
    if term.endswith(("256color", "truecolor", "direct")) or term.startswith("kitty"):
        return "full"
    return "16"


WEB_DRIVER = "textual.drivers.web_driver:WebDriver"


def under_web_driver(environ: Mapping[str, str] | None = None) -> bool:
    """Run by textual-serve for a browser: Textual's web driver, with no TTY."""
    env = os.environ if environ is None else environ
    return env.get("TEXTUAL_DRIVER") == WEB_DRIVER


def exit_on_signals(loop, on_signal: Callable[[int], None]) -> list[int]:
    """Call on_signal(exit status) on the event loop for SIGINT, SIGTERM and SIGHUP, so the app
    leaves through its own teardown (alternate screen, raw mode, mouse reporting, cursor) instead
    of dying with the terminal in its state. Returns the signals handled."""
    handled = []
    for signum, status in SIGNAL_EXITS.items():
        try:
            loop.add_signal_handler(signum, on_signal, status)
        except (NotImplementedError, RuntimeError, ValueError):  # not the main thread, or no unix
            continue
        handled.append(signum)
    return handled


EXIT_GRACE_S = 3.0
"""How long a signal's exit may take before the process ends without the rest of its teardown."""


def exit_for_signal(app, status: int) -> None:
    """Leave the app with `status` through its teardown, and end the process anyway if that
    does not finish soon: after a hangup the terminal is gone, and writing the escape codes that
    restore it can block for ever (seen with `tmux kill-server`)."""
    app.exit(return_code=status)
    timer = threading.Timer(EXIT_GRACE_S, os._exit, args=(status,))
    timer.daemon = True  # a teardown that finishes in time exits before it fires
    timer.start()


def remove_signal_handlers(loop, signums: list[int]) -> None:
    for signum in signums:
        try:
            loop.remove_signal_handler(signum)
        except (NotImplementedError, RuntimeError, ValueError):
            pass

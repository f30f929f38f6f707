"""`tmaze tui --serve`: the command the server runs per browser, the address policy, the
no-terminal check that lets only Textual's web driver through, and the page in headless Chromium
(Debian's chromium, driven by Playwright through executable_path)."""

import os
import shlex
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import DATA, ROOT

from tmaze.cli import main
from tui import serve as serve_module
from tui.serve import app_command, is_loopback
from tui.terminal import WEB_DRIVER

TMAZE = str(Path(sys.executable).with_name("tmaze"))


def test_the_browser_runs_the_command_line_less_the_servers_options():
    argv = ["tui", "maze.txt", "--serve", "--port", "9000", "--host=0.0.0.0", "--agents", "4"]
    command = shlex.split(app_command(argv))
    assert command == [sys.executable, "-m", "tmaze.cli", "tui", "maze.txt", "--agents", "4"]
    assert shlex.split(app_command(["tui", "--port=1", "--serve"]))[3:] == ["tui"]


@pytest.mark.parametrize(
    "host, loopback",
    [("127.0.0.1", True), ("localhost", True), ("::1", True), ("0.0.0.0", False)]
    + [("192.168.1.5", False), ("lab.example", False)],
)
def test_loopback_addresses(host, loopback):
    assert is_loopback(host) is loopback


@pytest.fixture
def fake_server(monkeypatch):
    textual_serve = pytest.importorskip("textual_serve.server", reason="the extra web")
    seen = {}

    class Server:
        def __init__(self, command, host, port, title):
            seen.update(command=command, host=host, port=port)

        def serve(self):
            seen["served"] = True

    monkeypatch.setattr(textual_serve, "Server", Server)
    return seen


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_binds_loopback_by_default_and_warns_for_another_host(fake_server, capsys):
    port = free_port()
    maze = str(DATA / "maze7x7.txt")
    assert main(["tui", maze, "--serve", "--port", str(port)]) == 0
    assert fake_server["host"] == "127.0.0.1" and fake_server["port"] == port
    assert fake_server["served"] and "--serve" not in fake_server["command"]
    assert capsys.readouterr().err == ""
    assert main(["tui", maze, "--serve", "--port", str(port), "--host", "0.0.0.0"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "warning: serving on 0.0.0.0" in err


def test_a_port_in_use_is_refused_in_one_line(fake_server, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["tui", "--serve", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tmaze: error: --serve: cannot listen on 127.0.0.1:{port}")
    assert err.count("\n") == 1 and "served" not in fake_server


def test_without_textual_serve_the_extra_is_named(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "textual_serve.server", None)  # import fails
    assert main(["tui", "--serve"]) == 2
    assert "pip install 'tmaze[web]'" in capsys.readouterr().err
    assert serve_module.LOOPBACK == "127.0.0.1"


@pytest.mark.parametrize("driver, allowed", [(WEB_DRIVER, True), ("my.driver:Driver", False)])
def test_only_the_web_driver_passes_the_no_terminal_check(monkeypatch, driver, allowed):
    import tui.app

    ran = []
    monkeypatch.setattr(tui.app.TmazeApp, "run", lambda app, *a, **k: ran.append(app))
    monkeypatch.setenv("TEXTUAL_DRIVER", driver)
    status = main(["tui", str(DATA / "maze7x7.txt")])  # stdout is pytest's capture: no TTY
    assert (status, bool(ran)) == ((0, True) if allowed else (2, False))


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def wait_for_port(port: int, process: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        assert process.poll() is None, process.stdout.read()
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return
        except OSError:
            assert time.monotonic() < deadline, "the server did not listen"
            time.sleep(0.2)


def solid_colours(png: bytes, box: tuple[int, int, int, int]) -> int:
    """Colours covering at least 0.2 % of the box (not the anti-aliasing of text)."""
    import io

    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB").crop(box)
    colours = image.getcolors(maxcolors=1 << 20) or []
    least = 0.002 * image.width * image.height
    return sum(1 for count, _ in colours if count >= least)


@pytest.mark.skipif(
    chromium_path() is None,
    reason="no Chromium (Debian package chromium; .ci/run installs it where it can)",
)
def test_the_served_app_in_headless_chromium_shows_the_maze_in_colour():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (pip, extra test)")
    pytest.importorskip("textual_serve", reason="textual-serve (the extra web)")
    pytest.importorskip("PIL", reason="Pillow (with matplotlib, the extra plot)")
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "TEXTUAL_DRIVER")}
    server = subprocess.Popen(
        [TMAZE, "tui", "mazes/maze21.txt", "--serve", "--port", str(port), "--agents", "2"],
        cwd=ROOT,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        wait_for_port(port, server)
        with sync_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=chromium_path(), args=["--no-sandbox"]
            )
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                # ?delay: the page waits for its Start button instead of connecting at once
                page.goto(f"http://127.0.0.1:{port}/?delay=1", timeout=60_000)
                page.click("#start", timeout=60_000)  # the page's Start launches the app
                deadline = time.monotonic() + 90
                maze_area = (0, 0, 1280 // 2, 700)  # the maze box: the left of the screen
                while True:
                    png = page.screenshot()
                    colours = solid_colours(png, maze_area)
                    if colours > 2:
                        break
                    assert time.monotonic() < deadline, f"the maze never showed ({colours})"
                    page.wait_for_timeout(500)
            finally:
                browser.close()
    finally:
        server.terminate()
        server.wait(20)
    assert colours > 2

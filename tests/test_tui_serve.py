"""`tmaze tui --serve`: the command the server runs per browser, the address policy, the
no-terminal check that lets only Textual's web driver through, and the page in headless Chromium
(Debian's chromium, driven by Playwright through executable_path)."""

import asyncio
import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import DATA, ROOT, headless, kill_group

from tmaze.cli import main
from tui import serve as serve_module
from tui.serve import LOOPBACK, app_command, is_loopback
from tui.terminal import WEB_DRIVER

TMAZE = str(Path(sys.executable).with_name("tmaze"))


def test_the_browser_runs_the_command_line_less_the_servers_options():
    argv = ["tui", "maze.txt", "--serve", "--port", "9000", "--host=0.0.0.0", "--agents", "4"]
    command = shlex.split(app_command(argv))
    assert command == [
        "exec",
        sys.executable,
        "-m",
        "tmaze.cli",
        "tui",
        "maze.txt",
        "--agents",
        "4",
    ]
    assert shlex.split(app_command(["tui", "--port=1", "--serve"]))[4:] == ["tui"]


@pytest.mark.parametrize(
    "host, loopback",
    [("127.0.0.1", True), ("localhost", True), ("::1", True), ("0.0.0.0", False)]
    + [("192.168.1.5", False), ("lab.example", False)],
)
def test_loopback_addresses(host, loopback):
    assert is_loopback(host) is loopback


@pytest.fixture
def fake_server(monkeypatch):
    pytest.importorskip("textual_serve.server", reason="the extra web")
    import tui.web_server

    seen = {}

    class Server:
        signum = None

        def __init__(self, command, host, port, title):
            seen.update(command=command, host=host, port=port)

        def serve(self):
            seen["served"] = True

    monkeypatch.setattr(tui.web_server, "TmazeServer", Server)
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


@pytest.mark.slow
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


# A stand-in for the app under textual-serve: it says it is ready, sends its pid and starting size,
# then echoes every meta packet the server sends it (resize, quit, ...) back as data, which the
# server forwards to the browser. "stubborn" ignores quit and SIGTERM, as an app stuck in its loop.
FAKE_APP = r"""
import json, os, signal, sys
def send(payload):
    sys.stdout.buffer.write(b"D" + len(payload).to_bytes(4, "big") + payload)
    sys.stdout.buffer.flush()
stubborn = sys.argv[1:] == ["stubborn"]
if stubborn:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
sys.stdout.buffer.write(b"__GANGLION__\n")
size = [int(os.environ[k]) for k in ("COLUMNS", "ROWS")]
send(json.dumps({"pid": os.getpid(), "size": size}).encode())
while header := sys.stdin.buffer.read(5):
    payload = sys.stdin.buffer.read(int.from_bytes(header[1:], "big"))
    if header[:1] == b"M":
        send(payload)
        if json.loads(payload)["type"] == "quit" and not stubborn:
            break
"""


def fake_app_command(*args: str) -> str:
    return shlex.join(["exec", sys.executable, "-c", FAKE_APP, *args])


async def in_process_server(command: str):
    """(runner, base URL) of tui.web_server's server for `command` on a free loopback port."""
    from aiohttp import web

    from tui.web_server import TmazeServer

    runner = web.AppRunner(await TmazeServer(command, host=LOOPBACK)._make_app())
    await runner.setup()
    site = web.TCPSite(runner, LOOPBACK, 0)
    await site.start()
    port = site._server.sockets[0].getsockname()[1]
    return runner, f"http://{LOOPBACK}:{port}"


async def next_data(ws) -> dict:
    """The next thing the fake app sent, as a dict (the server forwards app data as bytes)."""
    import aiohttp

    while True:
        message = await ws.receive(timeout=30)
        assert message.type == aiohttp.WSMsgType.BINARY, message
        return json.loads(message.data)


def run_async(coroutine):
    return asyncio.run(asyncio.wait_for(coroutine, 60))


def process_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_browser_cannot_ask_for_a_screen_larger_than_the_maximum():
    pytest.importorskip("textual_serve", reason="textual-serve (the extra web)")
    from tui.web_server import MAX_COLUMNS, MAX_ROWS

    async def scenario():
        import aiohttp

        runner, url = await in_process_server(fake_app_command())
        try:
            async with aiohttp.ClientSession() as session:
                ws = await session.ws_connect(f"{url}/ws?width=100000&height=7")
                sizes = [tuple((await next_data(ws))["size"])]
                for width, height in [(10**9, 10**9), (0, -5), (120, 40)]:
                    await ws.send_json(["resize", {"width": width, "height": height}])
                    resize = await next_data(ws)
                    sizes.append((resize["width"], resize["height"]))
                await ws.close()
        finally:
            await runner.cleanup()
        return sizes

    assert run_async(scenario()) == [(MAX_COLUMNS, 7), (MAX_COLUMNS, MAX_ROWS), (1, 1), (120, 40)]


def test_a_request_to_ws_that_is_no_websocket_gets_400_and_bad_messages_are_ignored(caplog):
    pytest.importorskip("textual_serve", reason="textual-serve (the extra web)")

    async def scenario():
        import aiohttp

        runner, url = await in_process_server(fake_app_command())
        try:
            async with aiohttp.ClientSession() as session:
                async with session.get(f"{url}/ws") as response:
                    plain = response.status
                ws = await session.ws_connect(f"{url}/ws")
                await next_data(ws)
                bad = ["not json", "[]", "{}", '["resize"]', '["stdin", 5]', "[1, 2]"]
                bad += ['["resize", {"width": "x", "height": "y"}]', '["resize", {"width": 9}]']
                for text in bad:
                    await ws.send_str(text)
                await ws.send_json(["resize", {"width": 81, "height": 25}])
                first = await next_data(ws)  # the app got none of the bad ones
                await ws.send_json(["ping", "still here"])
                pong = await ws.receive_json(timeout=30)
                await ws.close()
        finally:
            await runner.cleanup()
        return plain, first, pong

    with caplog.at_level("INFO", logger="textual-serve"):
        plain, first, pong = run_async(scenario())
    assert plain == 400
    assert first == {"type": "resize", "width": 81, "height": 25}
    assert pong == ["pong", "still here"]
    records = [r for r in caplog.records if r.name == "textual-serve"]
    assert [r.levelname for r in records] == ["WARNING"]  # one line for the socket's bad ones
    assert "not json" in records[0].getMessage() and records[0].exc_info is None


def test_an_app_that_does_not_quit_is_killed_when_its_socket_closes(monkeypatch):
    pytest.importorskip("textual_serve", reason="textual-serve (the extra web)")
    import tui.web_server

    monkeypatch.setattr(tui.web_server, "APP_EXIT_GRACE_S", 0.5)

    async def scenario():
        import aiohttp

        runner, url = await in_process_server(fake_app_command("stubborn"))
        try:
            async with aiohttp.ClientSession() as session:
                ws = await session.ws_connect(f"{url}/ws")
                pid = (await next_data(ws))["pid"]
                await ws.close()
            deadline = time.monotonic() + 10
            while process_alive(pid) and time.monotonic() < deadline:
                await asyncio.sleep(0.1)
            return pid, process_alive(pid)
        finally:
            await runner.cleanup()

    pid, alive = run_async(scenario())
    assert not alive, f"app process {pid} outlived its socket"


def start_real_server(maze: str = "mazes/maze7.txt"):
    """(Popen, port) of `tmaze tui MAZE --serve` in its own session, listening."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "TEXTUAL_DRIVER")}
    server = headless(["tui", maze, "--serve", "--port", port], cwd=ROOT, env=env, text=True)
    wait_for_port(port, server)
    return server, port


def descendants(pid: int) -> list[int]:
    """The processes under `pid` (its apps and what they started)."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as children:
            pids = [int(child) for child in children.read().split()]
    except FileNotFoundError:
        return []
    return pids + [grandchild for child in pids for grandchild in descendants(child)]


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


async def open_app(port: int):
    """(session, websocket) of a browser whose app has drawn its first screen."""
    import aiohttp

    session = aiohttp.ClientSession()
    ws = await session.ws_connect(f"http://{LOOPBACK}:{port}/ws?width=100&height=30")
    while (await ws.receive(timeout=60)).type != aiohttp.WSMsgType.BINARY:
        pass
    return session, ws


@pytest.mark.slow
def test_a_huge_resize_leaves_the_real_app_bounded_and_it_ends_with_its_socket():
    pytest.importorskip("textual_serve", reason="textual-serve (the extra web)")
    server, port = start_real_server()

    async def scenario():
        session, ws = await open_app(port)
        apps = descendants(server.pid)
        await ws.send_json(["resize", {"width": 100000, "height": 100000}])
        sizes = []
        for _ in range(2):  # unclamped, the app grew by ~90 MB/s from here, without end
            await asyncio.sleep(2.5)
            sizes.append(max(rss_mb(pid) for pid in apps))
        await ws.close()
        await session.close()
        deadline = time.monotonic() + 10
        while any(map(process_alive, apps)) and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        return sizes, any(map(process_alive, apps))

    try:
        (early, late), alive = run_async(scenario())
    finally:
        kill_group(server)
    assert late - early < 50 and late < 400, f"the app grew from {early:.0f} to {late:.0f} MB"
    assert not alive, "the app outlived its socket"


@pytest.mark.slow
@pytest.mark.parametrize(
    "signum, status, said, with_app",
    [(signal.SIGTERM, 143, "terminated", True), (signal.SIGINT, 130, "interrupted", False)]
    + [(signal.SIGHUP, 129, "hung up", True)],
)
def test_a_signal_ends_the_server_and_its_apps_promptly_with_its_status(
    signum, status, said, with_app
):
    pytest.importorskip("textual_serve", reason="textual-serve (the extra web)")
    server, port = start_real_server()

    async def scenario():
        session, ws = (await open_app(port)) if with_app else (None, None)
        apps = descendants(server.pid)
        started = time.monotonic()
        server.send_signal(signum)
        while server.poll() is None and time.monotonic() < started + 20:
            await asyncio.sleep(0.05)
        took = time.monotonic() - started
        if session is not None:
            await session.close()
        return apps, took

    try:
        apps, took = run_async(scenario())
        out, err = server.communicate(timeout=10)
    finally:
        kill_group(server)
    assert (server.returncode, err) == (status, f"tmaze: {said}\n")
    assert took < 5, f"the server took {took:.1f} s to stop"
    assert bool(apps) == with_app and not any(process_alive(pid) for pid in apps)
    assert "Traceback" not in out and "Exception ignored" not in out

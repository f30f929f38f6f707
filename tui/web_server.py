"""textual-serve's Server with the limits a browser's messages need (imported only once the
optional extra web is known to be there): sizes clamped, malformed messages ignored, a request to
/ws that is not a websocket answered 400, and every app process ended when its socket closes or
the server stops, which it does on SIGINT, SIGTERM and SIGHUP, remembering which."""

import asyncio
import json
import logging
import signal

from aiohttp import WSCloseCode, WSMsgType, web
from textual_serve.app_service import AppService
from textual_serve.server import Server, to_int

log = logging.getLogger("textual-serve")

MAX_COLUMNS, MAX_ROWS = 1000, 500
"""The largest terminal a browser may ask for, in cells: an 8K screen (7680 x 4320 px) at 7.7 x
8.6 px a cell, a font smaller than anyone reads. Textual's web driver lays out a screen of any size
it is sent: one message asking for 100000 x 100000 cells makes the app grow by ~90 MB/s, at full
CPU, deaf to the quit and to SIGTERM."""

APP_EXIT_GRACE_S = 3.0
"""How long an app has to quit when asked before its process is killed."""

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def clamp_size(width: int, height: int) -> tuple[int, int]:
    return max(1, min(width, MAX_COLUMNS)), max(1, min(height, MAX_ROWS))


def read_message(text: str) -> tuple[str, object] | None:
    """(type, data) of a browser's message, a resize's data as (width, height); None for one
    that is not the page's protocol (["stdin", str], ["resize", {"width": int, "height": int}],
    ["ping", data], ["blur"], ["focus"])."""
    try:
        envelope = json.loads(text)
    except ValueError:
        return None
    if not (isinstance(envelope, list) and envelope and isinstance(envelope[0], str)):
        return None
    type_, data = envelope[0], (envelope[1] if len(envelope) > 1 else None)
    if (type_ == "stdin" and isinstance(data, str)) or type_ in ("ping", "blur", "focus"):
        return type_, data
    if type_ == "resize" and isinstance(data, dict):
        size = data.get("width"), data.get("height")
        if all(isinstance(n, int) and not isinstance(n, bool) for n in size):
            return type_, size
    return None


class BoundedAppService(AppService):
    """One browser's app process: its sizes clamped, killed if it does not quit within
    APP_EXIT_GRACE_S of being stopped."""

    async def start(self, width: int, height: int) -> None:
        await super().start(*clamp_size(width, height))

    async def set_terminal_size(self, width: int, height: int) -> None:
        await super().set_terminal_size(*clamp_size(width, height))

    async def stop(self) -> None:
        stopping = asyncio.ensure_future(super().stop())  # sends quit, waits for the output's end
        done, _ = await asyncio.wait([stopping], timeout=APP_EXIT_GRACE_S)
        process = self._process
        if process is not None:
            if not done:  # an app stuck in its own loop never reads the quit
                process.kill()
            # textual-serve leaves this pipe open: its transport, collected once the loop has
            # closed, would print "Event loop is closed"
            process.stdin.close()
            await process.wait()
        await stopping


class TmazeServer(Server):
    """The server; `signum` is the signal that stopped it, if one did."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.signum: int | None = None
        self._websockets: set[web.WebSocketResponse] = set()

    def serve(self, debug: bool = False) -> None:
        """Serve until a signal (Server.serve, with the signal kept and SIGHUP handled too)."""
        self.debug = debug
        self.initialize_logging()
        loop = asyncio.new_event_loop()
        for signum in STOP_SIGNALS:
            if signum == signal.SIGHUP and signal.getsignal(signum) is signal.SIG_IGN:
                continue  # nohup: stays ignored
            loop.add_signal_handler(signum, self.stop_for, signum)
        web.run_app(
            self._make_app(),
            host=self.host,
            port=self.port,
            handle_signals=False,
            loop=loop,
            print=lambda *args: None,
        )

    def stop_for(self, signum: int) -> None:
        if self.signum is None:  # a second signal would break off the shutdown of the apps
            self.signum = signum
            raise web.GracefulExit()

    async def on_shutdown(self, app: web.Application) -> None:
        # aiohttp waits for open websockets' handlers; closing them ends their apps now
        sockets = list(self._websockets)
        await asyncio.gather(
            *(ws.close(code=WSCloseCode.GOING_AWAY, message=b"server stopped") for ws in sockets),
            return_exceptions=True,
        )

    async def _process_messages(
        self, websocket: web.WebSocketResponse, app_service: AppService
    ) -> None:
        warned = False
        async for message in websocket:
            if message.type != WSMsgType.TEXT:
                continue
            read = read_message(message.data)
            if read is None:
                if not warned:  # once a socket: a client sending nothing else cannot flood the log
                    log.warning("ignoring a malformed message from a browser: %.60r", message.data)
                    warned = True
                continue
            type_, data = read
            if type_ == "stdin":
                await app_service.send_bytes(data.encode("utf-8"))
            elif type_ == "resize":
                await app_service.set_terminal_size(*data)
            elif type_ == "ping":
                await websocket.send_json(["pong", data])
            elif type_ == "blur":
                await app_service.blur()
            elif type_ == "focus":
                await app_service.focus()

    async def handle_websocket(self, request: web.Request) -> web.StreamResponse:
        """Server.handle_websocket, with BoundedAppService, and a 400 for a request that is
        not a websocket's."""
        websocket = web.WebSocketResponse(heartbeat=15)
        if not websocket.can_prepare(request).ok:
            return web.Response(status=400, text="/ws takes a websocket (the page at / opens it)\n")
        width = to_int(request.query.get("width", "80"), 80)
        height = to_int(request.query.get("height", "24"), 24)
        app_service = None
        self._websockets.add(websocket)
        try:
            await websocket.prepare(request)
            app_service = BoundedAppService(
                self.command,
                write_bytes=websocket.send_bytes,
                write_str=websocket.send_str,
                close=websocket.close,
                download_manager=self.download_manager,
                debug=self.debug,
            )
            await app_service.start(width, height)
            await self._process_messages(websocket, app_service)
        except asyncio.CancelledError:
            await websocket.close()
        except Exception as error:  # one line: rich's traceback would show the request's headers
            log.error("websocket: %s: %s", type(error).__name__, error)
        finally:
            self._websockets.discard(websocket)
            if app_service is not None:
                await app_service.stop()
        return websocket

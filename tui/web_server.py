"""textual-serve's Server with the limits a browser's messages need (imported only once the
optional extra web is known to be there): sizes clamped, and every app process ended when its
socket closes."""

import asyncio
import logging

from aiohttp import web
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


def clamp_size(width: int, height: int) -> tuple[int, int]:
    return max(1, min(width, MAX_COLUMNS)), max(1, min(height, MAX_ROWS))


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
    async def handle_websocket(self, request: web.Request) -> web.WebSocketResponse:
        """Server.handle_websocket, with BoundedAppService."""
        websocket = web.WebSocketResponse(heartbeat=15)
        width = to_int(request.query.get("width", "80"), 80)
        height = to_int(request.query.get("height", "24"), 24)
        app_service = None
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
        except Exception as error:
            log.exception(error)
        finally:
            if app_service is not None:
                await app_service.stop()
        return websocket

"""The page's server (aiohttp): the static page, a WebSocket of frames, and /state.json.

Each page gets its own sender task that sends the newest frame at most
``frame_hz`` times a second; a slow page skips frames instead of piling them up,
so it can slow neither the viewer nor, through it, the run.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from pathlib import Path
from typing import Protocol

from aiohttp import WSMsgType, web

from .config import ViewerConfig
from .model import ViewModel

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"
HOST = "127.0.0.1"  # never another interface: the page can pause the run


class Source(Protocol):
    def command(self, command: str, value: float | None = None) -> None: ...


def make_app(model: ViewModel, lock: threading.Lock, source: Source,
             config: ViewerConfig = ViewerConfig()) -> web.Application:
    app = web.Application()
    app["sockets"] = set()
    period = 1.0 / config.frame_hz

    async def index(_request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def state(_request: web.Request) -> web.Response:
        source.command("page")  # someone watches (a replay waits for that)
        with lock:
            frame = model.frame()
        return web.json_response(frame)

    async def websocket(request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        app["sockets"].add(ws)
        source.command("page")
        sent = {"info": -1, "field": -1}

        async def sender() -> None:
            last = None
            while not ws.closed:
                with lock:
                    frame = model.frame(sent["info"], sent["field"])
                sent["info"], sent["field"] = frame["info_version"], frame["field_version"]
                text = json.dumps(frame, separators=(",", ":"))
                if text != last:
                    await ws.send_str(text)
                    last = text
                await asyncio.sleep(period)

        task = asyncio.create_task(sender())
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    cmd = json.loads(msg.data)
                    value = cmd.get("value")
                    source.command(str(cmd.get("command")),
                                   float(value) if value is not None else None)
                except (ValueError, TypeError, AttributeError) as exc:
                    log.warning("bad command from the page: %s", exc)
        finally:
            app["sockets"].discard(ws)
            task.cancel()
            try:
                await task
            except (asyncio.CancelledError, ConnectionResetError):
                pass
        return ws

    app.router.add_get("/", index)
    app.router.add_get("/state.json", state)
    app.router.add_get("/ws", websocket)
    app.router.add_static("/static/", STATIC)
    return app


async def serve(app: web.Application, port: int) -> tuple[web.AppRunner, str]:
    """Start ``app`` on 127.0.0.1:``port`` (0: a free one); returns the runner and its URL."""
    runner = web.AppRunner(app, access_log=None, shutdown_timeout=2.0)
    await runner.setup()
    site = web.TCPSite(runner, HOST, port)
    await site.start()
    host, bound = runner.addresses[0][:2]
    return runner, f"http://{host}:{bound}/"


async def close(runner: web.AppRunner) -> None:
    """Stop serving; open pages are told (close code 1001, going away) rather than waited for."""
    for ws in list(runner.app["sockets"]):
        await ws.close(code=1001, message=b"viewer stopped")
    await runner.cleanup()

"""`mlr teach`'s web server: the page, and one WebSocket per open page that carries the
station's state and camera frames out and the person's commands in.

Starlette on uvicorn: an ASGI app small enough to read in one sitting, with WebSockets
built in, served by a production server that binds a socket we hand it (loopback by
default, port 0 for a free one) and stops when told. One page drives; any other page
watches (and may press stop). The server stops by itself once no page has been open
for ``idle_exit_s`` seconds.
"""

from __future__ import annotations

import asyncio
import json
import socket
import sys
import time
from importlib import resources
from typing import Dict, Optional

from mlr.teach import protocol
from mlr.teach.station import Station, StationError

LOOPBACK = ("127.0.0.1", "::1", "localhost")


class Client:
    """One open page: what to send it next (replies in order; of the state only the
    newest, so a slow page skips frames rather than falling behind)."""

    def __init__(self, ident: int, websocket) -> None:
        self.ident = ident
        self.websocket = websocket
        self.replies: list = []
        self.state: Optional[dict] = None
        self.frames: Dict[tuple, bytes] = {}
        self.wake = asyncio.Event()
        self.sent_states = 0
        self.skipped_states = 0

    def reply(self, message) -> None:
        self.replies.append(message)
        self.wake.set()

    def offer(self, state: dict, frames) -> None:
        if self.state is not None:
            self.skipped_states += 1
        self.state = state
        for tag, data in frames:
            key = (tag, data[0]) if tag == protocol.FRAME_EIGEN else (tag,)
            self.frames[key] = bytes([tag]) + data
        self.wake.set()


class Hub:
    """The open pages, which of them drives, and the station they share."""

    def __init__(self, station: Station) -> None:
        self.station = station
        self.clients: Dict[int, Client] = {}
        self.driver: Optional[int] = None
        self.next_ident = 1
        self.last_seen = time.monotonic()
        self.learned_frames: list = []
        self.loop: Optional[asyncio.AbstractEventLoop] = None

    def publish(self, state: dict, frames) -> None:
        """From the station's thread."""
        loop = self.loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(self._broadcast, state, frames)
            except RuntimeError:  # the loop closed in between
                pass

    def _broadcast(self, state: dict, frames) -> None:
        learned = [(t, d) for t, d in frames if t in (protocol.FRAME_MEAN, protocol.FRAME_EIGEN)]
        if learned:
            self.learned_frames = learned
        for client in self.clients.values():
            client.offer(dict(state, driver=client.ident == self.driver, driven=self.driver is not None,
                              watchers=len(self.clients) - 1), frames)


async def _sender(client: Client) -> None:
    ws = client.websocket
    while True:
        await client.wake.wait()
        client.wake.clear()
        while client.replies:
            message = client.replies.pop(0)
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_text(json.dumps(message))
        if client.state is not None:
            state, frames = client.state, client.frames
            client.state, client.frames = None, {}
            await ws.send_text(json.dumps(state))
            for data in frames.values():
                await ws.send_bytes(data)
            client.sent_states += 1


def _host_allowed(connection, hosts) -> bool:
    # DNS rebinding: a foreign name pointed at 127.0.0.1 arrives with its own Host header
    host = connection.headers.get("host", "")
    if hosts is None:
        return True  # --allow-remote: any name this machine answers to
    name = host.rsplit(":", 1)[0] if not host.startswith("[") else host[1:host.find("]")]
    return name in hosts


def _origin_allowed(websocket) -> bool:
    # a page from another site open in the same browser must not drive the robot
    origin = websocket.headers.get("origin")
    if origin is None:
        return True  # not a browser page (a script, a test client)
    host = websocket.headers.get("host", "")
    return origin in (f"http://{host}", f"https://{host}")


async def _handle(hub: Hub, client: Client, message: dict) -> None:
    station, kind = hub.station, message["type"]
    driving = hub.driver == client.ident
    if kind == "ping":
        client.reply({"type": "pong", "t": message["t"]})
        return
    if kind == "claim":
        if hub.driver is None or driving:
            hub.driver = client.ident
            client.reply({"type": "role", "driver": True})
        else:
            client.reply({"type": "role", "driver": False,
                          "error": "another page drives this station: this one watches"})
        return
    if kind == "stop":  # from any page: a stop button always works
        station.halt()
        return
    if kind == "recordings":
        client.reply({"type": "recordings", "recordings": await asyncio.to_thread(station.recordings)})
        return
    if kind == "browse":
        sample, frames = await asyncio.to_thread(station.browse, message["recording"], message["index"])
        client.reply(dict(sample, type="sample"))
        for tag, data in frames:
            client.reply(bytes([tag]) + data)
        return
    if not driving:
        raise StationError(f"{kind}: another page drives this station; this one watches")
    if kind == "command":
        station.command(message["linear"], message["angular"], message["fork"], message["takeover"],
                        message["seq"])
    elif kind == "reset":
        task = message["task"] or station.task
        size = (message["height"], message["width"]) if message["height"] else station.size
        await asyncio.to_thread(station.call, station._configure, task, size, message["seed"])
    elif kind == "record":
        if message["on"]:
            await asyncio.to_thread(station.call, station._start_recording, message["rate_hz"])
        else:
            await asyncio.to_thread(station.call, station._end_recording)
    elif kind == "mode":
        await asyncio.to_thread(station.call, station._set_mode, message["mode"])
    elif kind == "learn":
        await asyncio.to_thread(station.learn, message["inputs"])


def make_app(hub: Hub, hosts=LOOPBACK):
    """The ASGI app: the page, its script and style, and /ws. hosts: the names the
    Host header may carry (loopback names, and the address it listens on)."""
    from starlette.applications import Starlette
    from starlette.responses import Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    static = resources.files("mlr.teach") / "static"
    types = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
             ".css": "text/css; charset=utf-8"}
    files = {name: (static / name).read_bytes() for name in ("index.html", "app.js", "style.css")}
    headers = {"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff",
               "Content-Security-Policy": "default-src 'self'; img-src 'self' blob: data:; "
                                          "connect-src 'self' ws: wss:"}

    def page(name: str):
        async def endpoint(request):
            if not _host_allowed(request, hosts):
                return Response("unknown host", status_code=421, media_type="text/plain")
            return Response(files[name], media_type=types[name[name.rindex("."):]], headers=headers)
        return endpoint

    async def ws_endpoint(websocket):
        if not _host_allowed(websocket, hosts) or not _origin_allowed(websocket):
            await websocket.close(code=1008)
            return
        await websocket.accept()
        client = Client(hub.next_ident, websocket)
        hub.next_ident += 1
        hub.clients[client.ident] = client
        hub.last_seen = time.monotonic()
        for tag, data in hub.learned_frames:
            client.reply(bytes([tag]) + data)
        sender = asyncio.create_task(_sender(client))
        try:
            while True:
                event = await websocket.receive()
                if event["type"] == "websocket.disconnect":
                    break
                text = event.get("text")
                try:
                    message = protocol.parse(text if text is not None else event.get("bytes"))
                    await _handle(hub, client, message)
                except (protocol.ProtocolError, StationError, ValueError, OSError) as e:
                    client.reply({"type": "error", "error": str(e)})
                except Exception as e:  # noqa: BLE001  (a defect here must not cut the driver's recording)
                    client.reply({"type": "error", "error": f"internal error: {type(e).__name__}: {e}"})
                if sender.done():
                    break
        except WebSocketDisconnect:
            pass
        finally:
            sender.cancel()
            hub.clients.pop(client.ident, None)
            hub.last_seen = time.monotonic()
            if hub.driver == client.ident:
                hub.driver = None
                await asyncio.to_thread(hub.station.driver_left)

    return Starlette(routes=[Route("/", page("index.html")), Route("/app.js", page("app.js")),
                             Route("/style.css", page("style.css")), WebSocketRoute("/ws", ws_endpoint)])


def bind(host: str, port: int) -> socket.socket:
    """A listening socket (port 0: a free one)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(16)
    sock.setblocking(False)
    return sock


def serve(station: Station, *, host: str = "127.0.0.1", port: int = 8765, idle_exit_s: Optional[float] = None,
          on_ready=None) -> None:
    """Starts the station and serves its page until interrupted, or until no page has
    been open for idle_exit_s seconds; then closes the station (every acknowledged
    sample stays recorded). on_ready(url) is called once the socket listens."""
    import uvicorn

    hub = Hub(station)
    station.publish = hub.publish
    sock = bind(host, port)
    station.start()
    actual = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{actual}/"
    hosts = LOOPBACK if host.strip("[]") in LOOPBACK else None
    config = uvicorn.Config(make_app(hub, hosts), log_level="warning", lifespan="off",
                            ws_max_size=4 * protocol.MAX_MESSAGE_BYTES, ws_ping_interval=5, ws_ping_timeout=10)
    server = uvicorn.Server(config)

    async def main() -> None:
        hub.loop = asyncio.get_running_loop()

        async def watch() -> None:
            while not server.should_exit:
                await asyncio.sleep(0.25)
                if idle_exit_s is not None and not hub.clients and time.monotonic() - hub.last_seen > idle_exit_s:
                    print(f"mlr teach: no page open for {idle_exit_s:g} s: stopping", file=sys.stderr)
                    server.should_exit = True

        watcher = asyncio.create_task(watch())
        if on_ready is not None:
            on_ready(url)
        try:
            await server.serve(sockets=[sock])
        finally:
            watcher.cancel()
            hub.loop = None

    try:
        asyncio.run(main())
    finally:
        station.close()
        sock.close()

"""The control page's side of the Meshcat server (runs in the server's process).

:func:`add_control` adds to the server's tornado application:

- ``GET /control``: the page (``control_page/index.html``) and its files under
  ``/control/files/``; it loads Meshcat's own viewer from ``/static/``;
- ``GET /control/state``, ``POST /control/active``, ``POST /control/overlays``:
  the JSON interface of :mod:`lkm_pin.view.control`;
- ``/control/ws``: the page's websocket. It is one of Meshcat's websockets (it
  gets the scene and every command), and also carries the page's moves and the
  state after each move, so that the scene's update for a move reaches a page
  before the state that ends it, and every open page sees every move.

The moves are answered by the :class:`~lkm_pin.view.control.Controller` in
the viewer's process, which connects to this process's ROUTER socket
(``control_zmq_url``). Requests are forwarded to it one at a time, in order;
its answer brings the Meshcat commands of the new configuration, which are
applied to the scene tree (so that a page opened later shows them) and sent
to every websocket.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
from pathlib import Path
from typing import Any

import tornado.web
import tornado.websocket
import zmq
from meshcat.servers.tree import SceneTree, find_node
from meshcat.servers.zmqserver import WebSocketHandler
from zmq.eventloop.zmqstream import ZMQStream

#: The page's files.
PAGE = Path(__file__).with_name("control_page")
#: Seconds to wait for the controller's answer.
ANSWER_TIMEOUT = 60.0
#: First byte of a control page's message of several Meshcat commands, each after its
#: length (4 bytes, little-endian). A Meshcat command never starts with it (it is a map).
BATCH = b"\x00"
#: Largest request body accepted [bytes].
MAX_BODY = 64 * 1024


def _error(message: str) -> bytes:
    return json.dumps({"error": " ".join(message.split())}).encode()


#: Host names a request may give besides the server's own (loopback names).
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1", "[::1]"})


def _foreign_host(handler: tornado.web.RequestHandler, host: str) -> str | None:
    """The request's Host if it is not a name of this server, else None.

    A page from elsewhere whose name was made to resolve to 127.0.0.1 (DNS
    rebinding) gets past the browser's same-origin rule, but still sends its
    own name as Host.
    """
    if host in ("", "0.0.0.0", "::"):  # every interface: the user chose to be reachable
        return None
    name = handler.request.host_name.lower()
    if name == host.lower() or name in LOOPBACK_NAMES:
        return None
    return handler.request.host


class ControlHub:
    """Forwards the page's and the scripts' requests to the controller, one at a time."""

    def __init__(self, bridge: Any, host: str) -> None:
        self.bridge = bridge
        self.socket = bridge.context.socket(zmq.ROUTER)
        self.socket.setsockopt(zmq.LINGER, 0)
        port = self.socket.bind_to_random_port(f"tcp://{host}")
        self.url = f"tcp://{host}:{port}"
        self.host = host
        self.stream = ZMQStream(self.socket)
        self.stream.on_recv(self._on_controller)
        self.controller: bytes | None = None
        self.pages: set[ControlSocket] = set()
        self.state: bytes | None = None
        self._pending: dict[bytes, asyncio.Future[tuple[int, bytes]]] = {}
        self._origins: dict[bytes, str] = {}
        self._ids = itertools.count()
        self._turn = asyncio.Lock()

    # --------------------------------------------------------------- from the controller

    def _on_controller(self, frames: list[bytes]) -> None:
        if len(frames) < 2:
            return
        identity, kind, *rest = frames  # anything malformed is ignored
        if kind == b"attach" and len(rest) % 3 == 1:
            self._drop_pending("the controller was replaced")
            self.controller = identity
            self.stream.send_multipart([identity, b"attached"])
            self._changed(rest[0], rest[1:], None)
        elif kind == b"detach" and identity == self.controller:
            self.controller = None
            self._drop_pending("the control page was stopped")
            self._broadcast(json.dumps({"type": "detached"}))
        elif kind == b"update" and identity == self.controller and len(rest) % 3 == 1:
            self._changed(rest[0], rest[1:], "python")  # a change made from Python
        elif kind == b"answer" and identity == self.controller and len(rest) % 3 == 1:
            request, status, body, state, *commands = rest
            answered = self._pending.pop(request) if request in self._pending else None
            origin = self._origins.pop(request) if request in self._origins else None
            self._changed(state, commands, origin)
            if answered is not None and not answered.done():
                answered.set_result((int(status), body))

    def _drop_pending(self, why: str) -> None:
        """Answer every request still waiting with a 503."""
        for waiting in self._pending.values():
            if not waiting.done():
                waiting.set_result((503, _error(why)))
        self._pending.clear()
        self._origins.clear()

    def _changed(self, state: bytes, commands: list[bytes], origin: str | None) -> None:
        """Apply the scene commands, then tell every page the new state."""
        blobs = [self._record(commands[k : k + 3]) for k in range(0, len(commands) - 2, 3)]
        if blobs:
            # A Meshcat page takes the commands one message each; a control page takes
            # them as one message (one task in the browser instead of fifty).
            batch = BATCH + b"".join(len(b).to_bytes(4, "little") + b for b in blobs)
            for websocket in list(self.bridge.websocket_pool):
                with contextlib.suppress(tornado.websocket.WebSocketClosedError):
                    if websocket in self.pages:
                        websocket.write_message(batch, binary=True)
                    else:
                        for blob in blobs:
                            websocket.write_message(blob, binary=True)
        if state:
            self.state = state
            self._broadcast(self.state_message(origin))

    def state_message(self, origin: str | None) -> str:
        """The text message that tells a page the current state and whose move made it."""
        assert self.state is not None
        return (
            f'{{"type": "state", "origin": {json.dumps(origin)}, "state": {self.state.decode()}}}'
        )

    def _record(self, frames: list[bytes]) -> bytes:
        """One Meshcat command recorded in the scene tree (as meshcat's bridge does); its data."""
        cmd, path_bytes, data = frames
        path = [p for p in path_bytes.decode().split("/") if p]
        if cmd == b"set_transform":
            find_node(self.bridge.tree, path).transform = data
        elif cmd == b"set_object":
            node = find_node(self.bridge.tree, path)
            node.object, node.properties = data, []
        elif cmd == b"set_property":
            find_node(self.bridge.tree, path).properties.append(data)
        elif cmd == b"delete":
            if path:
                parent = find_node(self.bridge.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            else:
                self.bridge.tree = SceneTree()
        return data

    def _broadcast(self, text: str) -> None:
        for page in list(self.pages):
            with contextlib.suppress(tornado.websocket.WebSocketClosedError):
                page.write_message(text)

    # --------------------------------------------------------------- to the controller

    async def ask(self, kind: bytes, body: bytes, origin: str) -> tuple[int, bytes]:
        """The controller's (status, JSON body) for a request; requests take turns."""
        async with self._turn:
            if self.controller is None:
                return 503, _error("no controller is attached: start one with Viewer.control()")
            request = str(next(self._ids)).encode()
            future: asyncio.Future[tuple[int, bytes]] = asyncio.get_running_loop().create_future()
            self._pending[request], self._origins[request] = future, origin
            self.stream.send_multipart([self.controller, request, kind, body])
            try:
                return await asyncio.wait_for(future, ANSWER_TIMEOUT)
            except TimeoutError:
                self._pending.pop(request, None)
                self._origins.pop(request, None)
                return 504, _error(f"the controller did not answer within {ANSWER_TIMEOUT:g} s")


class ControlSocket(WebSocketHandler):  # type: ignore[misc]
    """A control page's websocket: Meshcat's (the scene) plus moves and states."""

    tabs = itertools.count(1)

    def initialize(self, hub: ControlHub) -> None:  # Meshcat's __init__ took the bridge
        """Take the hub (tornado passes the route's arguments)."""
        self.hub = hub
        self.tab = next(self.tabs)

    def prepare(self) -> None:
        """Refuse a foreign Host before the websocket opens."""
        foreign = _foreign_host(self, self.hub.host)
        if foreign is not None:
            raise tornado.web.HTTPError(403, reason=f"Host {foreign!r} is not this server")

    @property
    def max_message_size(self) -> int:
        """The largest message a page may send [bytes] (its own are < 1 KiB)."""
        return MAX_BODY

    def open(self) -> None:
        """Send the scene, then this tab's number and the state."""
        # A move's answer is some fifty small messages: with Nagle's algorithm the
        # last of them waits for the page's delayed ACK (from a script: 52 -> 12 ms a move).
        self.set_nodelay(True)
        self.bridge.websocket_pool.add(self)
        self.bridge.send_scene(self)
        self.hub.pages.add(self)
        self.write_message(json.dumps({"type": "hello", "tab": self.tab}))
        if self.hub.state is not None:
            self.write_message(self.hub.state_message(None))
        if self.hub.controller is None:
            self.write_message(json.dumps({"type": "detached"}))

    async def on_message(self, message: str | bytes) -> None:
        """A move or an overlay toggle; answered after the state it leads to."""
        try:
            request = json.loads(message)
            kind = request["type"]
            seq = request.get("seq")
            json.dumps(seq)
        except Exception:  # not JSON, nested too deep, not an object: refused, kept open
            self.write_message(json.dumps({"type": "error", "error": "not a control message"}))
            return
        if kind == "move":
            body = json.dumps({"angles": request.get("angles")}).encode()
            status, answer = await self.hub.ask(b"active", body, f"{self.tab}:{seq}")
        elif kind == "overlays":
            body = json.dumps(request.get("overlays")).encode()
            status, answer = await self.hub.ask(b"overlays", body, f"{self.tab}:{seq}")
        else:
            status, answer = 400, _error(f"unknown message type {kind!r}")
        with contextlib.suppress(tornado.websocket.WebSocketClosedError):
            self.write_message(
                f'{{"type": "answer", "seq": {json.dumps(seq)}, "status": {status}, '
                f'"body": {answer.decode()}}}'
            )

    def on_close(self) -> None:
        """Forget the page."""
        self.bridge.websocket_pool.discard(self)
        self.hub.pages.discard(self)


class MeshcatSocket(WebSocketHandler):  # type: ignore[misc]
    """Meshcat's own websocket (``/``, the scene page's), refusing a foreign Host too."""

    def initialize(self, hub: ControlHub) -> None:  # Meshcat's __init__ took the bridge
        """Take the hub (tornado passes the route's arguments)."""
        self.hub = hub

    def prepare(self) -> None:
        """Refuse a foreign Host before the websocket opens."""
        foreign = _foreign_host(self, self.hub.host)
        if foreign is not None:
            raise tornado.web.HTTPError(403, reason=f"Host {foreign!r} is not this server")


class _JSONHandler(tornado.web.RequestHandler):
    """A JSON endpoint: errors are one-line JSON too."""

    def initialize(self, hub: ControlHub) -> None:
        """Take the hub (tornado passes the route's arguments)."""
        self.hub = hub

    def prepare(self) -> None:
        """Refuse a foreign Host (see :func:`_foreign_host`)."""
        foreign = _foreign_host(self, self.hub.host)
        if foreign is not None:
            self.fail(403, f"Host {foreign!r} is not this server; use {self.hub.host}")

    def set_default_headers(self) -> None:
        """JSON, never cached."""
        self.set_header("Content-Type", "application/json")
        self.set_header("Cache-Control", "no-store")

    def write_error(self, status_code: int, **kwargs: Any) -> None:
        """Tornado's own errors (405, 400 for unreadable requests) as one-line JSON."""
        self.finish(_error(f"{status_code} {self._reason}"))

    def fail(self, status: int, message: str) -> None:
        """Answer with an error."""
        self.set_status(status)
        self.finish(_error(message))

    async def forward(self, kind: bytes, body: bytes) -> None:
        """Answer with the controller's answer."""
        status, answer = await self.hub.ask(kind, body, "http")
        self.set_status(status)
        self.finish(answer)

    async def forward_body(self, kind: bytes) -> None:
        """Forward a JSON body, once it is one."""
        media = self.request.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if media != "application/json":
            return self.fail(
                415, f"send the body as Content-Type: application/json, not {media or 'none'!r}"
            )
        if len(self.request.body) > MAX_BODY:
            return self.fail(413, f"the body is larger than {MAX_BODY} bytes")
        try:
            json.loads(self.request.body)
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            return self.fail(400, f"the body is not JSON: {type(exc).__name__}: {exc}")
        await self.forward(kind, self.request.body)


class StateHandler(_JSONHandler):
    """``GET /control/state``."""

    async def get(self) -> None:  # noqa: D102
        await self.forward(b"state", b"")


class ActiveHandler(_JSONHandler):
    """``POST /control/active``."""

    async def post(self) -> None:  # noqa: D102
        await self.forward_body(b"active")


class OverlaysHandler(_JSONHandler):
    """``POST /control/overlays``."""

    async def post(self) -> None:  # noqa: D102
        await self.forward_body(b"overlays")


class NotFoundHandler(_JSONHandler):
    """Any other address under /control."""

    def prepare(self) -> None:  # noqa: D102
        super().prepare()
        if self._finished:
            return
        self.fail(404, f"no such address {self.request.path!r} (try /control, /control/state)")


class PageHandler(tornado.web.RequestHandler):
    """``GET /control``: the page."""

    def initialize(self, hub: ControlHub) -> None:
        """Take the hub (tornado passes the route's arguments)."""
        self.hub = hub

    def get(self) -> None:  # noqa: D102
        foreign = _foreign_host(self, self.hub.host)
        if foreign is not None:
            raise tornado.web.HTTPError(403, reason=f"Host {foreign!r} is not this server")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.finish((PAGE / "index.html").read_bytes())


def add_control(app: tornado.web.Application, bridge: Any, host: str) -> ControlHub:
    """Add the control page's routes to the Meshcat server's application."""
    hub = ControlHub(bridge, host)
    app.add_handlers(
        r".*",
        [
            # Rules added here are matched before Meshcat's own: this one replaces its "/".
            (r"/", MeshcatSocket, {"bridge": bridge, "hub": hub}),
            (r"/control/?", PageHandler, {"hub": hub}),
            (r"/control/files/(.*)", tornado.web.StaticFileHandler, {"path": str(PAGE)}),
            (r"/control/state", StateHandler, {"hub": hub}),
            (r"/control/active", ActiveHandler, {"hub": hub}),
            (r"/control/overlays", OverlaysHandler, {"hub": hub}),
            (r"/control/ws", ControlSocket, {"bridge": bridge, "hub": hub}),
            (r"/control/.*", NotFoundHandler, {"hub": hub}),
        ],
    )
    return hub

"""The panel's web server: one static page, its script, and a websocket per tab (Starlette).

Each tab's websocket gets the session's state and log when it opens, then every change as
JSON text and the camera views as binary messages (a tab that falls behind skips to the
newest view); what the tab sends are actions (``station.apps.panel.actions``). When the last tab
has been closed for ``grace_s`` wall seconds the session makes the safe stop (a reload or a
moment without network does not). Served on 127.0.0.1; on another host only with a token:
the URL printed carries it once and the page keeps it in a cookie, and every request
without it is refused. Every request must name the panel's own address and come from its own
page (``station.apps.panel.origin``). With a certificate and its key the panel is served over
HTTPS, so the token does not cross the network in clear.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import secrets
import socket
import ssl
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any

from station.apps.panel import reports
from station.apps.panel.origin import OriginGate, OwnAddress
from station.apps.panel.session import PanelSession
from station.errors import StationError

STATIC = Path(__file__).with_name("static")
TOKEN_COOKIE = "kilostation_panel"
DEFAULT_GRACE_S = 10.0
LOOPBACK = "127.0.0.1"
_VIEW = object()  # in a tab's queue: "the newest view is waiting"


class PanelServerError(StationError):
    """The panel cannot serve (the address is taken, the host cannot be bound, the
    certificate or its key cannot be read)."""


@dataclass(frozen=True)
class Certificate:
    """The HTTPS certificate (PEM) and its private key (None: the key is in ``certfile``)."""

    certfile: Path
    keyfile: Path | None = None

    def check(self) -> Certificate:
        """This certificate, if it and its key can be loaded; else one line saying which."""
        files = [path for path in (self.certfile, self.keyfile) if path is not None]
        for path in files:
            if not Path(path).is_file():
                raise PanelServerError(f"cannot serve HTTPS: {path} is not a file")
        try:
            ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(
                self.certfile, self.keyfile
            )
        except ssl.SSLError:
            raise PanelServerError(
                f"cannot serve HTTPS with {' and '.join(map(str, files))}: not a PEM "
                "certificate and its private key"
            ) from None
        except OSError as error:
            raise PanelServerError(f"cannot serve HTTPS: {error.strerror or error}") from None
        return self


class _Tab:
    """One open tab: what the session tells it, queued for its websocket (thread-safe)."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop
        self.queue: asyncio.Queue[Any] = asyncio.Queue()
        self.view: bytes | None = None
        self._view_waiting = False

    def send_json(self, message: dict[str, Any]) -> None:
        text = json.dumps(message, separators=(",", ":"))  # now: the state may change next
        self._call(self.queue.put_nowait, text)

    def send_view(self, data: bytes) -> None:
        self._call(self._take_view, data)

    def _take_view(self, data: bytes) -> None:
        self.view = data
        if not self._view_waiting:
            self._view_waiting = True
            self.queue.put_nowait(_VIEW)

    def next_view(self) -> bytes | None:
        self._view_waiting = False
        return self.view

    def _call(self, function: Callable, argument: Any) -> None:
        with contextlib.suppress(RuntimeError):  # the loop has closed: the tab is gone
            self.loop.call_soon_threadsafe(function, argument)


class _Tabs:
    """Counts open tabs; the session's safe stop once none has been open for ``grace_s``."""

    def __init__(self, session: PanelSession, grace_s: float, notify: Callable[[str], None]):
        self.session = session
        self.grace_s = grace_s
        self.notify = notify
        self.open = 0
        self._timer: asyncio.TimerHandle | None = None

    def opened(self) -> None:
        self.open += 1
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def closed(self) -> None:
        self.open -= 1
        if self.open == 0:
            loop = asyncio.get_running_loop()
            self._timer = loop.call_later(self.grace_s, self._left)

    def _left(self) -> None:
        self._timer = None
        if self.open == 0:
            reason = f"the last panel tab closed {self.grace_s:g} s ago"
            self.notify(f"{reason}: safe stop (reopen the page to go on; Ctrl-C ends the panel)")
            self.session.leave(reason)


def build_app(
    session: PanelSession,
    own: OwnAddress,
    *,
    token: str | None = None,
    grace_s: float = DEFAULT_GRACE_S,
    notify: Callable[[str], None] = print,
):
    """The ASGI app: ``/`` (the page), ``/static/...``, ``/ws``, matched trials' reports
    (``station.apps.panel.reports``); only for requests to ``own`` address from its own page,
    behind the token if given."""
    from starlette.applications import Starlette
    from starlette.responses import FileResponse, HTMLResponse, PlainTextResponse, Response
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket, WebSocketDisconnect

    tabs = _Tabs(session, grace_s, notify)

    async def page(request) -> FileResponse:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def report(request) -> Response:
        try:
            page = reports.report_html(session.trials_out, request.path_params["name"])
        except reports.NotServed:
            return PlainTextResponse("no such matched trial report", status_code=404)
        return HTMLResponse(page, headers={"Cache-Control": "no-store"})

    async def figure(request) -> Response:
        name, file = request.path_params["name"], request.path_params["file"]
        try:
            return FileResponse(reports.figure_path(session.trials_out, name, file))
        except reports.NotServed:
            return PlainTextResponse("no such figure", status_code=404)

    async def websocket(ws: WebSocket) -> None:
        await ws.accept()
        tab = _Tab(asyncio.get_running_loop())
        tabs.opened()
        session.add_listener(tab)
        sender = asyncio.create_task(_send_to(ws, tab))
        try:
            while True:
                text = await ws.receive_text()
                try:
                    data = json.loads(text)
                except ValueError:
                    session.note(f"refused: a tab sent what is not JSON: {text[:80]!r}")
                    continue
                session.submit(data)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            sender.cancel()
            session.remove_listener(tab)
            tabs.closed()

    app = Starlette(
        routes=[
            Route("/", page),
            Route(f"{reports.TRIALS_URL}/{{name}}/{reports.REPORT_PAGE}", report),
            Route(f"{reports.TRIALS_URL}/{{name}}/{reports.FIGURES}/{{file}}", figure),
            Mount("/static", StaticFiles(directory=STATIC), name="static"),
            WebSocketRoute("/ws", websocket),
        ]
    )
    app.state.tabs = tabs
    gated = app if token is None else TokenGate(app, token, secure=own.scheme == "https")
    return OriginGate(gated, own)


async def _send_to(ws, tab: _Tab) -> None:
    """Send a tab its messages in order, the newest view when one waits."""
    with contextlib.suppress(Exception):  # the tab closed: the receiver ends the socket
        while True:
            item = await tab.queue.get()
            if item is _VIEW:
                data = tab.next_view()
                if data is not None:
                    await ws.send_bytes(data)
            else:
                await ws.send_text(item)


class TokenGate:
    """ASGI middleware: every request carries the token (``?token=`` or the cookie it sets;
    ``secure``: a cookie the browser sends over HTTPS only)."""

    def __init__(self, app, token: str, *, secure: bool = False) -> None:
        self.app = app
        self.token = token
        self.secure = secure

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        from starlette.requests import HTTPConnection
        from starlette.responses import PlainTextResponse
        from starlette.websockets import WebSocketClose

        connection = HTTPConnection(scope)
        given = connection.query_params.get("token")
        cookie = connection.cookies.get(TOKEN_COOKIE)
        if not any(self._good(value) for value in (given, cookie)):
            if scope["type"] == "websocket":
                await WebSocketClose(code=1008)(scope, receive, send)
                return
            refusal = "this panel needs its token: open the URL kilostation panel printed\n"
            await PlainTextResponse(refusal, status_code=403)(scope, receive, send)
            return
        if scope["type"] == "http" and self._good(given):
            send = self._with_cookie(send)
        await self.app(scope, receive, send)

    def _good(self, value: str | None) -> bool:
        return value is not None and secrets.compare_digest(value.encode(), self.token.encode())

    def _with_cookie(self, send):
        cookie = SimpleCookie()
        cookie[TOKEN_COOKIE] = self.token
        cookie[TOKEN_COOKIE]["httponly"] = True
        cookie[TOKEN_COOKIE]["samesite"] = "Strict"
        cookie[TOKEN_COOKIE]["path"] = "/"
        cookie[TOKEN_COOKIE]["secure"] = self.secure
        header = cookie.output(header="").strip().encode()

        async def sending(message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message["headers"], (b"set-cookie", header)]}
            await send(message)

        return sending


class PanelServer:
    """The app served by uvicorn in a thread, on a socket bound first (so the URL is known).

    ``host`` 127.0.0.1 needs no token; any other host gets a new token, in ``url``.
    ``port`` 0 takes a free port. ``certificate``: served over HTTPS with it.
    """

    def __init__(
        self,
        session: PanelSession,
        *,
        host: str = LOOPBACK,
        port: int = 0,
        grace_s: float = DEFAULT_GRACE_S,
        token: str | None = None,
        notify: Callable[[str], None] = print,
        certificate: Certificate | None = None,
    ) -> None:
        import uvicorn

        if certificate is not None:
            certificate.check()

        self.token = token
        try:
            self._socket = socket.create_server((host, port))
        except OSError as error:
            raise PanelServerError(
                f"cannot serve the panel on {host}:{port}: {error.strerror or error}"
            ) from None
        bound = self._socket.getsockname()[1]
        shown = f"[{host}]" if ":" in host else host
        own = OwnAddress.of(host, bound, tls=certificate is not None)
        self.url = f"{own.scheme}://{shown}:{bound}/" + (f"?token={token}" if token else "")
        self.app = build_app(session, own, token=token, grace_s=grace_s, notify=notify)
        tls = {}
        if certificate is not None:
            tls = {"ssl_certfile": certificate.certfile, "ssl_keyfile": certificate.keyfile}
        config = uvicorn.Config(
            self.app, log_level="warning", lifespan="off", ws="websockets-sansio", **tls
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(
            target=self._server.run,
            kwargs={"sockets": [self._socket]},
            name="panel-server",
            daemon=True,
        )

    def start(self, timeout_s: float = 30.0) -> None:
        """Serve; returns once the server listens."""
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise PanelServerError(f"the panel's server did not start on {self.url}")
            time.sleep(0.02)

    def close(self) -> None:
        """Stop serving (open tabs are disconnected)."""
        self._server.should_exit = True
        if self._thread.is_alive():
            self._thread.join(10.0)
        self._socket.close()


def new_token() -> str:
    """A token for a panel served beyond this machine."""
    return secrets.token_urlsafe(16)

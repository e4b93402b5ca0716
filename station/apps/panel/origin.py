"""Only the panel's own address: every request names it in ``Host``, and a browser's ``Origin``
(when one is sent) is the panel's own page.

A page of another site open in the user's browser may connect to the panel's websocket (its
``Origin`` is that site), and a DNS-rebinding page (its own name resolving to 127.0.0.1) may
fetch the panel as its own (its ``Host`` is that name): both are refused with 403, on HTTP and
on the websocket handshake. The panel's names are 127.0.0.1, localhost, the host it serves on
and the address a request came in on; served on every interface (0.0.0.0, ::), also this
machine's own names. A request without ``Origin`` (a script, not a browser page) is accepted
when its ``Host`` is right.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from urllib.parse import urlsplit

LOOPBACK_NAMES = ("127.0.0.1", "localhost")
EVERY_INTERFACE = ("0.0.0.0", "::", "")
DEFAULT_PORTS = {"http": 80, "https": 443}


@dataclass(frozen=True)
class OwnAddress:
    """The panel's names, its port and its scheme ("http" or "https")."""

    names: frozenset[str]
    port: int
    scheme: str = "http"

    @classmethod
    def of(cls, host: str, port: int, *, tls: bool = False) -> OwnAddress:
        """The names of a panel served on ``host`` (an address or a name) and ``port``."""
        names = {*LOOPBACK_NAMES, host.strip("[]").lower()}
        if host in EVERY_INTERFACE:
            names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
        return cls(frozenset(names - {""}), port, "https" if tls else "http")

    def host_refusal(self, host: str | None, local: str | None) -> str | None:
        """Why a ``Host`` header is not the panel's (None: it is); ``local``: the address the
        request came in on."""
        if host is None:
            return "a request without a Host header"
        if not self._is_own(*_name_and_port(f"//{host}", self.scheme), local):
            return f"Host {host!r} is not this panel's address"
        return None

    def origin_refusal(self, origin: str | None, local: str | None) -> str | None:
        """Why an ``Origin`` header is not the panel's own page (None: it is, or none sent)."""
        if origin is None:
            return None
        scheme = urlsplit(origin).scheme.lower()
        if scheme != self.scheme or not self._is_own(*_name_and_port(origin, scheme), local):
            return f"Origin {origin!r} is not this panel's page"
        return None

    def _is_own(self, name: str | None, port: int | None, local: str | None) -> bool:
        return port == self.port and name is not None and (name in self.names or name == local)


def _name_and_port(address: str, scheme: str) -> tuple[str | None, int | None]:
    """The host name (lower case, no brackets) and port of ``address`` (``//host:port`` or a
    URL); the scheme's port when none is given, (None, None) when it cannot be read."""
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError:
        return None, None
    if parts.path or parts.query or parts.fragment or parts.username or parts.password:
        return None, None
    return parts.hostname, port if port is not None else DEFAULT_PORTS.get(scheme)


class OriginGate:
    """ASGI middleware: a request whose Host or Origin is not the panel's gets 403 (on the
    websocket, the handshake is refused with 403)."""

    def __init__(self, app, own: OwnAddress) -> None:
        self.app = app
        self.own = own

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        from starlette.datastructures import Headers
        from starlette.responses import PlainTextResponse
        from starlette.websockets import WebSocketClose

        headers = Headers(scope=scope)
        local = (scope.get("server") or (None,))[0]
        hosts = headers.getlist("host")
        origins = headers.getlist("origin")
        if len(hosts) > 1 or len(origins) > 1:
            refusal: str | None = "a request with two Host or Origin headers"
        else:
            refusal = self.own.host_refusal(headers.get("host"), local) or (
                self.own.origin_refusal(headers.get("origin"), local)
            )
        if refusal is None:
            await self.app(scope, receive, send)
        elif scope["type"] == "websocket":
            await WebSocketClose(code=1008)(scope, receive, send)  # before accept: HTTP 403
        else:
            text = f"refused: {refusal} (open the URL kilostation panel printed)\n"
            await PlainTextResponse(text, status_code=403)(scope, receive, send)

"""Who may talk to the dashboard: Host and Origin checks, the session token, JSON-only writes.

A page that can start or stop a drone must refuse what any other web page the operator has open
can send, and what a rebound DNS name can reach:

- every request and WebSocket handshake must name an allowed ``Host`` (the loopback names and the
  bound address with the bound port, or an ``--allow-origin`` entry): a foreign one is a DNS
  rebinding attempt, refused with 421;
- a request or handshake that carries an ``Origin`` must carry an allowed one (403); no CORS
  header is ever sent, so another site's script can read nothing;
- control (any POST) needs ``Content-Type: application/json`` (415; a plain HTML form
  cannot send it) and the session token in the ``X-Orbitscan-Token`` header (401 missing, 403
  wrong), compared in constant time; only POST may change state (405 otherwise);
- reads (``/api/state``, ``/ws``, run files) need the token too, from the header, the
  ``orbitscan.token.<token>`` WebSocket subprotocol or the page's cookie, unless read-only
  viewers are allowed (``viewers=True``); the page and its static files are always served.

Every refusal is logged with its reason (``logging.getLogger(__name__)``).
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import logging
import re
import secrets
import socket
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit

__all__ = [
    "MAX_BODY_BYTES",
    "TOKEN_HEADER",
    "Guard",
    "GuardMiddleware",
    "is_loopback",
    "new_token",
    "token_cookie",
]

log = logging.getLogger(__name__)

TOKEN_HEADER = "x-orbitscan-token"
WS_TOKEN_PREFIX = "orbitscan.token."
WS_PROTOCOL = "orbitscan"
MAX_BODY_BYTES = 64 * 1024  # the page sends a few settings, never more
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
_TOKEN_RE = re.compile(r"[A-Za-z0-9_-]{16,128}")
_PUBLIC_PREFIXES = ("/static/",)
_PUBLIC_PATHS = frozenset({"/", "/favicon.ico"})

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def new_token() -> str:
    """A fresh session token (32 random bytes, URL-safe text)."""
    return secrets.token_urlsafe(32)


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address, IPv6 with or without brackets) is loopback.

    >>> is_loopback("127.0.0.1"), is_loopback("[::1]"), is_loopback("localhost")
    (True, True, True)
    >>> is_loopback("0.0.0.0"), is_loopback("192.168.1.20")
    (False, False)
    """
    h = host.strip("[]").lower()
    if h == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def token_cookie(port: int) -> str:
    """The cookie name the page stores the token under (cookies ignore ports: one per port)."""
    return f"orbitscan_token_{port}"


def _netloc(host: str, port: int) -> str:
    h = host.strip("[]")
    return f"[{h}]:{port}" if ":" in h else f"{h}:{port}"


def _local_addresses() -> set[str]:
    """This machine's names and addresses, for a server bound to every interface."""
    names = {socket.gethostname(), socket.gethostname() + ".local", socket.getfqdn()}
    with contextlib.suppress(OSError):
        names |= {str(info[4][0]) for info in socket.getaddrinfo(socket.gethostname(), None)}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # no packet is sent: this only picks the outgoing address
            names.add(str(s.getsockname()[0]))
        except OSError:
            pass
    return {n for n in names if n}


@dataclass(frozen=True, kw_only=True, slots=True)
class Guard:
    """The dashboard's access rules for one server.

    Parameters
    ----------
    token
        The session token (URL-safe, 16-128 characters).
    port
        The port the server is bound to.
    host
        The address it is bound to (``0.0.0.0`` / ``::`` add this machine's own addresses).
    scheme
        ``http`` or ``https`` (origins are scheme://host:port).
    viewers
        Let clients without the token read (state, live feed, run files); control never.
    allow_origins
        Extra origins (``https://tablet.example:8765``); their host:port is an allowed Host too.
    """

    token: str
    port: int
    host: str = "127.0.0.1"
    scheme: str = "http"
    viewers: bool = False
    allow_origins: tuple[str, ...] = ()
    hosts: frozenset[str] = field(init=False)
    origins: frozenset[str] = field(init=False)

    def __post_init__(self) -> None:
        if not _TOKEN_RE.fullmatch(self.token):
            raise ValueError("token must be 16-128 characters of A-Z a-z 0-9 _ -")
        if not 1 <= self.port <= 65535:
            raise ValueError(f"port must be in 1..65535, got {self.port}")
        if self.scheme not in ("http", "https"):
            raise ValueError(f"scheme must be http or https, got {self.scheme!r}")
        names = set(LOOPBACK_NAMES) | {self.host}
        if self.host.strip("[]") in ("0.0.0.0", "::", ""):
            names |= _local_addresses()
        hosts = {_netloc(n, self.port).lower() for n in names}
        default = 443 if self.scheme == "https" else 80
        if self.port == default:
            hosts |= {
                n.lower() if ":" not in n.strip("[]") else f"[{n.strip('[]')}]" for n in names
            }
        origins = {f"{self.scheme}://{h}" for h in hosts}
        for o in self.allow_origins:
            parts = urlsplit(o)
            if (
                parts.scheme not in ("http", "https")
                or not parts.netloc
                or parts.path not in ("", "/")
            ):
                raise ValueError(f"allowed origin {o!r} must be scheme://host[:port], e.g. "
                                 "https://tablet.local:8765")  # fmt: skip
            origins.add(f"{parts.scheme}://{parts.netloc}".lower())
            hosts.add(parts.netloc.lower())
        object.__setattr__(self, "hosts", frozenset(hosts))
        object.__setattr__(self, "origins", frozenset(origins))

    @property
    def loopback(self) -> bool:
        """Bound to loopback only (the page may then carry the token itself)."""
        return is_loopback(self.host)

    def token_ok(self, given: str | None) -> bool:
        """Constant-time comparison with the session token."""
        if not given:
            return False
        return secrets.compare_digest(given.encode("utf-8"), self.token.encode("utf-8"))

    def holds_token(self, scope: Scope) -> bool:
        """Whether the request or handshake in ``scope`` carries the session token (header,
        WebSocket subprotocol or cookie): the operator's page, not a read-only viewer."""
        headers = _headers(scope)
        return self.token_ok(
            headers.get(TOKEN_HEADER)
            or _ws_token(headers)
            or _cookie(headers, token_cookie(self.port))
        )

    def refusal(self, scope: Scope) -> tuple[int, str] | None:
        """``(status, reason)`` when the request or handshake in ``scope`` must be refused."""
        headers = _headers(scope)
        host = headers.get("host", "").lower()
        if host not in self.hosts:
            return 421, f"Host {host!r} is not this dashboard (DNS rebinding?)"
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in self.origins:
            return 403, f"Origin {origin!r} is not allowed"
        path = str(scope.get("path", ""))
        if scope["type"] == "websocket":
            return self._read_refusal(headers, scope, path)
        method = str(scope.get("method", "GET")).upper()
        if method == "POST":
            ctype = headers.get("content-type", "").split(";")[0].strip().lower()
            if ctype != "application/json":
                return 415, f"Content-Type {ctype or 'none'!r}: control takes application/json"
            given = headers.get(TOKEN_HEADER)
            if given is None:
                return 401, "control without the session token"
            if not self.token_ok(given):
                return 403, "wrong session token"
            length = headers.get("content-length")
            if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
                return 413, f"body over {MAX_BODY_BYTES} bytes"
            return None
        if method not in ("GET", "HEAD"):
            return 405, f"{method} cannot change the dashboard; use POST with JSON"
        return self._read_refusal(headers, scope, path)

    def _read_refusal(
        self, headers: dict[str, str], scope: Scope, path: str
    ) -> tuple[int, str] | None:
        if scope["type"] == "http" and (path in _PUBLIC_PATHS or path.startswith(_PUBLIC_PREFIXES)):
            return None
        if self.viewers:
            return None
        given = (
            headers.get(TOKEN_HEADER)
            or _ws_token(headers)
            or _cookie(headers, token_cookie(self.port))
        )
        if given is None:
            return 401, "reading needs the session token (or --viewers)"
        if not self.token_ok(given):
            return 403, "wrong session token"
        return None


def _headers(scope: Scope) -> dict[str, str]:
    out: dict[str, str] = {}
    for k, v in scope.get("headers", []):
        out.setdefault(k.decode("latin-1").lower(), v.decode("latin-1"))
    return out


def _ws_token(headers: dict[str, str]) -> str | None:
    for proto in headers.get("sec-websocket-protocol", "").split(","):
        proto = proto.strip()
        if proto.startswith(WS_TOKEN_PREFIX):
            return proto[len(WS_TOKEN_PREFIX) :]
    return None


def _cookie(headers: dict[str, str], name: str) -> str | None:
    for part in headers.get("cookie", "").split(";"):
        k, _, v = part.strip().partition("=")
        if k == name:
            return v
    return None


class GuardMiddleware:
    """ASGI middleware applying a :class:`Guard` to every HTTP request and WebSocket handshake."""

    def __init__(self, app: ASGIApp, guard: Guard) -> None:
        self.app = app
        self.guard = guard

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refused = self.guard.refusal(scope)
        if refused is None:
            await self.app(
                scope, receive, _with_safety_headers(send) if scope["type"] == "http" else send
            )
            return
        status, reason = refused
        client = scope.get("client") or ("?", 0)
        log.warning(
            "refused %s %s from %s: %s",
            scope.get("method", "WS"), scope.get("path"), client[0], reason,
        )  # fmt: skip
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
            return
        body = json.dumps({"error": reason}).encode("utf-8")
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode("ascii")),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


_SAFETY_HEADERS = (
    (b"x-frame-options", b"DENY"),  # no other page may frame the controls (clickjacking)
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
)


def _with_safety_headers(send: Send) -> Send:
    async def wrapped(message: Message) -> None:
        if message["type"] == "http.response.start":
            have = {k.lower() for k, _ in message.get("headers", [])}
            extra = [(k, v) for k, v in _SAFETY_HEADERS if k not in have]
            message = {**message, "headers": [*message.get("headers", []), *extra]}
        await send(message)

    return wrapped

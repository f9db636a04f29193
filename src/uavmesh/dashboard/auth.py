"""The dashboard's token check: an ASGI middleware in front of every route and the WebSocket.

The token comes in the ``Authorization: Bearer`` or ``X-Uavmesh-Token`` header, or once as
``?token=`` (a browser's first visit), after which a cookie carries it.
"""

from __future__ import annotations

import hmac
from collections.abc import MutableMapping
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs

from starlette.types import ASGIApp, Receive, Scope, Send

COOKIE = "uavmesh_token"
HEADER = "x-uavmesh-token"


def _headers(scope: Scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}


def presented_tokens(scope: Scope) -> tuple[list[str], bool]:
    """The tokens a request presents, and whether one came in the query string."""
    headers = _headers(scope)
    found = []
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        found.append(auth[7:].strip())
    if HEADER in headers:
        found.append(headers[HEADER])
    query = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [])
    found += query
    cookie: SimpleCookie = SimpleCookie()
    cookie.load(headers.get("cookie", ""))
    if COOKIE in cookie:
        found.append(cookie[COOKIE].value)
    return found, bool(query)


class TokenMiddleware:
    """Answer 401 (HTTP) or close 4401 (WebSocket) unless the request carries ``token``."""

    def __init__(self, app: ASGIApp, token: str) -> None:
        self.app = app
        self._token = token.encode()

    def _valid(self, candidate: str) -> bool:
        return hmac.compare_digest(candidate.encode(), self._token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        tokens, in_query = presented_tokens(scope)
        if not any(self._valid(t) for t in tokens):
            await self._refuse(scope, receive, send)
            return
        if scope["type"] == "http" and in_query:
            send = self._setting_cookie(send)
        await self.app(scope, receive, send)

    def _setting_cookie(self, send: Send) -> Send:
        value = f"{COOKIE}={self._token.decode()}; HttpOnly; SameSite=Strict; Path=/"

        async def wrapped(message: MutableMapping[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = dict(message)
                message["headers"] = [*message.get("headers", []),
                                      (b"set-cookie", value.encode())]
            await send(message)

        return wrapped

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 4401})
            return
        body = b"401 Unauthorized: this dashboard needs its token\n"
        await send({"type": "http.response.start", "status": 401,
                    "headers": [(b"content-type", b"text/plain; charset=utf-8"),
                                (b"content-length", str(len(body)).encode()),
                                (b"www-authenticate", b"Bearer")]})
        await send({"type": "http.response.body", "body": body})

"""What wraps the HTTP routes: two pure ASGI middlewares and the error handlers.

The outer middleware gives every request an id, logs one JSON line for it and turns
any unexpected exception into a 500 INTERNAL reply; the inner one refuses a body
that is not JSON (415) and reads the body under ``max_body_bytes``, before and after
gzip decompression, so nothing downstream ever holds more than the limit. It also
counts the bytes of every body in flight against ``max_inflight_body_bytes`` (a
:class:`BodyBudget`): a request that would pass it is BUSY before its body is read.
The error handlers give every error, ours or Starlette's, the same ``{"error": {...}}``
body.
"""

from __future__ import annotations

import logging
import re
import time
import uuid
import zlib
from collections.abc import Awaitable, Callable, Iterator
from typing import Any

import anyio
from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.datastructures import Headers, MutableHeaders
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from wayplan.errors import Busy, ErrorCode, InvalidRequest, PayloadTooLarge, RequestError
from wayplan.logs import log_fields
from wayplan.transports import codec

log = logging.getLogger("wayplan.http")

REQUEST_ID = "X-Request-ID"
_CLIENT_ID = re.compile(r"[\x21-\x7e]{1,128}")  # printable ASCII, no spaces
# Bodies below this are gunzipped inline; larger ones in a thread, off the event loop.
_INLINE_GUNZIP_BYTES = 64 * 1024


class UnsupportedEncoding(InvalidRequest):
    http_status = 415


class UnsupportedMediaType(InvalidRequest):
    http_status = 415


_BODY_METHODS = frozenset({"POST", "PUT", "PATCH"})


def check_media_type(headers: Headers) -> None:
    """A body must be JSON: ``application/json`` or a ``+json`` type, or undeclared."""
    declared = headers.get("content-type", "")
    media = declared.split(";", 1)[0].strip().lower()
    if media and media != "application/json" and not media.endswith("+json"):
        raise UnsupportedMediaType(
            f"unsupported Content-Type {declared[:80]!r}; send application/json",
            {"loc": ["header", "Content-Type"]},
        )


class BodyBudget:
    """Bytes of request bodies held at once, across all requests, up to ``limit``.

    Used from the event loop only, so a plain counter needs no lock.
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.held = 0

    def take(self, size: int) -> None:
        """Reserve ``size`` more bytes, or raise Busy when that would pass the limit."""
        if self.held + size > self.limit:
            raise Busy(
                "too many request bodies are in flight; retry shortly",
                {"max_inflight_body_bytes": self.limit, "retry_after_s": 1},
            )
        self.held += size

    def give(self, size: int) -> None:
        self.held -= size


def _error_message(exc: Exception) -> tuple[int, list[tuple[bytes, bytes]], bytes]:
    status = exc.http_status if isinstance(exc, RequestError) else 500
    headers = [(b"content-type", b"application/json")]
    if isinstance(exc, Busy):
        headers.append((b"retry-after", str(_retry_after(exc)).encode()))
    return status, headers, codec.encode_json(codec.error_body(exc))


def _retry_after(exc: Busy) -> int:
    return max(1, int(exc.detail("retry_after_s", 1)))


async def _send_error(send: Send, exc: Exception) -> None:
    status, headers, body = _error_message(exc)
    headers.append((b"content-length", str(len(body)).encode()))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


# ------------------------------------------------------------- middlewares


class RequestContextMiddleware:
    """Request id in and out, one structured log line per request, last-resort 500."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        given = Headers(scope=scope).get(REQUEST_ID)
        rid = given if given and _CLIENT_ID.fullmatch(given) else uuid.uuid4().hex
        fields: dict[str, Any] = {
            "request_id": rid,
            "method": scope["method"],
            "path": scope["path"],
        }
        state = scope.setdefault("state", {})
        state["request_id"], state["log_fields"] = rid, fields
        http_status: list[int] = []

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                http_status.append(message["status"])
                MutableHeaders(scope=message)[REQUEST_ID] = rid
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        except Exception:  # a bug, never client input: log it with its traceback
            log.exception("unhandled error in request %s", rid)
            fields["status"] = ErrorCode.INTERNAL.value
            if not http_status:
                await _send_error(send_with_id, RuntimeError())
        finally:
            fields["http_status"] = http_status[0] if http_status else None
            fields["total_ms"] = round((time.perf_counter() - started) * 1000.0, 3)
            line = dict(fields)  # a copy: a canceled job's worker may still be writing
            log_fields(log, logging.INFO, line)


class BodyLimitMiddleware:
    """Check the media type, read the whole body under ``max_bytes``, raw and after
    gzip, with its bytes reserved in ``budget`` until the reply is sent; then replay it."""

    def __init__(self, app: ASGIApp, *, max_bytes: int, budget: BodyBudget) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.budget = budget

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        reserved = _Reservation(self.budget)
        try:
            await self._handle(scope, receive, send, reserved)
        finally:
            reserved.release()

    async def _handle(
        self, scope: Scope, receive: Receive, send: Send, reserved: _Reservation
    ) -> None:
        headers = Headers(scope=scope)
        try:
            if scope["method"] in _BODY_METHODS:
                check_media_type(headers)
            body = await self._read(headers, receive, reserved)
        except RequestError as exc:
            scope.get("state", {}).get("log_fields", {}).update(status=exc.code.value)
            await _send_error(send, exc)
            return
        if body is None:  # the client went away before sending its body
            return
        pending = [{"type": "http.request", "body": body, "more_body": False}]

        async def replay() -> Message:
            # The body once, then the real channel, which reports a disconnect.
            return pending.pop() if pending else await receive()

        headers = [
            (k, v) for k, v in scope["headers"] if k not in (b"content-encoding", b"content-length")
        ]
        headers.append((b"content-length", str(len(body)).encode()))
        await self.app({**scope, "headers": headers}, replay, send)

    async def _read(
        self, headers: Headers, receive: Receive, reserved: _Reservation
    ) -> bytes | bytearray | None:
        limit = self.max_bytes
        declared = headers.get("content-length", "")
        if declared.isdigit():
            if int(declared) > limit:
                raise PayloadTooLarge.over(int(declared), limit)
            reserved.grow_to(int(declared))  # admission before a byte of the body is read
        encoding = headers.get("content-encoding", "identity").strip().lower()
        if encoding not in ("", "identity", "gzip"):
            raise UnsupportedEncoding(
                f"unsupported Content-Encoding {encoding!r}; send gzip or an uncompressed body",
                {"loc": ["header", "Content-Encoding"]},
            )
        # Each chunk is appended as it comes (the buffer grows in place, mostly): joined at
        # the end, a 12 MB body would be copied in one stretch of the event loop (3-8 ms).
        raw, size = bytearray(), 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return None
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                raise PayloadTooLarge.over(size, limit)
            reserved.grow_to(size)  # a body without Content-Length is counted as it comes
            raw += chunk
            if not message.get("more_body", False):
                break
        if encoding != "gzip":
            return raw
        # Decompressed a step at a time, each step's bytes reserved as they appear.
        pieces = gunzip_pieces(raw, limit)
        inline = len(raw) <= _INLINE_GUNZIP_BYTES
        out = bytearray()
        while True:
            piece = (
                next(pieces, None) if inline else await anyio.to_thread.run_sync(next, pieces, None)
            )
            if piece is None:
                break
            reserved.grow_to(len(raw) + len(out) + len(piece))
            out += piece
        reserved.shrink_to(len(out))  # the compressed bytes are dropped on return
        return out


class _Reservation:
    """One request's share of a :class:`BodyBudget`, returned when the request ends."""

    def __init__(self, budget: BodyBudget) -> None:
        self.budget = budget
        self.size = 0

    def grow_to(self, size: int) -> None:
        if size > self.size:
            self.budget.take(size - self.size)
            self.size = size

    def shrink_to(self, size: int) -> None:
        if size < self.size:
            self.budget.give(self.size - size)
            self.size = size

    def release(self) -> None:
        self.shrink_to(0)


_GUNZIP_STEP = 1024 * 1024


def gunzip_pieces(raw: bytes, limit: int, step: int = _GUNZIP_STEP) -> Iterator[bytes]:
    """Decompress a gzip body (one or more members) in pieces of at most ``step`` bytes,
    stopping as soon as the output would pass ``limit`` bytes, so a zip bomb costs at
    most ``limit`` bytes of memory and the caller can count each piece as it comes."""
    total, data = 0, raw
    while data:
        inflater = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
        while not inflater.eof:
            try:
                piece = inflater.decompress(data, step)
            except zlib.error as exc:
                raise InvalidRequest(f"the body is not valid gzip ({exc})") from None
            data = inflater.unconsumed_tail
            total += len(piece)
            if total > limit:
                raise PayloadTooLarge.over(total, limit, "decompressed request body")
            if not piece and not data:  # the input ended inside a member
                break
            if piece:
                yield piece
        if not inflater.eof:
            raise InvalidRequest("the gzip body is truncated")
        data = inflater.unused_data


# --------------------------------------------------------- error handlers


async def _request_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestError)
    if isinstance(getattr(request.state, "log_fields", None), dict):
        request.state.log_fields.update(status=exc.code.value, error=exc.message[:200])
    status, headers, body = _error_message(exc)
    extra = {k.decode(): v.decode() for k, v in headers if k != b"content-type"}
    return Response(body, status_code=status, media_type="application/json", headers=extra)


async def _validation_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestValidationError)
    details = [
        {"loc": list(err.get("loc", ())), "msg": err.get("msg", ""), "type": err.get("type", "")}
        for err in exc.errors()
    ]
    return await _request_error(request, InvalidRequest("invalid request", details))


async def _http_error(request: Request, exc: Exception) -> Response:
    """Starlette's own errors (no such route, wrong method) in the same error shape."""
    assert isinstance(exc, StarletteHTTPException)
    error = InvalidRequest(exc.detail if isinstance(exc.detail, str) else "invalid request")
    response = await _request_error(request, error)
    response.status_code = exc.status_code
    response.headers.update(exc.headers or {})
    return response


ERROR_HANDLERS: dict[type[Exception], Callable[[Request, Exception], Awaitable[Response]]] = {
    RequestError: _request_error,
    RequestValidationError: _validation_error,
    StarletteHTTPException: _http_error,
}

"""``POST /v1/plan/stream``: a plan stream's events as Server-Sent Events or NDJSON.

What the events are and in which order is :mod:`wayplan.transports.streams`; this
module only picks the format from ``Accept`` and writes each event in it:

- ``text/event-stream``: ``event: NAME`` and ``data: {...}`` lines, a blank line after;
- ``application/x-ndjson``: one ``{"event": NAME, "data": {...}}`` line per event.

:class:`EventStreamResponse` watches the connection while it streams: when the client
goes away, the stream is closed at once, which cancels a search still running and
stops the pacing of commands.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

import anyio
from fastapi.responses import Response
from starlette.types import Receive, Scope, Send

from wayplan.errors import InvalidRequest
from wayplan.transports.http.picture import preference
from wayplan.transports.streams import EVENTS, StreamEvent

SSE = "text/event-stream"
NDJSON = "application/x-ndjson"
FORMATS = (SSE, NDJSON)  # on a tie in Accept, the first


class NotAcceptable(InvalidRequest):
    http_status = 406


def stream_format(accept: str | None) -> str:
    """The format ``Accept`` asks for: the one it prefers by quality, then by how
    specifically it names it (``text/event-stream`` over ``text/*``). A bare ``*/*`` or
    no header chooses neither, since the two are read differently: NotAcceptable."""
    ranked = [(preference(accept or "", media), -i, media) for i, media in enumerate(FORMATS)]
    (quality, specificity), _, media = max(ranked)
    if quality <= 0 or specificity < 1:
        raise NotAcceptable(
            f"a plan stream is sent as {SSE} (Server-Sent Events) or {NDJSON}; "
            f"Accept {(accept or '')[:80]!r} asks for neither",
            {"loc": ["header", "Accept"], "valid": list(FORMATS)},
        )
    return media


def frame(media: str, event: StreamEvent) -> bytes:
    """One event in the stream's format (the JSON body is one line: no newline inside)."""
    name, body = event.name.encode(), event.encoded()
    if media == SSE:
        return b"event: " + name + b"\ndata: " + body + b"\n\n"
    return b'{"event":"' + name + b'","data":' + body + b"}\n"


class OpenStreams:
    """How many plan streams are open (read by ``GET /v1/status``); event loop only."""

    def __init__(self) -> None:
        self.count = 0


class EventStreamResponse(Response):
    """The events of ``events`` in ``media``, the first awaited before the response
    starts: an error it raises (a malformed request, BUSY, ...) is answered as a plain
    error reply with its own status."""

    def __init__(
        self, events: AsyncIterator[StreamEvent], media: str, open_streams: OpenStreams
    ) -> None:
        self.events = events
        self.media_type = media
        self.open_streams = open_streams
        self.status_code = 200
        self.background = None
        # no-cache and X-Accel-Buffering: proxies pass each event on as it comes.
        self.init_headers({"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        self.open_streams.count += 1
        try:
            with anyio.CancelScope() as gone:
                watcher = asyncio.create_task(_disconnect(receive, gone))
                try:
                    await self._stream(send)
                finally:
                    watcher.cancel()
        finally:
            self.open_streams.count -= 1

    async def _stream(self, send: Send) -> None:
        async with contextlib.aclosing(self.events) as events:
            first = await anext(events)
            await send({"type": "http.response.start", "status": 200, "headers": self.raw_headers})
            body = {"type": "http.response.body", "more_body": True}
            await send({**body, "body": frame(self.media_type, first)})
            async for event in events:
                await send({**body, "body": frame(self.media_type, event)})
        await send({"type": "http.response.body", "body": b"", "more_body": False})


async def _disconnect(receive: Receive, scope: anyio.CancelScope) -> None:
    """Cancel ``scope`` when the client disconnects (the body was read before)."""
    while (await receive())["type"] != "http.disconnect":
        pass
    scope.cancel()


# The OpenAPI ``responses`` entry of the stream's 200.
_MODELS = {
    "accepted": "Accepted",
    "progress": "Progress",
    "path": "PlanResult",
    "command": "TimedTwist",
    "done": "StreamDone",
    "error": "ErrorReply",
}
OPENAPI_200: dict[str, Any] = {
    "description": "the plan's events, in order: accepted, progress (at most every "
    "100 ms), path, command (one per control tick, when the plan succeeded and asked "
    "for commands), then done, or error in place of what would follow. Each event's "
    "data is a JSON object: " + ", ".join(f"{name}: {_MODELS[name]}" for name in EVENTS),
    "content": {
        SSE: {
            "schema": {"type": "string"},
            "example": 'event: accepted\ndata: {"kind":"accepted","request_id":"r1",...}\n\n',
        },
        NDJSON: {
            "schema": {"type": "string"},
            "example": '{"event":"accepted","data":{"kind":"accepted","request_id":"r1",...}}\n',
        },
    },
}

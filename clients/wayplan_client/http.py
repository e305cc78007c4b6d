"""HTTP clients on httpx: :class:`HttpClient` (blocking) and :class:`AsyncHttpClient`.

Both speak ``docs/http.md``: ``POST /v1/plan`` (``plan_png`` asks it for the plan's
picture with ``Accept: image/png``), ``POST /v1/plan/stream`` (``plan_events``, read as
NDJSON), ``POST /v1/validate-path``, ``POST /v1/step``, ``GET /v1/planners``,
``GET /v1/avoiders`` and ``GET /v1/maps``. An error reply (or a stream's ``error``
event) raises :class:`~wayplan_client.errors.WayplanError` with the service's code; a
connection failure raises it with ``UNAVAILABLE`` and a timeout with ``TIMEOUT``.
"""

from __future__ import annotations

import gzip
import json
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import httpx
from pydantic import BaseModel, TypeAdapter

from wayplan.models import (
    AvoiderInfo,
    BuiltinMapInfo,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    StepRequest,
    StepResult,
    StreamDone,
    TimedTwist,
    ValidatePathRequest,
    ValidatePathResult,
)
from wayplan.transports.zenoh.protocol import Accepted, Progress
from wayplan_client import _requests
from wayplan_client.errors import PROTOCOL, TIMEOUT, UNAVAILABLE, WayplanError

T = TypeVar("T")

DEFAULT_URL = "http://127.0.0.1:8000"
_PLANNERS = TypeAdapter(list[PlannerInfo])
_MAPS = TypeAdapter(list[BuiltinMapInfo])
_AVOIDERS = TypeAdapter(list[AvoiderInfo])
JSON = "application/json"
PNG = "image/png"
NDJSON = "application/x-ndjson"
STREAM = "/v1/plan/stream"
StreamItem = Accepted | Progress | PlanResult | TimedTwist | StreamDone
_STREAM_MODELS: dict[str, type[BaseModel]] = {
    "accepted": Accepted,
    "progress": Progress,
    "path": PlanResult,
    "command": TimedTwist,
    "done": StreamDone,
}
# Compressing costs ~10 ms per MB of JSON; below this a body goes as it is.
GZIP_MIN_BYTES = 256 * 1024


@dataclass(frozen=True, slots=True)
class PlanPicture:
    """A plan drawn by the service (``POST /v1/plan`` with ``Accept: image/png``): the
    PNG bytes and the result's numbers from the ``X-Wayplan-*`` headers."""

    png: bytes
    status: str
    cost: float | None
    length_m: float | None
    expanded: int
    planning_time_ms: float

    @classmethod
    def from_response(cls, response: httpx.Response) -> PlanPicture:
        if response.headers.get("content-type", "").split(";")[0] != PNG:
            raise WayplanError(
                PROTOCOL, f"asked for {PNG}, got {response.headers.get('content-type')!r}"
            )
        headers = response.headers

        def number(name: str) -> float | None:
            value = headers.get(name)
            return None if value is None else float(value)

        return cls(
            png=response.content,
            status=headers.get("x-wayplan-status", ""),
            cost=number("x-wayplan-cost"),
            length_m=number("x-wayplan-length-m"),
            expanded=int(headers.get("x-wayplan-expanded", "0")),
            planning_time_ms=number("x-wayplan-planning-time-ms") or 0.0,
        )


class _Calls:
    """What both clients share: building the request and reading the reply."""

    def __init__(self, *, compress: bool) -> None:
        self.compress = compress

    def post_args(self, path: str, payload: bytes, *, accept: str = JSON) -> dict[str, Any]:
        headers = {"Content-Type": JSON, "Accept": accept}
        if self.compress and len(payload) >= GZIP_MIN_BYTES:
            payload = gzip.compress(payload, compresslevel=1)
            headers["Content-Encoding"] = "gzip"
        return {"method": "POST", "url": path, "content": payload, "headers": headers}

    @staticmethod
    def check(response: httpx.Response) -> None:
        """Raise the error of a reply that is not a 200 (its body read)."""
        if response.status_code != 200:
            raise WayplanError.from_body(response.content, http_status=response.status_code)

    @classmethod
    def parse(cls, response: httpx.Response, adapter: type[BaseModel] | TypeAdapter | None) -> Any:
        """The reply as ``adapter`` reads it; with ``adapter`` None, as a PlanPicture."""
        cls.check(response)
        if adapter is None:
            return PlanPicture.from_response(response)
        if isinstance(adapter, TypeAdapter):
            return adapter.validate_json(response.content)
        return adapter.model_validate_json(response.content)


def _event(line: str) -> StreamItem:
    """One NDJSON line of a plan stream as its model; an ``error`` event raises."""
    try:
        message = json.loads(line)
        name, data = message["event"], message["data"]
        if name == "error":
            raise WayplanError.from_body(json.dumps(data).encode())
        return _STREAM_MODELS[name].model_validate(data)  # type: ignore[return-value]
    except (ValueError, KeyError, TypeError) as exc:
        raise WayplanError(PROTOCOL, f"unexpected stream line {line[:200]!r}: {exc}") from None


def _ended_early() -> WayplanError:
    return WayplanError(PROTOCOL, "the plan stream ended before its done event")


def _transport_error(exc: httpx.TransportError, url: str) -> WayplanError:
    if isinstance(exc, httpx.TimeoutException):
        return WayplanError(TIMEOUT, f"no reply from {url}: {exc}")
    return WayplanError(UNAVAILABLE, f"cannot reach {url}: {exc}")


class HttpClient:
    """Blocking client. ``compress=True`` gzips request bodies of 256 KiB and more."""

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        *,
        timeout_s: float = 30.0,
        compress: bool = False,
        client: httpx.Client | None = None,
    ) -> None:
        self.base_url = base_url
        self._calls = _Calls(compress=compress)
        self._own = client is None
        self._http = client or httpx.Client(base_url=base_url, timeout=timeout_s)

    def plan(self, request: PlanRequest | dict | None = None, /, **fields: Any) -> PlanResult:
        """Plan a path: a PlanRequest, a dict of its fields, or the fields as keywords."""
        return self._post("/v1/plan", _requests.body(request, fields), PlanResult)

    def plan_png(self, request: PlanRequest | dict | None = None, /, **fields: Any) -> PlanPicture:
        """Plan and get the service's picture of the plan (grid maps), as ``plan`` takes it."""
        return self._post("/v1/plan", _requests.body(request, fields), None, accept=PNG)

    def plan_events(
        self, request: PlanRequest | dict | None = None, /, **fields: Any
    ) -> Iterator[StreamItem]:
        """Plan on ``POST /v1/plan/stream`` and yield its events as they come: Accepted,
        Progress, the PlanResult (without ``commands.commands``), a TimedTwist per
        command, then StreamDone. Closing the iterator early (or leaving its loop)
        closes the connection, which cancels the plan and its commands on the service."""
        args = self._calls.post_args(STREAM, _requests.body(request, fields), accept=NDJSON)
        try:
            with self._http.stream(**args) as response:
                if response.status_code != 200:
                    response.read()
                    self._calls.check(response)
                for line in response.iter_lines():
                    if line:
                        item = _event(line)
                        yield item
                        if isinstance(item, StreamDone):
                            return
        except httpx.TransportError as exc:
            raise _transport_error(exc, self.base_url) from exc
        raise _ended_early()

    def validate_path(
        self, request: ValidatePathRequest | dict | None = None, /, **fields: Any
    ) -> ValidatePathResult:
        return self._post("/v1/validate-path", _requests.body(request, fields), ValidatePathResult)

    def step(self, request: StepRequest | dict | None = None, /, **fields: Any) -> StepResult:
        """One online-avoider step; send ``result.state`` with the next one."""
        return self._post("/v1/step", _requests.body(request, fields), StepResult)

    def avoiders(self) -> list[AvoiderInfo]:
        return self._get("/v1/avoiders", _AVOIDERS)

    def planners(self) -> list[PlannerInfo]:
        return self._get("/v1/planners", _PLANNERS)

    def maps(self) -> list[BuiltinMapInfo]:
        return self._get("/v1/maps", _MAPS)

    def _post(self, path: str, payload: bytes, model: Any, *, accept: str = JSON) -> Any:
        try:
            response = self._http.request(**self._calls.post_args(path, payload, accept=accept))
        except httpx.TransportError as exc:
            raise _transport_error(exc, self.base_url) from exc
        return self._calls.parse(response, model)

    def _get(self, path: str, model: Any) -> Any:
        try:
            response = self._http.get(path)
        except httpx.TransportError as exc:
            raise _transport_error(exc, self.base_url) from exc
        return self._calls.parse(response, model)

    def close(self) -> None:
        if self._own:
            self._http.close()

    def __enter__(self) -> HttpClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AsyncHttpClient:
    """The same methods as :class:`HttpClient`, as coroutines."""

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        *,
        timeout_s: float = 30.0,
        compress: bool = False,
        client: httpx.AsyncClient | None = None,
    ) -> None:
        self.base_url = base_url
        self._calls = _Calls(compress=compress)
        self._own = client is None
        self._http = client or httpx.AsyncClient(base_url=base_url, timeout=timeout_s)

    async def plan(self, request: PlanRequest | dict | None = None, /, **fields: Any) -> PlanResult:
        return await self._post("/v1/plan", _requests.body(request, fields), PlanResult)

    async def plan_png(
        self, request: PlanRequest | dict | None = None, /, **fields: Any
    ) -> PlanPicture:
        return await self._post("/v1/plan", _requests.body(request, fields), None, accept=PNG)

    async def plan_events(
        self, request: PlanRequest | dict | None = None, /, **fields: Any
    ) -> AsyncIterator[StreamItem]:
        """As :meth:`HttpClient.plan_events`, an async iterator (``aclose`` ends it)."""
        args = self._calls.post_args(STREAM, _requests.body(request, fields), accept=NDJSON)
        try:
            async with self._http.stream(**args) as response:
                if response.status_code != 200:
                    await response.aread()
                    self._calls.check(response)
                async for line in response.aiter_lines():
                    if line:
                        item = _event(line)
                        yield item
                        if isinstance(item, StreamDone):
                            return
        except httpx.TransportError as exc:
            raise _transport_error(exc, self.base_url) from exc
        raise _ended_early()

    async def validate_path(
        self, request: ValidatePathRequest | dict | None = None, /, **fields: Any
    ) -> ValidatePathResult:
        return await self._post(
            "/v1/validate-path", _requests.body(request, fields), ValidatePathResult
        )

    async def step(self, request: StepRequest | dict | None = None, /, **fields: Any) -> StepResult:
        return await self._post("/v1/step", _requests.body(request, fields), StepResult)

    async def avoiders(self) -> list[AvoiderInfo]:
        return await self._get("/v1/avoiders", _AVOIDERS)

    async def planners(self) -> list[PlannerInfo]:
        return await self._get("/v1/planners", _PLANNERS)

    async def maps(self) -> list[BuiltinMapInfo]:
        return await self._get("/v1/maps", _MAPS)

    async def _post(self, path: str, payload: bytes, model: Any, *, accept: str = JSON) -> Any:
        try:
            response = await self._http.request(
                **self._calls.post_args(path, payload, accept=accept)
            )
        except httpx.TransportError as exc:
            raise _transport_error(exc, self.base_url) from exc
        return self._calls.parse(response, model)

    async def _get(self, path: str, model: Any) -> Any:
        try:
            response = await self._http.get(path)
        except httpx.TransportError as exc:
            raise _transport_error(exc, self.base_url) from exc
        return self._calls.parse(response, model)

    async def aclose(self) -> None:
        if self._own:
            await self._http.aclose()

    async def __aenter__(self) -> AsyncHttpClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

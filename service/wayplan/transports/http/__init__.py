"""HTTP transport: a FastAPI app that decodes a request, hands it to the engine on the
worker pool and encodes the reply.

- :mod:`.routes`: the endpoints (decode → engine on the pool → encode), nothing else;
- :mod:`.middleware`: request id and log line, body limit and gzip, error handlers;
- :mod:`.openapi`: error replies, request examples and the document's extras;
- :mod:`.app`: ``create_app(settings)`` and its lifespan (pool, warm-up, Zenoh).
"""

from wayplan.transports.http.app import create_app

__all__ = ["create_app"]

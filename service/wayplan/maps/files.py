"""Map files on disk -> wire map specs, for the CLI. Decoding stays in ``decode_map``.

The file is turned into the same spec a client would send, so a map loaded
from disk goes through exactly the checks a map sent over the wire does.
"""

from __future__ import annotations

import base64
import functools
import json
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from wayplan.errors import InvalidMap
from wayplan.maps.map_server import parse_yaml
from wayplan.models import ImageMap, MapServerMap, MapSpec, MovingAIMap


@functools.cache
def _spec_adapter() -> TypeAdapter[MapSpec]:
    """Built for the first JSON map file: a YAML, .map or image file does not need it."""
    return TypeAdapter(MapSpec)


EXTENSIONS = (".yaml", ".yml", ".map", ".pgm", ".png", ".json")


def _file_error(path: Path, problem: str, **details: Any) -> InvalidMap:
    return InvalidMap(f"map file {str(path)!r} {problem}", {"path": str(path), **details})


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise _file_error(path, "does not exist") from None
    except OSError as exc:
        raise _file_error(path, f"could not be read ({exc.strerror or exc})") from None


def _text(path: Path) -> str:
    try:
        return _read(path).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _file_error(path, f"is not UTF-8 text ({exc})") from None


def _errors(exc: ValidationError) -> list[dict[str, Any]]:
    """Pydantic's errors without inputs (a map's whole data list) or context objects."""
    return [
        {"loc": list(err["loc"]), "msg": err["msg"], "type": err["type"]}
        for err in exc.errors(include_url=False, include_context=False, include_input=False)
    ]


def _summary(exc: ValidationError) -> str:
    first = exc.errors(include_url=False, include_input=False)[0]
    where = ".".join(str(part) for part in first["loc"]) or "(root)"
    return f"{exc.error_count()} error(s), first at {where}: {first['msg']}"


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _map_server(path: Path) -> MapServerMap:
    text = _text(path)
    params = parse_yaml(text)
    if params.image is None:
        raise _file_error(path, "(map_server YAML): 'image' is missing", field="image")
    image = Path(params.image)
    if not image.is_absolute():  # map_server resolves it against the YAML's folder
        image = path.parent / image
    return MapServerMap(kind="map_server", yaml=text, image=_b64(_read(image)))


def _json(path: Path) -> MapSpec:
    try:
        doc = json.loads(_text(path))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise _file_error(path, f"is not valid JSON ({exc})") from None
    try:
        return _spec_adapter().validate_python(doc)
    except ValidationError as exc:
        raise _file_error(
            path, f"is not a valid map spec: {_summary(exc)}", errors=_errors(exc)
        ) from None


def load_map_file(path: str | Path) -> MapSpec:
    """Read a map file into a wire spec, choosing the format by extension.

    ``.yaml``/``.yml``: map_server YAML plus the image it names (relative to the
    YAML's folder); ``.map``: Moving AI; ``.pgm``/``.png``: a bare image with the
    ``image`` kind's defaults; ``.json``: a map spec, or a ``nav_msgs/OccupancyGrid``
    message dump (``info`` + ``data``, read as a ``ros_occupancy_grid`` map exactly as
    one sent over the wire).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return _map_server(path)
    if suffix == ".map":
        return MovingAIMap(kind="movingai", text=_text(path))
    if suffix in (".pgm", ".png"):
        return ImageMap(kind="image", image=_b64(_read(path)))
    if suffix == ".json":
        return _json(path)
    raise _file_error(
        path, f"has unknown extension {suffix!r}; expected one of {', '.join(EXTENSIONS)}"
    )

"""Pixel decoding for map images: PGM (binary P5 and plain P2) and PNG.

Pure decoding, no map semantics: the result is an 8-bit luminance array (and
an alpha array when the image has one) in the image's own row order, top row
first. The header is read on its own first (:func:`read_header`) so a caller
can refuse an oversized image before any pixel is decoded.

PGM is parsed here rather than through Pillow so that truncated files, a bad
maxval or 16-bit samples give precise errors; PNG goes through Pillow.
"""

from __future__ import annotations

import io
import re
import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from wayplan.errors import InvalidMap, MapTooLarge
from wayplan.maps._common import quote

if TYPE_CHECKING:
    from PIL import Image

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PGM_MAGICS = {b"P5": False, b"P2": True}  # magic -> plain (ASCII) raster
MAX_PGM_MAXVAL = 65535
_MAX_TOKEN_DIGITS = 10  # no PGM needs a dimension, maxval or sample beyond 10 digits
# Whitespace and '#' comments (to the end of the line) may precede every header token;
# the token itself is matched to one byte past the longest allowed, never further.
_PGM_TOKEN = re.compile(rb"(?:\s|#[^\r\n]*)*([^\s#]{0,%d})" % (_MAX_TOKEN_DIGITS + 1))
_WHITESPACE = b" \t\n\r\v\f"
# Byte classes of a plain raster: 1 digit, 2 whitespace, 0 anything else.
_DIGIT, _SPACE = 1, 2
_RASTER_CLASS = np.zeros(256, dtype=np.uint8)
_RASTER_CLASS[np.frombuffer(b"0123456789", dtype=np.uint8)] = _DIGIT
_RASTER_CLASS[np.frombuffer(_WHITESPACE, dtype=np.uint8)] = _SPACE
_RASTER_CLASS.flags.writeable = False


@dataclass(frozen=True, slots=True)
class ImageHeader:
    """What the first bytes of an image file say about it."""

    format: Literal["pgm", "png"]
    width: int
    height: int
    plain: bool = False  # PGM P2 (ASCII samples)
    maxval: int = 255  # PGM only
    raster_offset: int = 0  # PGM only: where the samples start


def read_header(data: bytes) -> ImageHeader:
    """Identify a PGM or PNG and read its size without touching the pixels."""
    if data[:2] in PGM_MAGICS:
        return _read_pgm_header(data)
    if data[:8] == PNG_SIGNATURE:
        return _read_png_header(data)
    raise InvalidMap(
        f"image is neither a PGM (P5/P2) nor a PNG file (starts with {data[:8]!r})",
        {"field": "image"},
    )


def decode_pixels(data: bytes, header: ImageHeader) -> tuple[np.ndarray, np.ndarray | None]:
    """Luminance (uint8, height x width, top row first) and alpha (uint8 or None)."""
    if header.format == "pgm":
        return _decode_pgm(data, header), None
    return _decode_png(data, header)


# ------------------------------------------------------------------------ PGM


def _pgm_int(data: bytes, pos: int, name: str) -> tuple[int, int]:
    """The next header token as a decimal integer, and the offset just after it."""
    match = _PGM_TOKEN.match(data, pos)
    token = match.group(1) if match else b""
    if not token:
        raise InvalidMap(f"PGM header is truncated: no {name}", {"field": "image"})
    if not token.isdigit() or len(token) > _MAX_TOKEN_DIGITS:
        raise InvalidMap(
            f"PGM header: {name} {quote(token, _MAX_TOKEN_DIGITS)} is not a decimal integer "
            f"of at most {_MAX_TOKEN_DIGITS} digits",
            {"field": "image"},
        )
    return int(token), match.end()


def _read_pgm_header(data: bytes) -> ImageHeader:
    plain = PGM_MAGICS[data[:2]]
    width, pos = _pgm_int(data, 2, "width")
    height, pos = _pgm_int(data, pos, "height")
    maxval, pos = _pgm_int(data, pos, "maxval")
    if width == 0 or height == 0:
        raise InvalidMap(f"PGM header: size {width} x {height} is empty", {"field": "image"})
    if not 1 <= maxval <= MAX_PGM_MAXVAL:
        raise InvalidMap(
            f"PGM header: maxval {maxval} is outside 1..{MAX_PGM_MAXVAL}", {"field": "image"}
        )
    # Exactly one whitespace byte separates maxval from the raster.
    if pos >= len(data) or data[pos : pos + 1] not in _WHITESPACE:
        raise InvalidMap(
            "PGM header: maxval must be followed by one whitespace byte", {"field": "image"}
        )
    return ImageHeader("pgm", width, height, plain, maxval, pos + 1)


def _decode_pgm(data: bytes, header: ImageHeader) -> np.ndarray:
    read = _pgm_plain_samples if header.plain else _pgm_binary_samples
    samples = read(data, header)
    if int(samples.max()) > header.maxval:
        index = int(np.argmax(samples > header.maxval))
        raise InvalidMap(
            f"PGM pixel {int(samples[index])} at row {index // header.width}, column "
            f"{index % header.width} exceeds maxval {header.maxval}",
            {"field": "image"},
        )
    if header.maxval != 255:
        # round(v * 255 / maxval) in integers, so 16-bit and low-maxval images land on 0..255.
        wide = samples.astype(np.uint32)
        samples = (wide * 255 + header.maxval // 2) // header.maxval
    return samples.astype(np.uint8, copy=False).reshape(header.height, header.width)


def _pgm_binary_samples(data: bytes, header: ImageHeader) -> np.ndarray:
    count = header.width * header.height
    dtype = np.dtype(np.uint8) if header.maxval < 256 else np.dtype(">u2")
    needed = count * dtype.itemsize
    available = len(data) - header.raster_offset
    if available < needed:
        raise InvalidMap(
            f"PGM is truncated: {header.width} x {header.height} pixels need {needed} bytes "
            f"of raster, the file has {available}",
            {"field": "image", "expected": needed, "got": available},
        )
    return np.frombuffer(data, dtype=dtype, count=count, offset=header.raster_offset)


def _pgm_plain_samples(data: bytes, header: ImageHeader) -> np.ndarray:
    """The first ``width * height`` decimal samples of a plain raster, read with numpy.

    The bytes are classified through one lookup table and the digit runs found from
    the class changes, so no Python object is made per sample and memory stays a
    few bytes per raster byte whatever the tokens look like. A sample is at most
    :data:`_MAX_TOKEN_DIGITS` digits; anything but digits and whitespace before the
    last sample's end is an error, as is a sample glued to a non-space byte.
    """
    count = header.width * header.height
    raster = np.frombuffer(data, dtype=np.uint8, offset=header.raster_offset)
    digit = _RASTER_CLASS[raster] == _DIGIT
    # Runs of digits start where digit goes 0 -> 1 and end where it goes 1 -> 0.
    edges = np.flatnonzero(np.diff(digit, prepend=False, append=False))
    del digit
    starts, ends = edges[0::2][:count], edges[1::2][:count]
    # Everything up to the last sample used (and the byte after it) must be digits or space.
    scanned = int(ends[-1]) + 1 if len(starts) == count else len(raster)
    foreign = np.flatnonzero(_RASTER_CLASS[raster[:scanned]] == 0)
    if foreign.size:
        raise InvalidMap(
            f"PGM (P2) sample {quote(_token_around(raster, int(foreign[0])), 20)} is not a number",
            {"field": "image", "offset": header.raster_offset + int(foreign[0])},
        )
    if len(starts) < count:
        raise InvalidMap(
            f"PGM (P2) is truncated: {header.width} x {header.height} pixels need {count} "
            f"samples, the file has {len(starts)}",
            {"field": "image", "expected": count, "got": len(starts)},
        )
    lengths = ends - starts
    longest = int(lengths.max())
    if longest > _MAX_TOKEN_DIGITS:
        index = int(np.argmax(lengths))
        raise InvalidMap(
            f"PGM (P2) sample {index} has {longest} digits; the limit is {_MAX_TOKEN_DIGITS}",
            {"field": "image", "sample": index, "digits": longest},
        )
    # Horner's rule over digit positions: at most _MAX_TOKEN_DIGITS vectorised passes.
    samples = np.zeros(count, dtype=np.int64)
    for position in range(longest):
        has = lengths > position
        digits = raster[starts[has] + position].astype(np.int64) - ord("0")
        samples[has] = samples[has] * 10 + digits
    return samples


def _token_around(raster: np.ndarray, index: int) -> bytes:
    """The whitespace-delimited token holding byte ``index`` (at most 21 bytes of it)."""
    first, last = index, index + 1
    while first > 0 and index - first < 20 and raster[first - 1] not in _WHITESPACE:
        first -= 1
    while last < len(raster) and last - first < 21 and raster[last] not in _WHITESPACE:
        last += 1
    return bytes(raster[first:last])


# ------------------------------------------------------------------------ PNG


def _read_png_header(data: bytes) -> ImageHeader:
    # IHDR is always the first chunk: length (4), type (4), width (4), height (4).
    if len(data) < 24 or data[12:16] != b"IHDR":
        raise InvalidMap("PNG is truncated or has no IHDR chunk", {"field": "image"})
    width, height = struct.unpack(">II", data[16:24])
    if width == 0 or height == 0:
        raise InvalidMap(f"PNG size {width} x {height} is empty", {"field": "image"})
    return ImageHeader("png", width, height)


def _decode_png(data: bytes, header: ImageHeader) -> tuple[np.ndarray, np.ndarray | None]:
    from PIL import Image, UnidentifiedImageError  # a PGM map does not pay for Pillow

    try:
        with Image.open(io.BytesIO(data), formats=["PNG"]) as img:
            img.load()
            lum, alpha = _png_arrays(img)
    except UnidentifiedImageError:
        raise InvalidMap(
            "PNG could not be decoded: Pillow does not recognise it (truncated or corrupt?)",
            {"field": "image"},
        ) from None
    except Image.DecompressionBombError as exc:
        raise MapTooLarge(f"PNG is too large to decode: {exc}", {"field": "image"}) from None
    except MemoryError:
        raise
    except Exception as exc:  # Pillow raises OSError, SyntaxError, ValueError, zlib errors...
        raise InvalidMap(f"PNG could not be decoded: {exc}", {"field": "image"}) from None
    if lum.shape != (header.height, header.width):
        raise InvalidMap("PNG size differs from its IHDR chunk", {"field": "image"})
    return lum, alpha


def _png_arrays(img: Image.Image) -> tuple[np.ndarray, np.ndarray | None]:
    """Luminance and alpha from any Pillow mode.

    Colour becomes the plain mean of R, G and B, as map_server averages the
    channels (not the ITU luma weights ``convert("L")`` would use).
    """
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit greyscale
        wide = np.asarray(img).astype(np.int64).clip(0, 65535)
        return ((wide * 255 + 32767) // 65535).astype(np.uint8), None
    if "transparency" in img.info or img.mode not in ("L", "LA", "RGB", "RGBA"):
        img = img.convert("RGBA")
    pixels = np.asarray(img)
    if img.mode == "L":
        return pixels, None
    if img.mode == "LA":
        return pixels[..., 0].copy(), pixels[..., 1].copy()
    total = pixels[..., :3].sum(axis=2, dtype=np.uint16)
    lum = ((total + 1) // 3).astype(np.uint8)  # round(total / 3); thirds never tie
    return lum, (pixels[..., 3].copy() if img.mode == "RGBA" else None)

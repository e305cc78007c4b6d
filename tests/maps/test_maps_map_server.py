"""map_server and image kinds on images made here: encodings, modes, negate and alpha."""

from __future__ import annotations

import base64
import io

import numpy as np
import pytest
from PIL import Image
from pydantic import TypeAdapter

from wayplan.grid import Grid
from wayplan.maps import decode_map
from wayplan.models import MapSpec

SPEC = TypeAdapter(MapSpec)
MAX_CELLS = 1_000_000
RNG = np.random.default_rng(7)
# Every pixel value once plus the map_server classics, in a 16 x 20 image (rows differ).
PIXELS = np.concatenate([np.arange(256), [0, 205, 254, 255] * 16]).astype(np.uint8)
PIXELS = RNG.permutation(PIXELS).reshape(16, 20)


# ----------------------------------------------------------- image makers


def p5(pixels: np.ndarray, maxval: int = 255, comment: bool = True) -> bytes:
    h, w = pixels.shape
    header = f"P5\n{'# made in a test' + chr(10) if comment else ''}{w} {h}\n{maxval}\n"
    dtype = ">u2" if maxval > 255 else np.uint8
    return header.encode() + pixels.astype(dtype).tobytes()


def p2(pixels: np.ndarray, maxval: int = 255) -> bytes:
    h, w = pixels.shape
    rows = "\n".join(" ".join(str(int(v)) for v in row) for row in pixels)
    return f"P2\n# plain\n{w} {h}\n# another comment\n{maxval}\n{rows}\n".encode()


def png(array: np.ndarray, mode: str | None = None, **save: object) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array, mode=mode).save(buffer, format="PNG", **save)
    return buffer.getvalue()


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode()


def image_grid(data: bytes, **params: object) -> Grid:
    grid = decode_map(
        SPEC.validate_python({"kind": "image", "image": b64(data), **params}), max_cells=MAX_CELLS
    )
    assert isinstance(grid, Grid)
    return grid


# -------------------------------------------------------- reference rules


def reference_occupancy_cost(value: int, lethal: int = 100) -> int:
    if value == -1:
        return 255
    return 254 if value >= lethal else round(value * 252 / lethal)


def reference_cost(
    v: int, mode: str = "trinary", negate: bool = False, occ: float = 0.65, free: float = 0.25
) -> int:
    """rosmaps/SOURCE.md's rules for one pixel, written out plainly."""
    if mode == "raw":
        return 255 if v > 100 else reference_occupancy_cost(v)
    p = v / 255 if negate else (255 - v) / 255
    if p >= occ:
        return 254
    if p <= free:
        return 0
    if mode == "trinary":
        return 255
    return reference_occupancy_cost(round((p - free) / (occ - free) * 100))


def expected(pixels: np.ndarray, **rule: object) -> np.ndarray:
    """Costs in grid order (flipped: the image's last row is row 0)."""
    lut = np.array([reference_cost(v, **rule) for v in range(256)], np.uint8)
    return lut[pixels][::-1]


# ------------------------------------------------------------------ tests


def test_p5_p2_png_and_rgb_png_give_the_same_grid() -> None:
    reference = image_grid(p5(PIXELS))
    rgb = np.repeat(PIXELS[..., None], 3, axis=2)
    for data in (p5(PIXELS, comment=False), p2(PIXELS), png(PIXELS), png(rgb)):
        np.testing.assert_array_equal(image_grid(data).cost, reference.cost)
    np.testing.assert_array_equal(reference.cost, expected(PIXELS))


def test_16_bit_images_scale_to_8_bit() -> None:
    wide = PIXELS.astype(np.uint16) * 257  # 255 * 257 = 65535
    reference = image_grid(p5(PIXELS)).cost
    np.testing.assert_array_equal(image_grid(p5(wide, maxval=65535)).cost, reference)
    np.testing.assert_array_equal(image_grid(p2(wide, maxval=65535)).cost, reference)
    np.testing.assert_array_equal(image_grid(png(wide)).cost, reference)


def test_low_maxval_scales_to_8_bit() -> None:
    bits = (PIXELS > 127).astype(np.uint8)  # maxval 1: 0 black (occupied), 1 white (free)
    grid = image_grid(p5(bits, maxval=1))
    np.testing.assert_array_equal(grid.cost, np.where(bits, 0, 254).astype(np.uint8)[::-1])


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [False, True])
@pytest.mark.parametrize(("occ", "free"), [(0.65, 0.25), (0.65, 0.196), (0.9, 0.1)])
def test_modes_and_negate_follow_map_io(mode: str, negate: bool, occ: float, free: float) -> None:
    grid = image_grid(p5(PIXELS), mode=mode, negate=negate, occupied_thresh=occ, free_thresh=free)
    np.testing.assert_array_equal(
        grid.cost, expected(PIXELS, mode=mode, negate=negate, occ=occ, free=free)
    )


def test_mode_spot_values() -> None:
    row = np.array([[0, 205, 254, 100, 101, 127]], np.uint8)
    # 205 is p = 0.196: free under the default free_thresh 0.25 (tb3_sandbox uses 0.196).
    assert image_grid(p5(row)).cost.tolist() == [[254, 0, 0, 255, 255, 255]]
    assert image_grid(p5(row), free_thresh=0.196).cost[0, 1] == 255
    # raw: the pixel is the occupancy value; 100 is lethal, above 100 unknown.
    assert image_grid(p5(row), mode="raw").cost.tolist() == [[0, 255, 255, 254, 255, 255]]
    # scale, p(127) = 0.50196: round(100 * 0.25196 / 0.4) = 63 -> round(63 * 2.52) = 159
    assert image_grid(p5(row), mode="scale").cost[0, 5] == 159
    # negate swaps black and white.
    assert image_grid(p5(row), negate=True).cost[0, :3].tolist() == [0, 254, 254]


def test_alpha_below_255_is_unknown() -> None:
    alpha = np.full(PIXELS.shape, 255, np.uint8)
    alpha[::3, ::2] = 0
    alpha[1, 1] = 254
    reference = expected(PIXELS).copy()
    reference[alpha[::-1] < 255] = 255
    la = np.stack([PIXELS, alpha], axis=2)
    rgba = np.stack([PIXELS, PIXELS, PIXELS, alpha], axis=2)
    for data in (png(la, mode="LA"), png(rgba)):
        np.testing.assert_array_equal(image_grid(data).cost, reference)
        np.testing.assert_array_equal(image_grid(data, mode="scale").cost[alpha[::-1] < 255], 255)


def test_png_transparency_chunk_is_alpha() -> None:
    pixels = np.array([[0, 254], [254, 0]], np.uint8)
    grid = image_grid(png(pixels, transparency=0))  # black is fully transparent
    assert grid.cost.tolist() == [[0, 255], [255, 0]]


def test_colour_png_uses_the_mean_of_r_g_b() -> None:
    # Means: (255, 0, 0) -> 85, p = 0.667: lethal; (0, 255, 255) -> 170, p = 0.333: free.
    rgb = np.array([[[255, 0, 0], [0, 255, 255], [255, 255, 255]]], np.uint8)
    grid = image_grid(png(rgb), free_thresh=0.35)
    assert grid.cost.tolist() == [[254, 0, 0]]
    grid = image_grid(png(rgb), mode="raw")  # raw shows the luminance value itself
    assert grid.cost.tolist() == [[reference_occupancy_cost(85), 255, 255]]
    grey = np.array([[[30, 30, 30], [40, 50, 60], [99, 100, 101]]], np.uint8)
    assert image_grid(png(grey), mode="raw").cost.tolist() == [
        [reference_occupancy_cost(30), reference_occupancy_cost(50), reference_occupancy_cost(100)]
    ]


def test_map_server_spec_uses_yaml_parameters() -> None:
    yaml_text = (
        "image: x.pgm\nresolution: 0.1\norigin: [1.5, -2.0, 0.5]\nnegate: 1\n"
        "occupied_thresh: 0.9\nfree_thresh: 0.1\nmode: scale\n"
    )
    grid = decode_map(
        SPEC.validate_python({"kind": "map_server", "yaml": yaml_text, "image": b64(p5(PIXELS))}),
        max_cells=MAX_CELLS,
    )
    assert isinstance(grid, Grid)
    assert grid.resolution == 0.1
    assert (grid.origin.x, grid.origin.y, grid.origin.yaw) == (1.5, -2.0, 0.5)
    np.testing.assert_array_equal(
        grid.cost, expected(PIXELS, mode="scale", negate=True, occ=0.9, free=0.1)
    )


def test_map_server_defaults_to_trinary_and_accepts_bool_negate() -> None:
    yaml_text = (
        "resolution: 0.05\norigin: [0, 0, 0]\nnegate: false\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
    spec = SPEC.validate_python(
        {"kind": "map_server", "yaml": yaml_text, "image": b64(png(PIXELS))}
    )
    np.testing.assert_array_equal(decode_map(spec, max_cells=MAX_CELLS).cost, expected(PIXELS))


def test_base64_with_line_breaks_is_accepted() -> None:
    text = b64(p5(PIXELS))
    wrapped = "\n".join(text[i : i + 76] for i in range(0, len(text), 76))
    grid = decode_map(
        SPEC.validate_python({"kind": "image", "image": wrapped}), max_cells=MAX_CELLS
    )
    np.testing.assert_array_equal(grid.cost, expected(PIXELS))


def test_decoded_grid_is_read_only() -> None:
    grid = image_grid(p5(PIXELS))
    assert grid.cost.flags.c_contiguous and not grid.cost.flags.writeable

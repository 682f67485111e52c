"""ROS map_server maps: a YAML file naming an image (PGM/PNG) and its geometry.

Standard semantics: for a pixel of grey ``v``, ``p = (255 - v) / 255`` (or
``v / 255`` with ``negate: 1``); the cell is free if ``p < free_thresh``,
occupied if ``p > occupied_thresh`` and unknown in between.  For ground truth
unknown counts as obstacle.  The yaw of ``origin`` is not applied (map_server
itself does not rotate the image).
"""

import math
import os
from typing import Any, Dict, Tuple


from ..errors import InputError, did_you_mean
from ..yamlio import line_of, load_yaml
from . import raster
from .image import check_image_area, read_grey
from .model import World, bottom_left_start

REQUIRED = ("image", "resolution", "origin")
KNOWN = REQUIRED + ("negate", "occupied_thresh", "free_thresh", "mode")   # map_server's keys


def load_mapserver(path: str, resolution: float = 0.1) -> World:
    """Load a map_server YAML map as a world with cells of ``resolution`` metres.

    Raises:
        InputError: missing/ill-typed fields or image, naming file, line and field.
    """
    data, lines = load_yaml(path)
    if not isinstance(data, dict):
        raise InputError(path, "expected a mapping with image, resolution and origin", line=1)
    for key in data:
        if key not in KNOWN:
            raise InputError(path, f"unknown field{did_you_mean(key, KNOWN)} (expected: {', '.join(KNOWN)})",
                             line=line_of(lines, (key,)), field=str(key))
    for key in REQUIRED:
        if key not in data:
            raise InputError(path, "missing required field", line=line_of(lines, ()), field=key)

    def where(key: str) -> Dict[str, Any]:
        return {"line": line_of(lines, (key,)), "field": key}

    image = data["image"]
    if not isinstance(image, str) or not image:
        raise InputError(path, f"expected an image file name, got {image!r}", **where("image"))
    map_res = _number(path, data, "resolution", lines)
    if not map_res > 0:
        raise InputError(path, f"must be > 0, got {map_res!r}", **where("resolution"))
    origin = data["origin"]
    if (not isinstance(origin, list) or len(origin) not in (2, 3)
            or not all(_is_number(v) for v in origin)):
        raise InputError(path, f"expected [x, y, yaw] in metres, got {origin!r}", **where("origin"))
    negate = data.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise InputError(path, f"expected 0 or 1, got {negate!r}", **where("negate"))
    occ_t = _number(path, data, "occupied_thresh", lines, 0.65)
    free_t = _number(path, data, "free_thresh", lines, 0.196)
    for key, value in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        if not 0.0 <= value <= 1.0:
            raise InputError(path, f"must be in [0, 1], got {value!r}", **where(key))
    if free_t > occ_t:
        raise InputError(path, "free_thresh must not exceed occupied_thresh", **where("free_thresh"))

    image_path = image if os.path.isabs(image) else os.path.join(os.path.dirname(path), image)
    grey = read_grey(image_path, source=path, **where("image")).astype(float)
    check_image_area(path, grey.shape, map_res, line=where("resolution")["line"])
    p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    free = p < free_t  # unknown and occupied are both obstacles in the truth
    occ = raster.resample_occupied(raster.image_to_world_rows(~free), map_res, map_res, resolution)
    grid = raster.grid_from_occupied(occ, resolution, (float(origin[0]), float(origin[1])))
    try:
        start = bottom_left_start(grid)
    except InputError as exc:
        raise InputError(path, exc.message) from None
    name = os.path.splitext(os.path.basename(path))[0]
    return World(name=name, truth=grid, starts=[], operator_start=start, source=path)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number(path: str, data: Dict[str, Any], key: str, lines: Dict[Tuple[Any, ...], int],
            default: Any = None) -> float:
    value = data.get(key, default)
    if not _is_number(value):
        raise InputError(path, f"expected a number, got {value!r}",
                         line=line_of(lines, (key,)), field=key)
    return float(value)

"""Plain bitmap worlds (PNG or PGM) with a given metres-per-pixel scale.

Convention (shared/maps/MAPS.md): a pixel is free iff its grey value is >= 250;
anything darker, including the grey 205 "unknown" of ROS maps, is an obstacle.
The bottom image row is world y = 0, the left column x = 0.  Robots and the
operator start at the free cell nearest the bottom-left corner.

PGM files are taken to be SLAM maps: their free space is additionally cleaned
with a 3x3 binary opening, which removes the one- and two-pixel-wide free
streaks that laser rays leave through windows and doorways (it also trims
free cells from sharp corners, about 5 % of the free area of willow_full.pgm).
"""

import os
from typing import Optional, Tuple

import numpy as np
from scipy import ndimage

from ..errors import InputError
from . import raster
from .model import MAX_AREA_M2, World, bottom_left_start


def read_grey(path: str, line: Optional[int] = None, field: Optional[str] = None,
              source: Optional[str] = None) -> np.ndarray:
    """8-bit grey pixels of an image file, shape (h, w), image row order (row 0 at the top).

    Raises:
        InputError: missing or unreadable image (naming ``source``/``line``/``field``
        when the image is referenced from another file).
    """
    from PIL import Image, UnidentifiedImageError

    where = source or path
    if not os.path.isfile(path):
        raise InputError(where, f"image file not found: {path}", line=line, field=field)
    try:
        with Image.open(path) as img:
            img.load()
            if img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info):
                img = img.convert("RGBA").convert("L")
            else:
                img = img.convert("L")
            grey = np.asarray(img, dtype=np.uint8)
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise InputError(where, f"cannot read image {path}: {exc}", line=line, field=field) from None
    if grey.ndim != 2 or grey.size == 0:
        raise InputError(where, f"empty image {path}", line=line, field=field)
    return grey


def check_image_area(path: str, shape: Tuple[int, int], m_per_pixel: float, line: Optional[int] = None) -> None:
    """Refuse an image of ``shape`` (rows, columns) pixels whose area at
    ``m_per_pixel`` exceeds MAX_AREA_M2, the bound of a Stage world's size (a
    wrong scale would otherwise allocate gigabytes)."""
    area_m2 = shape[0] * shape[1] * m_per_pixel ** 2
    if area_m2 > MAX_AREA_M2:
        raise InputError(path, f"{shape[1]} x {shape[0]} pixels at {m_per_pixel:g} m/pixel cover "
                               f"{area_m2:.0f} m^2, more than {MAX_AREA_M2:g} m^2 (expected the metres per "
                               "pixel of the map)", line=line, field="resolution")


def open_free(free: np.ndarray) -> np.ndarray:
    """3x3 binary opening of the free space (removes thin laser streaks)."""
    return ndimage.binary_opening(free, structure=np.ones((3, 3), dtype=bool))


def image_occupied(grey: np.ndarray, clean_streaks: bool = False) -> np.ndarray:
    """World-order occupied mask of an image-order grey array."""
    free = ~raster.occupied_from_grey(grey)
    if clean_streaks:
        free = open_free(free)
    return raster.image_to_world_rows(~free)


def load_image_world(path: str, resolution: float = 0.1, image_resolution: float = 0.1,
                     origin: Tuple[float, float] = (0.0, 0.0)) -> World:
    """Load a plain PNG/PGM as a world (see the module docstring for the convention)."""
    if not 0 < image_resolution < float("inf"):
        raise InputError("<cli>", f"image resolution must be a finite number > 0, got {image_resolution!r}",
                         field="image_resolution")
    grey = read_grey(path)
    check_image_area(path, grey.shape, image_resolution)
    clean = os.path.splitext(path)[1].lower() == ".pgm"
    occ = raster.resample_occupied(image_occupied(grey, clean), image_resolution,
                                   image_resolution, resolution)
    grid = raster.grid_from_occupied(occ, resolution, origin)
    try:
        start = bottom_left_start(grid)
    except InputError as exc:
        raise InputError(path, exc.message) from None
    name = os.path.splitext(os.path.basename(path))[0]
    return World(name=name, truth=grid, starts=[], operator_start=start, source=path)

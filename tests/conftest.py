"""Shared fixtures: small worlds drawn here, and the location of ../shared."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def shared_path(*parts: str) -> Path:
    """A file under ../shared, or skip the test with the reason."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not found: ../shared (public maps and notes) is not beside this clone")
    return path


def draw_rooms(width_m: float = 20.0, height_m: float = 12.0, res: float = 0.1) -> np.ndarray:
    """A small indoor world: two rooms, a corridor, a dead end. True = free.

    Shape (rows, cols) with row 0 at the bottom of the world.
    """
    h, w = int(round(height_m / res)), int(round(width_m / res))
    free = np.zeros((h, w), dtype=bool)

    def box(x0, y0, x1, y1, value=True):
        free[int(y0 / res):int(y1 / res), int(x0 / res):int(x1 / res)] = value

    box(0.5, 0.5, 8.0, 6.0)          # room A (start, bottom-left)
    box(8.0, 2.5, 13.0, 4.0)         # corridor
    box(13.0, 0.5, 19.5, 7.0)        # room B
    box(15.0, 7.0, 16.5, 11.5)       # dead end going up from room B
    box(2.0, 6.0, 3.5, 11.0)         # dead end going up from room A
    box(2.0, 9.5, 12.0, 11.0)        # ... which turns right (out of sight of A)
    return free


def write_png(path: Path, free: np.ndarray) -> Path:
    """Save a free mask as a PNG bitmap (white free, black wall; image top = world top)."""
    img = np.where(free[::-1], 255, 0).astype(np.uint8)
    Image.fromarray(img, mode="L").save(str(path))
    return path


@pytest.fixture
def rooms_png(tmp_path: Path) -> Path:
    return write_png(tmp_path / "rooms.png", draw_rooms())


@pytest.fixture
def rooms_world(rooms_png: Path):
    from flykites.world.model import load_world
    return load_world(str(rooms_png), image_resolution=0.1)


@pytest.fixture(scope="module")
def rooms_world_module(tmp_path_factory):
    """The rooms world, once per test module (for tests sharing one long run)."""
    from flykites.world.model import load_world
    png = write_png(tmp_path_factory.mktemp("rooms") / "rooms.png", draw_rooms())
    return load_world(str(png), image_resolution=0.1)

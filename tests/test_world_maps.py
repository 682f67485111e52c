"""map_server YAML maps, plain images, and the shared external maps."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from flykites.errors import InputError
from flykites.world.info import world_info
from flykites.world.model import load_world

SHARED_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "maps"


def _pgm(path: Path, grey: np.ndarray) -> None:
    """Write an image-order (row 0 at the top) grey array."""
    Image.fromarray(grey.astype(np.uint8), mode="L").save(path)


def _slam_like() -> np.ndarray:
    """40x50 pixels: unknown (205) outside, a free room with a wall, a 1-pixel laser streak."""
    grey = np.full((40, 50), 205, dtype=np.uint8)
    grey[5:35, 5:45] = 254           # free room
    grey[4, 4:46] = grey[35, 4:46] = 0
    grey[4:36, 4] = grey[4:36, 45] = 0
    grey[5:35, 25] = 0               # inner wall
    grey[20, 45:50] = 254            # a streak through the wall (1 pixel wide)
    return grey


def test_mapserver_yaml(tmp_path: Path):
    _pgm(tmp_path / "m.pgm", _slam_like())
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    world = load_world(str(tmp_path / "m.yaml"), resolution=0.05)
    g = world.truth
    assert g.shape == (40, 50) and g.origin == (-1.0, 2.0)
    assert set(np.unique(g.data).tolist()) <= {0, 100}
    # Free: the room less the inner wall, plus the streak (no cleaning for map_server maps).
    assert g.free.sum() == 30 * 40 - 30 + 5
    # Image row 0 is the top: the bottom image row (unknown) is grid row 0.
    assert g.data[0].min() == 100 and g.data[39 - 20, 47] == 0
    assert world.starts == []
    cell = g.cell_of(world.operator_start)
    assert g.data[cell] == 0 and cell[0] < 10 and cell[1] < 10   # bottom-left


def test_mapserver_negate_and_thresholds(tmp_path: Path):
    grey = np.array([[0, 50, 128, 200, 255]] * 4, dtype=np.uint8)
    _pgm(tmp_path / "n.png", grey)
    (tmp_path / "n.yaml").write_text("image: n.png\nresolution: 1.0\norigin: [0, 0, 0]\nnegate: 1\n"
                                     "free_thresh: 0.3\noccupied_thresh: 0.6\n")
    g = load_world(str(tmp_path / "n.yaml"), resolution=1.0).truth
    # negate: p = v/255; free iff p < 0.3, i.e. v < 76.5
    assert list(g.data[0]) == [0, 0, 100, 100, 100]


def test_mapserver_resampled_conservatively(tmp_path: Path):
    _pgm(tmp_path / "m.pgm", _slam_like())
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    g = load_world(str(tmp_path / "m.yaml"), resolution=0.1).truth
    assert g.shape == (20, 25)
    assert g.data[:, 12].min() == 100   # the 1-pixel inner wall survives coarsening


@pytest.mark.parametrize("text, line, field", [
    ("image: m.pgm\nresolution: 0.05\n", 1, "origin"),
    ("image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n", 2, "resolution"),
    ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", 2, "resolution"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, zero, 0]\n", 3, "origin"),
    ("image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", 1, "image"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 2\n", 4, "free_thresh"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 3\n", 4, "negate"),
    ("image: m.pgm\nresolution: 0.1\n  origin: [0, 0\n", 3, None),
    ("image: m.pgm\nresolutoin: 0.1\norigin: [0, 0, 0]\n", 2, "resolutoin"),     # misspelt: not ignored
    ("image: m.pgm\nresolution: 500\norigin: [0, 0, 0]\n", 2, "resolution"),     # 1000 km x 800 km
])
def test_mapserver_errors(tmp_path: Path, text: str, line: int, field):
    _pgm(tmp_path / "m.pgm", _slam_like())
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_world(str(path))
    assert err.value.line == line and err.value.field == field


def test_plain_png(tmp_path: Path):
    grey = np.zeros((30, 40), dtype=np.uint8)
    grey[2:28, 2:38] = 255
    grey[10:20, 10:12] = 252            # near white counts as free
    grey[5:8, 30:33] = 249              # just too dark: obstacle
    _pgm(tmp_path / "p.png", grey)
    world = load_world(str(tmp_path / "p.png"), image_resolution=0.2)
    g = world.truth
    assert g.shape == (60, 80) and g.resolution == 0.1
    assert g.free.sum() == 4 * (26 * 36 - 9)
    x, y = world.operator_start
    assert 0.4 <= x <= 0.8 and 0.4 <= y <= 0.8   # nearest the bottom-left with clearance


def test_pgm_streaks_removed(tmp_path: Path):
    _pgm(tmp_path / "s.pgm", _slam_like())
    png = tmp_path / "s.png"
    _pgm(png, _slam_like())
    g_pgm = load_world(str(tmp_path / "s.pgm")).truth
    g_png = load_world(str(png)).truth
    assert g_png.data[39 - 20, 47] == 0       # a PNG is taken as drawn
    assert g_pgm.data[39 - 20, 47] == 100     # the PGM streak is opened away
    assert g_pgm.free.sum() == 30 * 40 - 30   # and nothing else of the room is lost


def test_bad_image(tmp_path: Path):
    (tmp_path / "x.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="cannot read image"):
        load_world(str(tmp_path / "x.png"))
    with pytest.raises(InputError, match="not found"):
        load_world(str(tmp_path / "y.pgm"))


def _shared(name: str) -> Path:
    path = SHARED_MAPS / name
    if not path.exists():
        pytest.skip(f"shared map {path} is absent (../shared/maps not laid out here)")
    return path


@pytest.mark.parametrize("name, area, rel", [
    ("cave_fingers.png", 1841.0, 0.02),
    ("emporium_vasche.png", 1685.0, 0.02),
    # MAPS.md gives 1156 m^2 of grey >= 250; the 3x3 opening removes the streaks and
    # trims corners, leaving about 1096 m^2 (5 % less).
    ("willow_full.pgm", 1156.0, 0.06),
])
def test_shared_maps(name: str, area: float, rel: float):
    world = load_world(str(_shared(name)))
    info = world_info(world, robots=8)
    assert info["free_area_m2"] == pytest.approx(area, rel=rel)
    assert info["reachable_area_m2"] <= info["free_area_m2"]
    assert len(info["start_cells"]) == 8
    x, y = world.operator_start
    w, h = world.truth.size_m
    assert x < w / 3 and y < h / 3   # bottom-left region


def test_shared_cave_single_region():
    info = world_info(load_world(str(_shared("cave_fingers.png"))), robots=1)
    assert info["components"] == 1
    assert info["reachable_area_m2"] == pytest.approx(1841.0, rel=0.01)

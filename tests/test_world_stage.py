"""Stage worldfile reader: the project's worlds, round trip, include/define, errors."""

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from flykites.errors import InputError
from flykites.grid import Grid
from flykites.world.generate import write_stage_world
from flykites.world.model import load_world
from flykites.world.stage import parse_worldfile_text, tokenize

REPO = Path(__file__).resolve().parents[1]
WORLDS = sorted((REPO / "worlds").glob("*.world"))


def _png(path: Path, free: np.ndarray) -> None:
    """Write a world-order free mask (row 0 at the bottom) as a bitmap."""
    Image.fromarray(np.where(free[::-1], 255, 0).astype(np.uint8), mode="L").save(path)


def _room(h: int = 40, w: int = 60) -> np.ndarray:
    free = np.zeros((h, w), dtype=bool)
    free[2:-2, 2:-2] = True
    free[10:30, 30:32] = False          # an inner wall
    return free


@pytest.fixture
def room(tmp_path: Path) -> Path:
    _png(tmp_path / "room.png", _room())
    return tmp_path


def _write(folder: Path, text: str, name: str = "w.world") -> str:
    path = folder / name
    path.write_text(text)
    return str(path)


FLOOR = 'floorplan ( bitmap "room.png" size [6 4 1] pose [3 2 0 0] )\n'


def test_project_worlds_parse():
    assert WORLDS, "worlds/ holds no .world file"
    for path in WORLDS:
        world = load_world(str(path))
        assert len(world.starts) == 8
        assert world.start_names == [f"robot_{i}" for i in range(1, 9)]
        assert world.sensor_range_m == 10.0
        vals = set(np.unique(world.truth.data).tolist())
        assert vals <= {0, 100}
        for xy in world.starts:
            assert world.truth.data[world.truth.cell_of(xy)] == 0
        # All robots start near the bottom-left corner, 0.4-0.6 m from a neighbour.
        pts = np.array(world.starts)
        assert pts.max() < 6.0
        d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
        np.fill_diagonal(d, np.inf)
        assert np.all(d.min(axis=1) >= 0.4 - 1e-9) and np.all(d.min(axis=1) <= 0.6 + 1e-9)


def test_round_trip(tmp_path: Path):
    rng = np.random.default_rng(3)
    data = np.where(rng.random((37, 53)) < 0.2, 100, 0).astype(np.int8)
    data[5:9, 5:9] = 0
    grid = Grid(data, 0.1, (-1.5, 2.0))
    starts = [(-0.85, 2.65), (-0.35, 2.65)]
    write_stage_world(str(tmp_path / "rt.world"), grid, starts, "rt", sensor_range_m=7.5)
    assert (tmp_path / "rt.png").exists()
    world = load_world(str(tmp_path / "rt.world"))
    np.testing.assert_array_equal(world.truth.data, data)
    assert world.truth.origin == pytest.approx((-1.5, 2.0), abs=1e-9)
    assert world.starts == starts
    assert world.start_names == ["robot_1", "robot_2"]
    assert world.sensor_range_m == 7.5
    assert world.operator_start == starts[0]


def test_bitmap_scaled_and_centred(room: Path):
    world = load_world(_write(room, FLOOR + 'position ( name "r" pose [1 1 0 0] )\n'))
    g = world.truth
    assert g.shape == (40, 60) and g.origin == pytest.approx((0.0, 0.0))
    assert g.free.sum() == _room().sum()
    # Size twice the bitmap extent: each pixel covers 2x2 cells at 0.1 m.
    world = load_world(_write(room, 'floorplan ( bitmap "room.png" size [12 8] pose [0 0 0 0] )\n'))
    assert world.truth.shape == (80, 120)
    assert world.truth.origin == pytest.approx((-6.0, -4.0))
    assert world.truth.free.sum() == 4 * _room().sum()
    # Coarser grid: conservative (a cell with any obstacle pixel is occupied).
    coarse = load_world(_write(room, FLOOR), resolution=0.2).truth
    assert coarse.shape == (20, 30)
    assert coarse.data[10, 15] == 100   # holds part of the 2-pixel inner wall


def test_grey_threshold(tmp_path: Path):
    grey = np.full((10, 10), 255, dtype=np.uint8)
    grey[0, 0] = 250        # still free
    grey[0, 1] = 249        # obstacle
    grey[0, 2] = 205        # ROS unknown grey: obstacle
    Image.fromarray(grey, mode="L").save(tmp_path / "g.png")
    world = load_world(_write(tmp_path, 'floorplan ( bitmap "g.png" size [1 1] pose [0.5 0.5 0 0] )'))
    top = world.truth.data[-1]
    assert list(top[:4]) == [0, 100, 100, 0]


def test_include_define_and_inheritance(room: Path):
    (room / "inc").mkdir()
    (room / "inc" / "robot.inc").write_text(
        '# robot model\n'
        'define laser2d ranger ( sensor ( range [ 0.02 8.5 ] ) )\n'
        'define bot position ( size [0.3 0.3 0.2] laser2d ( ) )\n')
    (room / "map.inc").write_text(
        'include "inc/robot.inc"\n'
        'define mymap model ( color "gray" boundary 1 )\n'
        'define floorplan mymap ( size [6 4 1] )\n')
    text = ('include "map.inc"\n'
            'resolution 0.02\n'
            'window ( size [ 600 400 ] center [0 0] scale 20 )\n'
            'floorplan ( bitmap "room.png" pose [3 2 0 0] )\n'
            'define scout bot ( color "red" )\n'
            'scout ( name "a" pose [1.0 1.0 0 0] )\n'
            'bot ( name "b" pose [1.5 1.0 0 0] )\n'
            'position ( name "operator" pose [2.0 1.0 0 0] )\n')
    world = load_world(_write(room, text))
    assert world.truth.shape == (40, 60)          # size inherited from the define
    assert world.starts == [(1.0, 1.0), (1.5, 1.0)]
    assert world.start_names == ["a", "b"]
    assert world.operator_start == (2.0, 1.0)
    assert world.sensor_range_m == 8.5
    # boundary 1 closes the map border
    assert world.truth.data[0, :].min() == 100 and world.truth.data[:, -1].min() == 100


def test_unknown_statements_ignored(room: Path):
    text = ('# header\nresolution 0.02\ninterval_sim 100\nspeedup -1\nthreads 2\npaused 0\n'
            'window ( size [1 1] center [0 0] rotate [0 0] scale 1 show_data 1 )\n'
            'camera ( range [0.2 8] )\nfiducial ( )\ngripper ( )\nblobfinder ( colors ["red"] )\n'
            'model ( name "box" size [0.5 0.5 0.5] pose [5 3 0 0] color "blue" )\n'
            'block ( points 3 point[0] [0 0] point[1] [1 0] point[2] [0 1] z [0 1] )\n'
            + FLOOR)
    world = load_world(_write(room, text))
    assert world.truth.shape == (40, 60)
    assert world.sensor_range_m is None


def test_tokenizer_lines_and_index_words():
    toks = tokenize('a 1 # c\n\n  point[0] [1 2] "x y"\n', "t")
    assert [(t.kind, t.value, t.line) for t in toks] == [
        ("word", "a", 1), ("word", "1", 1), ("word", "point[0]", 3), ("[", "[", 3),
        ("word", "1", 3), ("word", "2", 3), ("]", "]", 3), ("string", "x y", 3)]


@pytest.mark.parametrize("text, line, field", [
    ("floorplan ( bitmap \"room.png\" size [6 4] )\nrobotx ( pose [1 1 0 0] )\n", 2, "robotx"),
    ("define a b ( )\n", 1, "b"),
    ("\n\nfloorplan ( bitmap \"nope.png\" size [6 4] )\n", 3, "bitmap"),
    ("floorplan\n(\n bitmap \"room.png\"\n pose [3 2 0 0]\n)\n", 1, "size"),
    ("floorplan ( bitmap \"room.png\" size [6 4]\n\nposition ( pose [1 1 0 0] )\n", 1, "floorplan"),
    ("floorplan ( bitmap \"room.png\" size [6 4 ) \n", 1, "size"),
    ("floorplan ( bitmap \"room.png\" size [6 4] ) )\n", 1, None),
    ("floorplan ( bitmap \"room.png\" size [6 4] ) ]\n", 1, None),
    ("# c\nfloorplan ( bitmap \"room.png size [6 4] )\n", 2, None),
    (FLOOR + "\nposition ( name \"r\"\n pose [3.05 2.0 0 0] )\n", 4, "pose"),    # inside the wall
    (FLOOR + "position ( name \"r\" pose [30 1 0 0] )\n", 2, "pose"),            # outside the map
    (FLOOR + "position ( name \"r\" pose [0.05 0.05 0 0] )\n", 2, "pose"),       # border obstacle
    ("floorplan ( bitmap \"room.png\" size [6 x] )\n", 1, "size"),
    ("floorplan ( bitmap \"room.png\" size [6 4] pose [3 2 0 0.5] )\n", 1, "pose"),
    ("floorplan ( bitmap \"room.png\" size [6 4] pose [3 2] )\n", 1, "pose"),
    ("include \"missing.inc\"\n", 1, "include"),
    ("\nname\n", 2, "name"),
])
def test_malformed(room: Path, text: str, line: int, field):
    path = _write(room, text)
    with pytest.raises(InputError) as err:
        load_world(path)
    assert err.value.path == path
    assert err.value.line == line
    assert err.value.field == field


def test_no_floorplan(room: Path):
    path = _write(room, 'position ( name "r" pose [1 1 0 0] )\n')
    with pytest.raises(InputError, match="no floorplan"):
        load_world(path)


def test_error_in_included_file_names_it(room: Path):
    (room / "bad.inc").write_text("define ok model ( )\n\nok ( size [1 2 )\n")
    path = _write(room, 'include "bad.inc"\n' + FLOOR)
    with pytest.raises(InputError) as err:
        load_world(path)
    assert err.value.path.endswith("bad.inc") and err.value.line == 3


def test_include_cycle(room: Path):
    (room / "a.inc").write_text('include "b.inc"\n')
    (room / "b.inc").write_text('\ninclude "a.inc"\n')
    path = _write(room, 'include "a.inc"\n' + FLOOR)
    with pytest.raises(InputError, match="cycle") as err:
        load_world(path)
    assert err.value.path.endswith("b.inc") and err.value.line == 2


def test_not_text(room: Path):
    path = room / "bin.world"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError):
        load_world(str(path))


def test_unknown_extension(tmp_path: Path):
    with pytest.raises(InputError, match="unknown world format"):
        load_world(str(tmp_path / "x.txt"))


WORDS = ["floorplan", "position", "define", "include", "bitmap", "size", "pose", "name",
         "ranger", "sensor", "range", "foo", "model", "(", ")", "[", "]", '"', '"room.png"',
         "1", "-2.5", "x", "#", "\n", " ", "point[0]"]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(max_size=200),
                 st.lists(st.sampled_from(WORDS), max_size=40).map(" ".join)))
def test_fuzz_parser_raises_only_input_error(text: str):
    try:
        parse_worldfile_text(text, "<fuzz>")
    except InputError:
        pass


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    """One folder for every fuzz example (a module-scoped fixture: hypothesis
    runs the test body many times per fixture), removed with pytest's own."""
    folder = tmp_path_factory.mktemp("stage-fuzz")
    _png(folder / "room.png", _room())
    return folder


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.binary(max_size=200),
                 st.lists(st.sampled_from(WORDS), max_size=40).map(lambda w: " ".join(w).encode())))
def test_fuzz_loader_raises_only_input_error(fuzz_dir: Path, raw: bytes):
    path = os.path.join(fuzz_dir, "fuzz.world")
    with open(path, "wb") as handle:
        handle.write(raw)
    try:
        load_world(path)
    except InputError:
        pass

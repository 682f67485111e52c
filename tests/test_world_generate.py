"""Generators of the cave and the emporium, the committed worlds and their task files."""

import argparse
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from flykites.world import raster
from flykites.world.cli import add_world_commands
from flykites.world.generate import generate_cave, generate_emporium
from flykites.world.info import relays_needed, world_info
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks

REPO = Path(__file__).resolve().parents[1]
WORLDS = REPO / "worlds"


def _components(free: np.ndarray) -> int:
    """Free regions for a 0.3 m robot: erosion by its radius, then 8-connected labels."""
    trav = raster.traversable(free, 0.1, 0.15)
    return ndimage.label(trav, structure=np.ones((3, 3), bool))[1]


def _widths(free: np.ndarray) -> np.ndarray:
    """Local passage widths (m): twice the obstacle distance on the distance ridges."""
    d = ndimage.distance_transform_edt(free)
    ridge = (d == ndimage.maximum_filter(d, size=3)) & free & (d > 2)
    return 2 * d[ridge] * 0.1


@pytest.fixture(scope="module")
def cave0():
    return generate_cave(0)


@pytest.fixture(scope="module")
def emporium0():
    return generate_emporium(0)


def test_cave_shape_area_connectivity(cave0):
    grid, start = cave0
    assert grid.size_m == pytest.approx((65.0, 57.0))
    area = grid.free.sum() * 0.01
    assert 1900 * 0.9 <= area <= 1900 * 1.1
    assert _components(grid.free) == 1
    assert start[0] < 5 and start[1] < 5 and grid.data[grid.cell_of(start)] == 0
    w = _widths(grid.free)
    assert 1.0 <= np.percentile(w, 10) and np.percentile(w, 75) <= 3.3
    # A few loops: rock islands enclosed by tunnels (rock components off the border).
    rock, n = ndimage.label(~grid.free)
    border = set(np.unique(np.concatenate([rock[0], rock[-1], rock[:, 0], rock[:, -1]]))) - {0}
    assert n - len(border) >= 2


def test_cave_deterministic_and_seeded(cave0):
    grid, start = cave0
    again, start2 = generate_cave(0)
    np.testing.assert_array_equal(grid.data, again.data)
    assert start == start2
    other, _ = generate_cave(1)
    assert (other.data != grid.data).mean() > 0.1


def test_cave_scale_two_has_more_tunnels_not_wider():
    grid, start = generate_cave(7, scale=2.0)
    small, _ = generate_cave(7)
    assert grid.size_m == pytest.approx((130.0, 114.0))
    area = grid.free.sum() * 0.01
    assert 4 * 1900 * 0.9 <= area <= 4 * 1900 * 1.1
    assert _components(grid.free) == 1
    assert np.median(_widths(grid.free)) == pytest.approx(np.median(_widths(small.free)), rel=0.2)


def test_emporium_shape_area_connectivity(emporium0):
    grid, start = emporium0
    assert grid.size_m == pytest.approx((60.0, 50.0))
    area = grid.free.sum() * 0.01
    assert 1700 * 0.9 <= area <= 1700 * 1.1
    assert _components(grid.free) == 1
    assert start[0] < 5 and start[1] < 5
    # Many rooms: free pockets bounded by walls, counted as components of the
    # free space after closing every door (erode by 0.8 m, wider than any wall gap).
    rooms = ndimage.label(raster.traversable(grid.free, 0.1, 0.8))[1]
    assert rooms >= 20


def test_emporium_deterministic(emporium0):
    grid, _ = emporium0
    np.testing.assert_array_equal(grid.data, generate_emporium(0)[0].data)
    assert (generate_emporium(1)[0].data != grid.data).mean() > 0.05


def test_committed_worlds_match_generator(cave0, emporium0):
    for name, (grid, _) in (("cave", cave0), ("emporium", emporium0)):
        path = WORLDS / f"{name}.world"
        assert "seed=0" in path.read_text()
        world = load_world(str(path))
        np.testing.assert_array_equal(world.truth.data, grid.data)
        assert world.truth.origin == pytest.approx((0.0, 0.0))
        assert len(world.starts) == 8


@pytest.mark.parametrize("name, count", [("cave", 5), ("emporium", 4)])
def test_task_files(name: str, count: int):
    world = load_world(str(WORLDS / f"{name}.world"))
    tasks = load_tasks(str(WORLDS / f"{name}.tasks.yaml"), world)
    assert len(tasks) == count
    clear = raster.clearance_m(world.truth.free, world.truth.resolution)
    for t in tasks:
        assert 30 <= t.duration_s <= 90
        assert clear[world.truth.cell_of(t.location)] >= 0.4 - 1e-9
    info = world_info(world, tasks)
    relays = [t["relays_from_start"] for t in info["tasks"]]
    assert all(r is not None for r in relays)
    assert sum(r > 7 for r in relays) >= 2
    # Spread over the map: pairwise at least 8 m apart.
    pts = np.array([t.location for t in tasks])
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    assert d[np.triu_indices(len(tasks), 1)].min() >= 8.0
    # The public function agrees with the table within one relay (greedy from the other end).
    t = tasks[int(np.argmax(relays))]
    direct = relays_needed(world, world.operator_start, t.location)
    assert abs(direct - max(relays)) <= 1


def test_cli_generate(tmp_path: Path):
    parser = argparse.ArgumentParser()
    add_world_commands(parser.add_subparsers(dest="command"))
    out = tmp_path / "e.world"
    args = parser.parse_args(["world", "generate", "emporium", "--seed", "3", "--out", str(out)])
    assert args.func(args) == 0
    world = load_world(str(out))
    np.testing.assert_array_equal(world.truth.data, generate_emporium(3)[0].data)
    assert len(world.starts) == 8
    args = parser.parse_args(["world", "info", str(out), "--json"])
    assert args.func(args) == 0


@pytest.mark.parametrize("argv, expect", [
    (["world", "generate", "cave", "--seed", "0", "--scale", "0.1", "--out", "{d}/g.world"], "--scale"),
    (["world", "generate", "cave", "--seed", "0", "--scale", "inf", "--out", "{d}/g.world"], "--scale"),
    (["world", "generate", "cave", "--seed", "-1", "--out", "{d}/g.world"], "--seed"),
    (["world", "generate", "cave", "--seed", "0", "--out", "{d}/adir.world"], "is a folder"),
    (["world", "info", "{d}/c.world", "--resolution", "inf"], "resolution"),
    (["world", "info", "{d}/c.world", "--resolution", "0.001"], "resolution"),
])
def test_cli_world_values_out_of_range_exit_2_in_one_line(tmp_path: Path, capsys, argv, expect):
    """A scale too small for the generator once looped for ever; a negative seed,
    an infinite or a millimetre resolution ended in a traceback."""
    from flykites.cli import main
    (tmp_path / "adir.world").mkdir()
    world = Path(__file__).resolve().parents[1] / "worlds" / "cave.world"
    try:
        code = main([a.replace("{d}/c.world", str(world)).replace("{d}", str(tmp_path)) for a in argv])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and expect in err, err
    assert not (tmp_path / "g.world").exists()


def test_a_small_scale_ends_when_the_map_is_full():
    """At the smallest scale the tunnels cannot hold the target area: widening
    stops once nothing more can be carved (it looped for ever at scale 0.1)."""
    grid, start = generate_cave(0, scale=0.2)
    assert grid.free.any() and grid.free[grid.cell_of(start)]

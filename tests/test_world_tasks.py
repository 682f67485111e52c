"""Task files: loading, validation errors with line numbers, random tasks, relays."""

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flykites.errors import InputError
from flykites.grid import Grid
from flykites.world.info import relays_needed, world_info
from flykites.world.model import World
from flykites.world.tasks import TaskSpec, load_tasks, load_tasks_beside, random_tasks, save_tasks, tasks_file_beside


def _world() -> World:
    """20 m x 10 m: a border wall and a pillar at x 9-11 m, y 3-7 m."""
    data = np.zeros((100, 200), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[30:70, 90:110] = 100
    return World("t", Grid(data, 0.1, (0.0, 0.0)), [], (1.0, 1.0), "<t>")


def _write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "t.tasks.yaml"
    path.write_text(text)
    return str(path)


GOOD = ("tasks:\n"
        "  - {id: 1, location: [5.0, 5.0], priority: 2, duration_s: 60}\n"
        "  - id: 7\n"
        "    location: [15, 2.5]\n"
        "    priority: 0.5\n"
        "    duration_s: 30\n")


def test_load_good(tmp_path: Path):
    tasks = load_tasks(_write(tmp_path, GOOD), _world())
    assert tasks == [TaskSpec(1, (5.0, 5.0), 2.0, 60.0), TaskSpec(7, (15.0, 2.5), 0.5, 30.0)]
    assert load_tasks(_write(tmp_path, "tasks: []\n")) == []


def test_save_load_round_trip(tmp_path: Path):
    tasks = [TaskSpec(3, (1.25, 8.75), 1.0, 45.0), TaskSpec(4, (18.05, 2.35), 2.5, 90.0)]
    path = str(tmp_path / "rt.yaml")
    save_tasks(path, tasks, comment="two tasks\nfor a test")
    assert Path(path).read_text().startswith("# two tasks\n# for a test\n")
    assert load_tasks(path, _world()) == tasks


@pytest.mark.parametrize("text, line, field", [
    (GOOD.replace("    priority: 0.5\n", ""), 3, "priority"),                 # missing field
    (GOOD.replace("id: 7", "id: seven"), 3, "id"),                           # wrong type
    (GOOD.replace("id: 7", "id: 1.5"), 3, "id"),
    (GOOD.replace("id: 7", "id: true"), 3, "id"),
    (GOOD.replace("id: 7", "id: -1"), 3, "id"),                              # -1 means "no task"
    (GOOD.replace("id: 7", "id: 2147483648"), 3, "id"),                      # beyond the messages' int32
    (GOOD.replace("duration_s: 30", "duration_s: -30"), 6, "duration_s"),    # negative duration
    (GOOD.replace("duration_s: 30", "duration_s: 0"), 6, "duration_s"),
    (GOOD.replace("priority: 2,", "priority: 0,"), 2, "priority"),
    (GOOD.replace("priority: 0.5", "priority: high"), 5, "priority"),
    (GOOD.replace("[15, 2.5]", "[25, 2.5]"), 4, "location"),                 # outside the map
    (GOOD.replace("[15, 2.5]", "[15, -0.5]"), 4, "location"),
    (GOOD.replace("[5.0, 5.0]", "[10.0, 5.0]"), 2, "location"),              # on the pillar
    (GOOD.replace("[15, 2.5]", "[15, 0.05]"), 4, "location"),                # on the border wall
    (GOOD.replace("[15, 2.5]", "[15]"), 4, "location"),
    (GOOD.replace("[15, 2.5]", "[15, x]"), 4, "location"),
    (GOOD.replace("[15, 2.5]", "{x: 1, y: 2}"), 4, "location"),
    (GOOD.replace("id: 7", "id: 1"), 3, "id"),                               # duplicate id
    (GOOD.replace("    duration_s: 30\n", "    duration_s: 30\n    colour: red\n"), 7, "colour"),
    (GOOD + "  - just a string\n", 7, "tasks"),
    ("tasks:\n  - {id: 1, location: [5.0, 5.0], priority: 2, duration_s: 60\n", 3, None),  # truncated
    ("tasks:\n  - {id: 1\n  - ]]]\n", 3, None),                                            # garbage
    ("\n\n- 1\n- 2\n", 3, "tasks"),
    ("tasks: 5\n", 1, "tasks"),
    ("task:\n  - {id: 1}\n", 1, "tasks"),
    ("tasks: []\nextra: 1\n", 2, "extra"),
])
def test_errors_name_line_and_field(tmp_path: Path, text: str, line: int, field):
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_tasks(path, _world())
    assert err.value.path == path
    assert err.value.line == line
    assert err.value.field == field


def test_missing_or_binary_file(tmp_path: Path):
    with pytest.raises(InputError, match="cannot read"):
        load_tasks(str(tmp_path / "none.yaml"))
    path = tmp_path / "b.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(InputError):
        load_tasks(str(path))


def test_without_world_only_format_is_checked(tmp_path: Path):
    tasks = load_tasks(_write(tmp_path, GOOD.replace("[15, 2.5]", "[500, -3]")))
    assert tasks[1].location == (500.0, -3.0)


def test_random_tasks_deterministic_spread_and_valid(tmp_path: Path):
    world = _world()
    a = random_tasks(world, 4, seed=5, min_separation_m=4.0)
    assert a == random_tasks(world, 4, seed=5, min_separation_m=4.0)
    assert len({t.id for t in a}) == 4
    free = world.truth.free
    for t in a:
        r, c = world.truth.cell_of(t.location)
        assert free[r - 4:r + 5, c - 4:c + 5].all()        # >= 0.4 m from every wall
        assert 30 <= t.duration_s <= 90 and 1 <= t.priority <= 3
    pts = np.array([t.location for t in a] + [world.operator_start])
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    assert d[np.triu_indices(len(pts), 1)].min() >= 4.0
    path = str(tmp_path / "r.yaml")
    save_tasks(path, a)
    assert load_tasks(path, world) == a
    with pytest.raises(InputError, match="fit"):
        random_tasks(world, 50, seed=0, min_separation_m=8.0)


def test_relays_needed_counts_line_of_sight_hops():
    world = _world()
    # Same side of the pillar, 4 m apart: direct link.
    assert relays_needed(world, (2.0, 5.0), (6.0, 5.0)) == 0
    # 14 m along an open line: anchors every 5 m (at 7 m and 12 m) -> 2 relays.
    assert relays_needed(world, (2.0, 1.5), (16.0, 1.5)) == 2
    assert relays_needed(world, (2.0, 1.5), (16.0, 1.5), link_range_m=3.0) == 4
    # Around the pillar the path bends: more relays than the straight distance needs.
    n_around = relays_needed(world, (8.0, 5.0), (12.0, 5.0), link_range_m=5.0)
    assert n_around is not None and n_around >= 1
    # Symmetric line of sight and unreachable targets.
    sealed = World("s", Grid(np.where(np.arange(50)[None, :] == 25, 100, 0).repeat(20, 0).astype(np.int8),
                             0.1, (0.0, 0.0)), [], (0.5, 0.5), "<s>")
    assert relays_needed(sealed, (0.5, 1.0), (4.5, 1.0)) is None


def test_world_info_keys_and_areas():
    world = _world()
    tasks = [TaskSpec(1, (14.05, 1.05), 1.0, 30.0), TaskSpec(2, (10.0, 5.0), 1.0, 30.0)]
    info = world_info(world, tasks, robots=8)
    assert info["cells"] == [100, 200] and info["width_m"] == 20.0 and info["height_m"] == 10.0
    assert info["free_area_m2"] == pytest.approx((98 * 198 - 800) * 0.01)
    assert info["reachable_area_m2"] == pytest.approx(info["free_area_m2"])
    assert info["components"] == 1
    assert len(info["start_cells"]) == 8
    first, second = info["tasks"]
    assert first["reachable"] and first["relays_from_start"] == 2   # 13 m straight: anchors every 5 m
    assert not second["reachable"] and second["relays_from_start"] is None   # on the pillar


def test_start_positions():
    world = _world()
    pts = world.start_positions(8)
    assert len(pts) == 8 and pts == world.start_positions(8)
    clear_ok = [world.truth.free[r - 2:r + 3, c - 2:c + 3].all()
                for r, c in (world.truth.cell_of(p) for p in pts)]
    assert all(clear_ok)
    a = np.array(pts)
    d = np.hypot(a[:, None, 0] - a[None, :, 0], a[:, None, 1] - a[None, :, 1])
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 0.5 - 1e-9 and d.min(axis=1).max() <= 0.6
    assert np.hypot(a[:, 0] - 1.0, a[:, 1] - 1.0).max() < 2.0


def test_seeded_start_positions_move_the_spots_not_only_their_order():
    from flykites.comm import line_of_sight
    from flykites.world.model import START_JITTER_M
    world = _world()
    base = world.start_positions(8)
    assert world.start_positions(8, seed=0) == base
    runs = {seed: world.start_positions(8, seed=seed) for seed in (1, 2, 3)}
    assert runs[1] == world.start_positions(8, seed=1)            # reproducible
    for seed, pts in runs.items():
        a = np.array(pts)
        d = np.hypot(a[:, None, 0] - a[None, :, 0], a[:, None, 1] - a[None, :, 1])
        np.fill_diagonal(d, np.inf)
        assert d.min() >= 0.5 - 1e-9, seed
        assert all(world.truth.free[r - 2:r + 3, c - 2:c + 3].all()
                   for r, c in (world.truth.cell_of(p) for p in pts))
        # each point lies within the jitter of a seed-0 spot, and most left theirs
        near = [min(np.hypot(p[0] - q[0], p[1] - q[1]) for q in base) for p in pts]
        assert max(near) <= START_JITTER_M + 1e-9
        assert all(line_of_sight(~world.truth.free, world.truth.cell_of(p), world.truth.cell_of(base[0]))
                   for p in pts)
        assert len(set(pts) - set(base)) >= 4, seed
    assert len({tuple(sorted(pts)) for pts in runs.values()}) == 3    # three different sets of spots


KEYS = ["tasks", "id", "location", "priority", "duration_s", "-", ":", "[", "]", "{", "}", ",",
        "1", "-3", "2.5", "x", "\n", "  ", "null", "'", '"', "&a", "*a", "!!python/object", "? "]


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    """One folder for every fuzz example, removed with pytest's own temporary folders."""
    return tmp_path_factory.mktemp("task-fuzz")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode),
                 st.lists(st.sampled_from(KEYS), max_size=40).map(lambda w: " ".join(w).encode())))
def test_fuzz_task_loader_raises_only_input_error(fuzz_dir, raw: bytes):
    path = os.path.join(fuzz_dir, "fuzz.yaml")
    with open(path, "wb") as handle:
        handle.write(raw)
    try:
        load_tasks(path, _FUZZ_WORLD)
    except InputError:
        pass


_FUZZ_WORLD = _world()


def test_the_task_file_beside_a_world(tmp_path):
    world = tmp_path / "cave.world"
    world.write_text("")
    assert tasks_file_beside(str(world)) is None
    (tmp_path / "cave.tasks.yaml").write_text("tasks: []\n")
    assert tasks_file_beside(str(world)) == str(tmp_path / "cave.tasks.yaml")
    assert tasks_file_beside(str(tmp_path / "cave.png")) == str(tmp_path / "cave.tasks.yaml")
    with pytest.raises(InputError, match="no task file beside the world"):
        load_tasks_beside(str(tmp_path / "emporium.world"))
    assert load_tasks_beside(str(world)) == []


def test_a_task_in_a_sealed_room_is_never_seen_one_behind_a_window_is(tmp_path: Path):
    """Line of sight, not reachability: a task seen through a gap too narrow to
    drive is discovered (and then reported unservable); one in a sealed room
    holds a mission open to its time limit, so the command warns of it."""
    from flykites.grid import Grid
    from flykites.world.model import World
    from flykites.world.tasks import tasks_never_seen
    data = np.zeros((60, 120), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[:, 40] = 100                 # wall with a 0.2 m slit (no robot passes, the eye does)
    data[29:31, 40] = 0
    data[:, 80] = 100                 # a sealed room
    world = World("t", Grid(data, 0.1, (0.0, 0.0)), [(1.5, 3.0)], (1.0, 3.0), "<test>")
    tasks = [TaskSpec(1, (6.0, 3.0), 1.0, 10.0), TaskSpec(2, (10.0, 3.0), 1.0, 10.0)]
    assert tasks_never_seen(world, tasks, 0.15, 10.0) == [2]

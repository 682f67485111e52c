"""Bad input through the command line: one line on stderr naming the file, exit 2,
no traceback, no output folder; and fuzzed world and task files raise only InputError.

The command-line cases run as ``python -m flykites.cli run ...`` subprocesses
(started together by a module fixture) or, for the rest of the table, through
``flykites.cli.main`` in this process; each is checked by its own test.
"""

import os
import random
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Dict, List, NamedTuple, Tuple

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from tests.conftest import draw_rooms
from flykites.cli import main
from flykites.errors import InputError
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks

REPO = Path(__file__).resolve().parents[1]
CORPUS = Path(__file__).resolve().parent / "fuzz_corpus"


class Case(NamedTuple):
    """One bad-input run: files to write (name -> bytes), the run arguments
    (with ``{d}`` for the case folder), and the text the error line must hold."""

    files: Dict[str, bytes]
    args: List[str]
    expect: str


def _png_bytes(free: np.ndarray) -> bytes:
    import io
    buf = io.BytesIO()
    Image.fromarray(np.where(free[::-1], 255, 0).astype(np.uint8), mode="L").save(buf, format="PNG")
    return buf.getvalue()


ROOMS = _png_bytes(draw_rooms())
TINY = _png_bytes(np.pad(np.ones((8, 8), dtype=bool), 1))          # 0.8 m x 0.8 m of free space
BLACK = _png_bytes(np.zeros((30, 30), dtype=bool))
PGM_HEAD = b"P5\n200 100\n255\n"
WORLD = ('floorplan ( name "rooms" bitmap "rooms.png" size [20 12 1] pose [10 6 0 0] )\n'
         'position ( name "robot_1" pose [1 1 0 0] )\n').encode()
GOOD_TASKS = b"tasks:\n  - {id: 1, location: [17.0, 3.0], priority: 1, duration_s: 30}\n"
W = ["--world", "{d}/rooms.png"]          # a good world for task/config/fault cases


def _world(text: str) -> Dict[str, bytes]:
    return {"w.world": text.encode(), "rooms.png": ROOMS}


CASES: Dict[str, Case] = {
    # --- world files ---------------------------------------------------------------
    "world_binary": Case({"w.world": bytes(range(256)) * 4}, ["--world", "{d}/w.world"], "w.world"),
    "world_empty": Case({"w.world": b""}, ["--world", "{d}/w.world"], "w.world"),
    "world_truncated": Case({"w.world": WORLD[:40], "rooms.png": ROOMS}, ["--world", "{d}/w.world"],
                            "w.world"),
    "world_unclosed_paren": Case(_world('floorplan ( bitmap "rooms.png" size [20 12 1]\n'),
                                 ["--world", "{d}/w.world"], "w.world"),
    "world_bitmap_is_text": Case({"w.world": WORLD, "rooms.png": b"not an image\n"},
                                 ["--world", "{d}/w.world"], "w.world"),
    "world_negative_size": Case(_world('floorplan ( bitmap "rooms.png" size [-20 12 1] )\n'),
                                ["--world", "{d}/w.world"], "w.world"),
    "world_start_in_wall": Case(_world('floorplan ( bitmap "rooms.png" size [20 12 1] pose [10 6 0 0] )\n'
                                       'position ( name "robot_1" pose [0.05 0.05 0 0] )\n'),
                                ["--world", "{d}/w.world"], "w.world"),
    "world_negative_range": Case(_world('floorplan ( bitmap "rooms.png" size [20 12 1] pose [10 6 0 0] )\n'
                                        'position ( name "robot_1" pose [1 1 0 0] ranger ( sensor ( range [0 -5] ) ) )\n'),
                                 ["--world", "{d}/w.world"], "w.world:2: range"),
    "world_unknown_extension": Case({"w.txt": b"hello\n"}, ["--world", "{d}/w.txt"], "w.txt"),
    "world_missing": Case({}, ["--world", "{d}/nothere.world"], "nothere.world"),
    "png_is_text": Case({"m.png": b"P2 not really\n"}, ["--world", "{d}/m.png"], "m.png"),
    "png_truncated": Case({"m.png": ROOMS[: len(ROOMS) // 2]}, ["--world", "{d}/m.png"], "m.png"),
    "png_all_wall": Case({"m.png": BLACK}, ["--world", "{d}/m.png"], "m.png"),
    "pgm_truncated": Case({"m.pgm": PGM_HEAD + b"\xff" * 500}, ["--world", "{d}/m.pgm"], "m.pgm"),
    "pgm_bad_header": Case({"m.pgm": b"P5\n-3 x\n255\n\xff\xff"}, ["--world", "{d}/m.pgm"], "m.pgm"),
    "mapserver_binary": Case({"m.yaml": bytes(range(128, 256)) * 8}, ["--world", "{d}/m.yaml"], "m.yaml"),
    "mapserver_missing_image_field": Case({"m.yaml": b"resolution: 0.1\norigin: [0, 0, 0]\n"},
                                          ["--world", "{d}/m.yaml"], "m.yaml"),
    "mapserver_negative_resolution": Case(
        {"m.yaml": b"image: rooms.png\nresolution: -0.1\norigin: [0, 0, 0]\n", "rooms.png": ROOMS},
        ["--world", "{d}/m.yaml"], "m.yaml"),
    "mapserver_image_missing": Case({"m.yaml": b"image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"},
                                    ["--world", "{d}/m.yaml"], "m.yaml"),
    "mapserver_is_task_file": Case({"m.yaml": GOOD_TASKS}, ["--world", "{d}/m.yaml"], "m.yaml"),
    "world_is_directory": Case({"d.world/x": b""}, ["--world", "{d}/d.world"], "d.world"),
    # --- task files ----------------------------------------------------------------
    "tasks_png": Case({"rooms.png": ROOMS, "t.yaml": ROOMS}, W + ["--tasks", "{d}/t.yaml"], "t.yaml"),
    "tasks_truncated": Case({"rooms.png": ROOMS, "t.yaml": GOOD_TASKS[:50]}, W + ["--tasks", "{d}/t.yaml"],
                            "t.yaml"),
    "tasks_negative_priority": Case(
        {"rooms.png": ROOMS, "t.yaml": b"tasks:\n  - {id: 1, location: [17, 3], priority: -1, duration_s: 30}\n"},
        W + ["--tasks", "{d}/t.yaml"], "t.yaml:2: priority"),
    "tasks_outside_map": Case(
        {"rooms.png": ROOMS, "t.yaml": b"tasks:\n  - {id: 1, location: [170, 3], priority: 1, duration_s: 30}\n"},
        W + ["--tasks", "{d}/t.yaml"], "t.yaml:2: location"),
    "tasks_misspelt_field": Case(
        {"rooms.png": ROOMS, "t.yaml": b"tasks:\n  - {id: 1, locaton: [17, 3], priority: 1, duration_s: 30}\n"},
        W + ["--tasks", "{d}/t.yaml"], "t.yaml:2: locaton: unknown task field; did you mean 'location'?"),
    "tasks_empty_file": Case({"rooms.png": ROOMS, "t.yaml": b""}, W + ["--tasks", "{d}/t.yaml"], "t.yaml"),
    "random_tasks_too_many": Case({"rooms.png": ROOMS}, W + ["--random-tasks", "200"], "rooms.png"),
    # --- config files --------------------------------------------------------------
    "config_negative_speed": Case({"rooms.png": ROOMS, "c.yaml": b"robot_speed_mps: -0.6\n"},
                                  W + ["--config", "{d}/c.yaml"], "c.yaml:1: robot_speed_mps"),
    "config_zero_range": Case({"rooms.png": ROOMS, "c.yaml": b"flykites:\n  sensor_range_m: 0\n"},
                              W + ["--config", "{d}/c.yaml"], "c.yaml:2: sensor_range_m"),
    "config_unknown_key": Case({"rooms.png": ROOMS, "c.yaml": b"dt_s: 0.5\nwarp_speed: 9\n"},
                               W + ["--config", "{d}/c.yaml"], "c.yaml:2: warp_speed"),
    "config_misspelt_key": Case({"rooms.png": ROOMS, "c.yaml": b"robot_sped_mps: 0.5\n"},
                                W + ["--config", "{d}/c.yaml"],
                                "c.yaml:1: robot_sped_mps: unknown parameter; did you mean 'robot_speed_mps'?"),
    "config_wrong_type": Case({"rooms.png": ROOMS, "c.yaml": b"dt_s: fast\n"},
                              W + ["--config", "{d}/c.yaml"], "c.yaml:1: dt_s"),
    "config_png": Case({"rooms.png": ROOMS, "c.yaml": ROOMS}, W + ["--config", "{d}/c.yaml"], "c.yaml"),
    "config_nan": Case({"rooms.png": ROOMS, "c.yaml": b"link_range_m: .nan\n"},
                       W + ["--config", "{d}/c.yaml"], "c.yaml:1: link_range_m"),
    # --- fault files ---------------------------------------------------------------
    "faults_unknown_type": Case({"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: meteor, time_s: 3}\n"},
                                W + ["--faults", "{d}/f.yaml"], "f.yaml:2: type"),
    "faults_misspelt_type": Case({"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: robot_deth, robot: 1, time_s: 3}\n"},
                                 W + ["--faults", "{d}/f.yaml"], "f.yaml:2: type: unknown fault type 'robot_deth'; did you mean 'robot_death'?"),
    "faults_misspelt_field": Case(
        {"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: stuck, robot: 2, time_s: 4, duraton_s: 5}\n"},
        W + ["--faults", "{d}/f.yaml"], "f.yaml:2: duraton_s: unknown field for stuck; did you mean 'duration_s'?"),
    "faults_missing_field": Case({"rooms.png": ROOMS, "f.yaml": b"faults:\n  - type: robot_death\n    robot: 2\n"},
                                 W + ["--faults", "{d}/f.yaml"], "f.yaml:2: time_s"),
    "faults_p_out_of_range": Case({"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: message_loss, p: 1.5}\n"},
                                  W + ["--faults", "{d}/f.yaml"], "f.yaml:2: p"),
    "faults_negative_time": Case(
        {"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: robot_death, robot: 1, time_s: -4}\n"},
        W + ["--faults", "{d}/f.yaml"], "f.yaml:2: time_s"),
    "faults_robot_zero": Case(
        {"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: stuck, robot: 0, time_s: 4, duration_s: 5}\n"},
        W + ["--faults", "{d}/f.yaml"], "f.yaml:2: robot"),
    "faults_png": Case({"rooms.png": ROOMS, "f.yaml": ROOMS}, W + ["--faults", "{d}/f.yaml"], "f.yaml"),
    "faults_truncated": Case({"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: stuck, robot: 2, ti"},
                             W + ["--faults", "{d}/f.yaml"], "f.yaml"),
    # --- command-line values -------------------------------------------------------
    "robots_more_than_free_cells": Case({"m.png": TINY}, ["--world", "{d}/m.png", "--robots", "40"], "m.png"),
}

CASES.update({
    "world_huge_size": Case(_world('floorplan ( bitmap "rooms.png" size [1e5 1e5 1] )\n'),
                            ["--world", "{d}/w.world"], "w.world"),
    "tasks_deep_nesting": Case({"rooms.png": ROOMS, "t.yaml": b"tasks: " + b"[" * 5000 + b"]" * 5000 + b"\n"},
                               W + ["--tasks", "{d}/t.yaml"], "t.yaml"),
    "faults_robot_beyond_fleet": Case(
        {"rooms.png": ROOMS, "f.yaml": b"faults:\n  - {type: robot_death, robot: 9, time_s: 4}\n"},
        W + ["--robots", "3", "--time-limit", "1", "--faults", "{d}/f.yaml"], "f.yaml:2: robot"),
    "robots_zero": Case({"rooms.png": ROOMS}, W + ["--robots", "0"], "--robots"),
    "time_limit_negative": Case({"rooms.png": ROOMS}, W + ["--time-limit", "-5"], "--time-limit"),
    "time_limit_infinite": Case({"rooms.png": ROOMS}, W + ["--time-limit", "inf"], "--time-limit"),
    "image_metres_per_pixel_huge": Case({"rooms.png": ROOMS}, W + ["--resolution", "50"], "rooms.png: resolution"),
    "tasks_and_random_tasks": Case({"rooms.png": ROOMS, "t.yaml": GOOD_TASKS},
                                   W + ["--tasks", "{d}/t.yaml", "--random-tasks", "2"], "not both"),
    "resolution_for_a_world_file": Case(_world('floorplan ( bitmap "rooms.png" size [20 12 1] pose [10 6 0 0] )\n'),
                                        ["--world", "{d}/w.world", "--resolution", "0.05"], "--resolution"),
    "seed_negative": Case({"rooms.png": ROOMS}, W + ["--seed", "-1"], "--seed"),
    "bag_is_a_folder": Case({"rooms.png": ROOMS, "b.bag/x": b""}, W + ["--bag", "{d}/b.bag"],
                            "b.bag: --bag: is a folder"),
    "bag_below_a_file": Case({"rooms.png": ROOMS, "afile": b"x"}, W + ["--bag", "{d}/afile/m.bag"],
                             "--bag: "),
})
ALL_CASES = dict(CASES)


# These cases run as separate processes (one or more per loader); the others
# run in this process through flykites.cli.main, which takes
# the same path apart from the interpreter start (that costs ~0.7 s of CPU each).
SUBPROCESS = frozenset({
    "world_binary", "world_bitmap_is_text", "png_truncated", "pgm_truncated",
    "mapserver_negative_resolution", "tasks_png", "tasks_negative_priority", "config_zero_range",
    "faults_unknown_type", "robots_more_than_free_cells",
})
BASE_ARGS = ["run", "--quiet", "--time-limit", "20", "--robots", "2"]


class Outcome(NamedTuple):
    code: int
    stderr: str
    out_exists: bool
    leftovers: List[str]


def _prepare(root: Path, name: str, case: Case) -> Tuple[List[str], Path]:
    """Write the case's files under ``root/name``; returns (argv after 'flykites', out folder)."""
    folder = root / name
    folder.mkdir()
    for rel, data in case.files.items():
        target = folder / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    out = root / f"{name}-out"
    # Later options win in argparse, so a case may override --robots / --time-limit.
    args = BASE_ARGS + [a.replace("{d}", str(folder)) for a in case.args] + ["--out", str(out)]
    return args, out


def _leftovers(root: Path) -> List[str]:
    return [p for p in os.listdir(root) if p.startswith(".flykites-")]


def _run_process(root: Path, name: str, case: Case) -> Outcome:
    args, out = _prepare(root, name, case)
    proc = subprocess.run([sys.executable, "-m", "flykites.cli"] + args, capture_output=True, text=True,
                          timeout=120, cwd=str(root))
    return Outcome(proc.returncode, proc.stderr, out.exists(), _leftovers(root))


def _run_inline(root: Path, name: str, case: Case, capsys) -> Outcome:
    args, out = _prepare(root, name, case)
    capsys.readouterr()
    try:
        code = main(args)
    except SystemExit as exc:            # argparse errors
        code = int(exc.code or 0)
    return Outcome(code, capsys.readouterr().err, out.exists(), _leftovers(root))


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("bad_input")


@pytest.fixture(scope="module")
def outcomes(root) -> Dict[str, Outcome]:
    """The subprocess cases, all started at once (they mostly wait on imports)."""
    folder = root / "proc"
    folder.mkdir()
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {name: pool.submit(_run_process, folder, name, ALL_CASES[name]) for name in sorted(SUBPROCESS)}
        return {name: f.result() for name, f in futures.items()}


def _outcome(name: str, outcomes, root: Path, capsys) -> Outcome:
    if name in SUBPROCESS:
        return outcomes[name]
    folder = root / "inline"
    folder.mkdir(exist_ok=True)
    return _run_inline(folder, name, ALL_CASES[name], capsys)


def _check(outcome: Outcome, case: Case) -> None:
    lines = outcome.stderr.strip().splitlines()
    assert "Traceback" not in outcome.stderr, outcome.stderr[-2000:]
    assert outcome.code == 2, outcome.stderr
    assert len(lines) == 1, outcome.stderr
    assert lines[0].startswith("flykites: error: "), lines[0]
    assert case.expect in lines[0], lines[0]
    assert not outcome.out_exists
    assert not outcome.leftovers


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_one_line_exit_2(outcomes, root, capsys, name):
    _check(_outcome(name, outcomes, root, capsys), CASES[name])


def test_good_input_runs(tmp_path, capsys):
    """The same arguments with good files run (so the cases fail for their own reason)."""
    (tmp_path / "rooms.png").write_bytes(ROOMS)
    (tmp_path / "t.yaml").write_bytes(GOOD_TASKS)
    (tmp_path / "c.yaml").write_bytes(b"flykites:\n  robot_speed_mps: 0.5\n")
    (tmp_path / "f.yaml").write_bytes(b"faults:\n  - {type: message_loss, p: 0.1}\n"
                                      b"  - {type: robot_death, robot: 2, time_s: 3}\n")
    code = main(BASE_ARGS + ["--time-limit", "5", "--world", str(tmp_path / "rooms.png"),
                             "--tasks", str(tmp_path / "t.yaml"), "--config", str(tmp_path / "c.yaml"),
                             "--faults", str(tmp_path / "f.yaml")])
    assert code == 0, capsys.readouterr().err
    assert "rooms" in capsys.readouterr().out


# ----------------------------------------------------------------------------- fuzzing
# Seeds: the committed worlds/*.world and worlds/*.tasks.yaml, and the small
# corpus in tests/fuzz_corpus (an include, defines, block-style tasks).

def _seeds(pattern: str) -> List[Path]:
    return sorted((REPO / "worlds").glob(pattern)) + sorted(CORPUS.glob(pattern))


def _mutate(data: bytes, seed: int, edits: int) -> bytes:
    """``edits`` random byte edits (replace, insert, delete, duplicate a span, truncate)."""
    rng = random.Random(seed)
    buf = bytearray(data)
    specials = b'()[]"#{}:-,\n 0123456789.e-'
    for _ in range(edits):
        if not buf:
            buf.append(rng.choice(specials))
            continue
        i = rng.randrange(len(buf))
        op = rng.randrange(6)
        if op == 0:
            buf[i] = rng.randrange(256)
        elif op == 1:
            buf.insert(i, rng.choice(specials))
        elif op == 2:
            del buf[i]
        elif op == 3:
            j = min(len(buf), i + rng.randrange(1, 40))
            buf[i:i] = buf[i:j]
        elif op == 4:
            del buf[i:]
        else:
            buf[i] = rng.choice(specials)
    return bytes(buf)


FUZZ = settings(max_examples=100, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    """The seeds and the files they refer to, copied to a scratch folder."""
    if not _seeds("*.world") or not _seeds("*.tasks.yaml"):
        pytest.skip("no worlds/*.world or tests/fuzz_corpus seeds")
    folder = tmp_path_factory.mktemp("fuzz")
    for src in [REPO / "worlds", CORPUS]:
        for path in src.iterdir():
            if path.is_file():
                shutil.copy(path, folder / path.name)
    return folder


@pytest.fixture(scope="module")
def fuzz_worlds(fuzz_dir) -> Dict[str, object]:
    """Each seed world loaded once (task files are checked against their world)."""
    return {p.name.split(".")[0]: load_world(str(fuzz_dir / p.name)) for p in _seeds("*.world")}


@FUZZ
@given(pick=st.integers(0, 10 ** 6), seed=st.integers(0, 2 ** 32 - 1), edits=st.integers(1, 12))
def test_fuzzed_world_files_raise_only_input_error(fuzz_dir, pick, seed, edits):
    sources = _seeds("*.world")
    src = sources[pick % len(sources)]
    target = fuzz_dir / f"fuzz_{src.name}"
    target.write_bytes(_mutate(src.read_bytes(), seed, edits))
    try:
        world = load_world(str(target))
    except InputError as exc:
        assert exc.path and exc.message
        return
    assert set(np.unique(world.truth.data).tolist()) <= {0, 100}


@FUZZ
@given(pick=st.integers(0, 10 ** 6), seed=st.integers(0, 2 ** 32 - 1), edits=st.integers(1, 12))
def test_fuzzed_task_files_raise_only_input_error(fuzz_dir, fuzz_worlds, pick, seed, edits):
    sources = _seeds("*.tasks.yaml")
    src = sources[pick % len(sources)]
    world = fuzz_worlds[src.name.split(".")[0]]
    target = fuzz_dir / "fuzz.tasks.yaml"
    target.write_bytes(_mutate(src.read_bytes(), seed, edits))
    try:
        tasks = load_tasks(str(target), world)
    except InputError as exc:
        assert exc.path and exc.message
        return
    for t in tasks:
        assert world.truth.data[world.truth.cell_of(t.location)] == 0 and t.priority > 0


def test_fuzz_seeds_are_valid(fuzz_dir, fuzz_worlds):
    """The unmutated seeds load: the fuzzers start from good files."""
    assert len(fuzz_worlds) == len(_seeds("*.world"))
    for path in _seeds("*.tasks.yaml"):
        assert load_tasks(str(fuzz_dir / path.name), fuzz_worlds[path.name.split(".")[0]])

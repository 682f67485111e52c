"""The golden mission of tests/golden/rooms_3robots.bag.

The rooms world of tests/conftest.py (two rooms, a corridor, two dead ends),
3 robots, one task in room B, method "flykites", seed 0, at most 600 s.
``python -m flykites.eval.bag --regen-golden tests/golden/rooms_3robots.bag``
(scripts/regen_golden.sh) reruns it and rewrites the bag.
"""

import importlib.util
import os
import tempfile
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]

ROBOTS = 3
SEED = 0
METHOD = "flykites"
TIME_LIMIT_S = 600.0
TASK = {"id": 1, "location": (16.0, 4.0), "priority": 1.0, "duration_s": 30.0}   # room B
# Low rates keep the committed bag small.
BAG_OPTIONS = {"rate_hz": 1.0, "marker_rate_hz": 0.2, "compression": "bz2"}


def _draw_rooms():
    # tests/conftest.py draws the world; load it under a private name so it
    # does not clash with the conftest module pytest imports.
    spec = importlib.util.spec_from_file_location("flykites_tests_conftest", str(TESTS / "conftest.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def world():
    from flykites.world.model import load_world
    conf = _draw_rooms()
    with tempfile.TemporaryDirectory(prefix="flykites-golden-") as tmp:
        png = conf.write_png(Path(tmp) / "rooms.png", conf.draw_rooms())
        return load_world(os.fspath(png), image_resolution=0.1)


def tasks():
    from flykites.world.tasks import TaskSpec
    return [TaskSpec(TASK["id"], TASK["location"], TASK["priority"], TASK["duration_s"])]


def run(world_=None):
    """The golden mission (sim.mission.MissionResult); ``world_`` defaults to :func:`world`."""
    from flykites.sim.mission import run_mission
    return run_mission(world_ if world_ is not None else world(), method=METHOD, robots=ROBOTS, seed=SEED,
                       tasks=tasks(), time_limit_s=TIME_LIMIT_S)

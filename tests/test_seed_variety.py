"""Seeds and the missions they give: the digest that finds two seeds become one mission, and
speed_spread, which keeps them apart."""

import numpy as np
import pytest

from flykites.config import Config, load_config
from flykites.errors import InputError
from flykites.eval.compare import RunOutcome, repeated_seeds, repeats_lines, summarize
from flykites.sim.mission import run_mission
from flykites.sim.recorder import Trace, tail_digest
from flykites.world.model import load_world

from tests.conftest import REPO


def trace_of(names, times, positions) -> Trace:
    trace = Trace(names=list(names))
    trace.times_s = list(times)
    trace.positions = [np.asarray(p, dtype=float) for p in positions]
    return trace


def test_the_digest_covers_the_second_half_only():
    times = [0.0, 1.0, 2.0, 3.0]
    tail = [[[5.0, 5.0], [6.0, 6.0]], [[5.5, 5.0], [6.0, 6.5]]]
    a = trace_of(["robot_1", "robot_2"], times, [[[0.0, 0.0], [1.0, 1.0]], [[2.0, 0.0], [1.0, 2.0]]] + tail)
    b = trace_of(["robot_1", "robot_2"], times, [[[0.4, 0.1], [0.9, 1.2]], [[2.1, 0.0], [1.0, 2.2]]] + tail)
    assert tail_digest(a) == tail_digest(b)            # other starts, the same mission from the middle on
    moved = trace_of(["robot_1", "robot_2"], times,
                     [[[0.0, 0.0], [1.0, 1.0]], [[2.0, 0.0], [1.0, 2.0]], tail[0], [[5.5, 5.01], [6.0, 6.5]]])
    assert tail_digest(moved) != tail_digest(a)        # 1 cm at the end is another mission
    swapped = trace_of(["robot_2", "robot_1"], times, a.positions)
    assert tail_digest(swapped) != tail_digest(a)      # who is where counts
    longer = trace_of(["robot_1", "robot_2"], times + [4.0], a.positions + [tail[1]])
    assert tail_digest(longer) != tail_digest(a)


def test_cave_seeds_that_gather_alike_get_one_digest():
    # All robots first meet at one point with the same merged map: the cave's
    # seeds 4 and 16 start on other spots and are one mission from then on.
    world = load_world(str(REPO / "worlds" / "cave.world"))
    digests = {seed: run_mission(world, "flykites", 8, seed, Config(), tasks=[], time_limit_s=150.0)
               .metrics["mission_digest"] for seed in (4, 16, 5)}
    assert digests[4] == digests[16]
    assert digests[5] != digests[4]


def true_speeds(world, seed, config, until_s=5.0):
    seen = {}

    def read(engine):
        seen.update({n: b.speed for n, b in engine.bodies.items()})
    result = run_mission(world, "flykites", 8, seed, config, tasks=[], time_limit_s=until_s, on_step=read)
    return seen, result


def test_speed_spread_draws_each_robot_its_own_true_speed_by_the_seed():
    world = load_world(str(REPO / "worlds" / "cave.world"))
    nominal, _ = true_speeds(world, 4, Config())
    assert set(nominal.values()) == {0.6, 0.3}                      # off: robots 0.6 m/s, operator 0.3 m/s
    config = Config(speed_spread=0.02)
    spread, result = true_speeds(world, 4, config)
    robots = [v for n, v in spread.items() if n != "operator"]
    assert spread["operator"] == 0.3
    assert len(set(robots)) == len(robots) and all(0.588 <= v <= 0.612 for v in robots)
    assert all(agent.config.robot_speed_mps == 0.6 for agent in result.engine.agents.values())  # plans: nominal
    again, _ = true_speeds(world, 4, config)
    other, _ = true_speeds(world, 16, config)
    assert again == spread and other != spread


def test_with_speed_spread_the_cave_seeds_that_gathered_alike_stay_apart():
    world = load_world(str(REPO / "worlds" / "cave.world"))
    config = Config(speed_spread=0.02)
    d4, d16 = (run_mission(world, "flykites", 8, seed, config, tasks=[], time_limit_s=150.0)
               .metrics["mission_digest"] for seed in (4, 16))
    assert d4 != d16


@pytest.mark.parametrize("value", ["-0.01", "0.5", "2"])
def test_speed_spread_out_of_range_is_rejected_with_its_line(tmp_path, value):
    path = tmp_path / "bad.yaml"
    path.write_text(f"flykites:\n  dt_s: 0.5\n  speed_spread: {value}\n")
    with pytest.raises(InputError) as err:
        load_config(str(path))
    assert err.value.field == "speed_spread" and err.value.line == 3


def metrics(digest, finish, op_map=1000.0):
    return {"mission_digest": digest, "task_completion_pct": 100.0, "finish_time_s": finish,
            "avg_task_latency_s": 50.0, "max_task_latency_s": 80.0, "exploration_time_s": 900.0,
            "operator_map_time_s": op_map, "tasks": []}


def test_repeats_need_the_same_digest_and_the_same_table_values(tmp_path):
    runs = [RunOutcome("cave", "flykites", 0, "ok", "", metrics("aa", 1200.0)),
            RunOutcome("cave", "flykites", 4, "ok", "", metrics("bb", 1300.0)),
            RunOutcome("cave", "flykites", 16, "ok", "", metrics("bb", 1300.0)),
            RunOutcome("cave", "flykites", 17, "cached", "", metrics("bb", 1300.0)),
            RunOutcome("cave", "flykites", 18, "ok", "", metrics("bb", 1350.0)),   # same tail, other finish
            RunOutcome("cave", "flykites", 19, "ok", "", metrics("", 1200.0)),     # an older run: no digest
            RunOutcome("cave", "flykites", 20, "failed", "", None, "boom"),
            RunOutcome("cave", "op-dm", 16, "ok", "", metrics("bb", 1300.0))]      # another method
    assert repeated_seeds(runs, "cave", "flykites") == {16: 4, 17: 4}
    assert repeated_seeds(runs, "cave", "op-dm") == {}
    lines = repeats_lines(runs, ["cave"], ["flykites", "op-dm"])
    assert lines == ["cave / flykites: 4 missions from 6 seeds; 16, 17 repeat 4"]
    summarize(str(tmp_path), runs, ["cave"], ["flykites", "op-dm"])
    table = (tmp_path / "table.md").read_text(encoding="utf-8")
    assert "## Seeds that repeat another seed's mission" in table and f"- {lines[0]}" in table
    assert lines[0] in (tmp_path / "report.html").read_text(encoding="utf-8")


def test_no_repeats_no_section(tmp_path):
    runs = [RunOutcome("cave", "flykites", s, "ok", "", metrics(f"d{s}", 1200.0)) for s in range(3)]
    assert repeats_lines(runs, ["cave"], ["flykites"]) == []
    summarize(str(tmp_path), runs, ["cave"], ["flykites"])
    assert "repeat" not in (tmp_path / "table.md").read_text(encoding="utf-8")

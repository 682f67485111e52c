#!/usr/bin/env python3
"""Where the robots' time goes: each robot, each engine step, in one class.

Runs ``flykites`` missions on one world (seeds given) and classifies every
robot at every step by what it does, from its own state:

* ``frontier``: driving to a frontier goal;
* ``to_meeting``: driving to the place of its next meeting;
* ``wait_at_meeting``: standing within 2 m of that place;
* ``home_move`` / ``home_wait``: a messenger, or a robot whose next event is
  a return, moving or standing;
* ``role_move`` / ``role_hold``: holding a relay or task-robot role
  (III-B, III-C), moving or standing;
* ``done_idle``: finished (its map has no frontier left) and standing;
* ``at_operator``: standing within link of the operator with none of the above;
* ``other``: anything else (a goal of neither kind, or standing elsewhere).

"Moving" means the robot's true position changed by more than 5 cm in the
step. Prints each mission's shares [%] and the shares over all of them.

Usage: .venv/bin/python bench/time_budget.py WORLD [--seeds 0,1] [--tasks] [--config YAML]
"""

import argparse
import collections
from typing import Counter, Dict, Optional, Tuple

from flykites.agents.base import distance
from flykites.config import Config, load_config
from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside

MOVED_M = 0.05      # a step with less travel than this counts as standing [m]
AT_MEETING_M = 2.0  # standing this near the next meeting's place counts as waiting there [m]


def classify(agent, here: Tuple[float, float], moving: bool, operator: Optional[Tuple[float, float]],
             link_m: float) -> str:
    """The class of one robot agent at one step (see the module docstring)."""
    if getattr(agent, "role", None) is not None:
        return "role_move" if moving else "role_hold"
    if getattr(agent, "finished", False) and not moving:
        return "done_idle"
    ev = agent.next_event()
    if agent.mode == "messenger" or (ev is not None and ev.kind == "return"):
        return "home_move" if moving else "home_wait"
    if moving:
        goal = agent.driver.goal
        if goal is not None and ev is not None and distance(goal, ev.point) < 1.0:
            return "to_meeting"
        if goal is not None and agent.knowledge.is_frontier_goal(goal, 1.5):
            return "frontier"
        return "other"
    if ev is not None and ev.kind == "meet" and distance(here, ev.point) < AT_MEETING_M:
        return "wait_at_meeting"
    if operator is not None and distance(here, operator) < link_m:
        return "at_operator"
    return "other"


def budget(world_path: str, seed: int, with_tasks: bool, config: Config) -> Tuple[Counter, Dict[str, float]]:
    """Step counts per class over all robots of one mission, and its metrics."""
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world) if with_tasks else ()
    counts: Counter = collections.Counter()
    previous: Dict[str, Tuple[float, float]] = {}

    def watch(engine) -> None:
        positions = engine.positions()
        operator = positions.get("operator")
        for name, agent in engine.agents.items():
            if not hasattr(agent, "next_event") or name == "operator":
                continue
            here = positions[name]
            last = previous.get(name, here)
            previous[name] = here
            moving = distance(here, last) > MOVED_M
            counts[classify(agent, here, moving, operator, config.link_range_m)] += 1

    res = run_mission(world, method="flykites", robots=8, seed=seed, config=config, tasks=tasks,
                      time_limit_s=6000.0, on_step=watch)
    return counts, res.metrics


def shares(counts: Counter) -> Dict[str, float]:
    total = sum(counts.values()) or 1
    return {k: round(100.0 * v / total, 1) for k, v in sorted(counts.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("--seeds", default="0,1", help="comma-separated seeds")
    ap.add_argument("--tasks", action="store_true", help="with the task file beside the world")
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    config = load_config(args.config) if args.config else Config()
    total: Counter = collections.Counter()
    for seed in [int(s) for s in args.seeds.split(",")]:
        counts, metrics = budget(args.world, seed, args.tasks, config)
        total.update(counts)
        print(f"seed {seed}: operator map {metrics.get('operator_map_time_s')} s, "
              f"finish {metrics.get('finish_time_s')} s, shares [%] {shares(counts)}", flush=True)
    print(f"all: shares [%] {shares(total)}")


if __name__ == "__main__":
    main()

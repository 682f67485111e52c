#!/usr/bin/env python3
"""Wall time of the meeting planner on the calls of one real mission.

Runs a spread-mode mission (no tasks), records every meeting problem the
robots pose, then solves them again one after the other in this process and
prints p50 / p95 / max of the replay (ms): a figure that does not depend on
what else the mission was doing.

Usage: .venv/bin/python bench/replay_planner_calls.py WORLD [SEED]
"""

import sys
import time

import numpy as np

import flykites.spread.coordination as coordination
from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.spread.meeting_planner import plan_meeting
from flykites.world import load_world


def main(argv) -> int:
    world = load_world(argv[1])
    seed = int(argv[2]) if len(argv) > 2 else 0
    config = Config()
    problems = []

    def recording(problem, solver="tsptw", time_cap_s=0.05):
        problems.append(problem)
        return plan_meeting(problem, solver=solver, time_cap_s=time_cap_s)

    coordination.plan_meeting = recording      # the robots call the planner through this name
    run_mission(world, "flykites", 8, seed, config, tasks=[])
    coordination.plan_meeting = plan_meeting
    wall_ms = []
    for problem in problems:
        t0 = time.perf_counter()
        plan_meeting(problem, config.meeting_solver, config.planner_time_cap_s)
        wall_ms.append((time.perf_counter() - t0) * 1e3)
    p50, p95, worst = np.percentile(wall_ms, [50, 95, 100])
    print(f"{len(wall_ms)} calls: p50 {p50:.1f} ms, p95 {p95:.1f} ms, max {worst:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

#!/usr/bin/env python3
"""One large-fleet mission to the end: robots on a generated cave, with tasks.

Runs ``flykites`` with N robots on ``generate_cave(SEED, scale=SCALE)`` and K
seeded random tasks until the operator holds the map and every task is
finished (or the time limit), printing progress every 100 simulated seconds,
and writes the key figures plus the peak resident memory as JSON.

Usage: .venv/bin/python bench/large_fleet.py [--robots 100] [--scale 2.0] [--tasks 5]
       [--seed 0] [--time-limit 8000] [--out large_fleet.json]
"""

import argparse
import json
import resource
import sys
import time

from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.world.generate import generate_cave
from flykites.world.model import World
from flykites.world.tasks import random_tasks

KEYS = ("robots", "sim_s", "wall_s", "rtf", "operator_map_time_s", "exploration_time_s", "finish_time_s",
        "task_completion_pct", "avg_task_latency_s", "max_task_latency_s", "reachable_area_m2", "meetings",
        "planner_calls", "planner_ms_p50", "planner_ms_p95", "timing_s")


def main(argv) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--scale", type=float, default=2.0)
    ap.add_argument("--tasks", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=8000.0)
    ap.add_argument("--out", default="large_fleet.json")
    args = ap.parse_args(argv[1:])
    grid, start = generate_cave(args.seed, scale=args.scale)
    world = World(name=f"cave-x{args.scale:g}", truth=grid, starts=[start], operator_start=start,
                  source=f"generate_cave(seed={args.seed}, scale={args.scale})")
    tasks = random_tasks(world, args.tasks, seed=args.seed)
    wall0 = time.perf_counter()
    last = [0.0]

    def progress(engine) -> None:
        if engine.time_s - last[0] >= 100.0:
            last[0] = engine.time_s
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            print(f"t={engine.time_s:7.1f} s  wall {time.perf_counter() - wall0:7.1f} s  "
                  f"peak {rss:7.1f} MB", flush=True)

    result = run_mission(world, "flykites", args.robots, args.seed, Config(), tasks=tasks,
                         time_limit_s=args.time_limit, on_step=progress)
    m = result.metrics
    out = {k: m.get(k) for k in KEYS}
    out.update({"world": world.name, "tasks": len(tasks), "seed": args.seed,
                "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
                "command": " ".join(["bench/large_fleet.py"] + argv[1:])})
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(out, fh, indent=2)
        fh.write("\n")
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

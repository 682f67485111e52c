#!/usr/bin/env python3
"""Where a task's own robot goes while its task waits, over seeded FlyKites missions.

For every served task of ``flykites`` missions (each world's task file beside
it), seeds 0..N-1: the messenger trips its robot i_k started between the
task's discovery and its task-robot role (``messenger`` events, planned
length = arrival minus start), whether a trip started after the operator had
confirmed the task (the news was home, the robot did not know it yet), and
T3 (confirmed to chain up) of the tasks with and without such trips.

Prints one line per world: counts, then mean / median T3 in seconds.  A
longer T3 with a trip is a correlation: tasks far from the operator need
both longer trips and longer chains.

Usage: .venv/bin/python bench/task_robot_trips.py WORLD... [--seeds 20] [--workers 2] [--long-s 150]
"""

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor
from typing import List, Optional, Tuple

from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside

# (task id, confirmed [s], trips [(start, planned length) s], T3 [s])
TaskRow = Tuple[int, float, List[Tuple[float, float]], float]


def task_rows(world_path: str, seed: int) -> List[TaskRow]:
    """One mission's served tasks with the messenger trips of their robot before its role."""
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world)
    res = run_mission(world, method="flykites", robots=8, seed=seed, tasks=tasks, time_limit_s=6000.0)
    events = res.trace.events
    rows: List[TaskRow] = []
    for t in res.metrics["tasks"]:
        robot, found = t["robot"], t["discovered_s"]
        if robot is None or found is None or t.get("chain_ready_s") is None or t.get("confirmed_s") is None:
            continue
        role: Optional[float] = next((e.time_s for e in events if e.agent == robot and e.kind == "relay_role"
                                      and dict(e.data).get("task_id") == t["id"]
                                      and dict(e.data).get("index") == 0), None)
        until = role if role is not None else float("inf")
        trips = [(e.time_s, dict(e.data)["arrival_s"] - e.time_s) for e in events
                 if e.agent == robot and e.kind == "messenger" and found <= e.time_s <= until]
        rows.append((t["id"], t["confirmed_s"], trips, t["chain_ready_s"] - t["confirmed_s"]))
    return rows


def _t3(rows: List[TaskRow]) -> str:
    if not rows:
        return "-"
    values = [r[3] for r in rows]
    return f"{statistics.mean(values):.1f} / {statistics.median(values):.1f}"


def summary(world_path: str, rows: List[TaskRow], long_s: float) -> str:
    with_trip = [r for r in rows if r[2]]
    long_trip = [r for r in rows if any(d > long_s for _, d in r[2])]
    after = [r for r in rows if any(t >= r[1] for t, _ in r[2])]
    without = [r for r in rows if not r[2]]
    return (f"{world_path}: {len(rows)} tasks; its robot left as messenger before its role in {len(with_trip)} "
            f"(a trip > {long_s:g} s in {len(long_trip)}; a trip started after the confirmation in {len(after)}); "
            f"T3 mean / median [s]: without a trip {_t3(without)}, with one {_t3(with_trip)}, "
            f"with a long one {_t3(long_trip)}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("worlds", nargs="+", metavar="WORLD")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--long-s", type=float, default=150.0, help="a trip longer than this [s] counts as long")
    args = p.parse_args()
    jobs = [(w, s) for w in args.worlds for s in range(args.seeds)]
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        results = list(pool.map(task_rows, *zip(*jobs)))
    for world_path in args.worlds:
        rows = [row for (w, _), rs in zip(jobs, results) if w == world_path for row in rs]
        print(summary(world_path, rows, args.long_s))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""How late a chain stands against eq. 7's plan.

For every served task of ``flykites`` missions on one world (its task file
beside it), compares the bottleneck value of the chain's last relay
assignment (eq. 7: the latest planned arrival of a relay at its anchor, as
the operator's desk computed it, robot speed without ``nav_slack``) with
the time the chain actually stood (``chain_ready_s``, which also waits for
the task robot at p_k).  Prints the median and mean of actual minus
planned [s], the share of chains later than planned, and one line per task.

The desk does not log the bottleneck, so this script wraps the assignment
function the desk calls (``flykites.agents.task_desk.bottleneck_assignment``)
for the length of each mission; the missions themselves are unchanged.

Usage: .venv/bin/python bench/chain_eta.py WORLD [--seeds 0,1,2,3,4] [--config YAML]
"""

import argparse
import math
import statistics
from typing import List, Tuple

import flykites.agents.task_desk as task_desk
from flykites.config import Config, load_config
from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside


def chain_lags(world_path: str, seed: int, config: Config) -> List[Tuple[int, float, float, float]]:
    """(task id, last assignment [s], planned bottleneck [s], chain ready [s]) per served task."""
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world)
    values: List[float] = []
    original = task_desk.bottleneck_assignment

    def recording(cost):
        # The desk logs a relay_planner_call for every call, infeasible ones
        # too, so every call records a value (NaN when none) to stay aligned.
        try:
            result = original(cost)
        except Exception:
            values.append(math.nan)
            raise
        values.append(float(result[1]))
        return result

    task_desk.bottleneck_assignment = recording
    try:
        res = run_mission(world, method="flykites", robots=8, seed=seed, config=config, tasks=tasks,
                          time_limit_s=6000.0)
    finally:
        task_desk.bottleneck_assignment = original
    events = res.trace.events
    # One relay_planner_call of stage "assignment" per call, in call order.
    calls = [e for e in events if e.kind == "relay_planner_call" and dict(e.data).get("stage") == "assignment"]
    planned = {}
    for call, value in zip(calls, values):
        planned.setdefault(dict(call.data)["task_id"], []).append((call.time_s, value))
    out = []
    for task in res.metrics["tasks"]:
        assigned = [e.time_s for e in events if e.kind == "task_assigned" and dict(e.data).get("task_id") == task["id"]]
        if not assigned or task["chain_ready_s"] is None:
            continue
        at = [v for t, v in planned.get(task["id"], []) if abs(t - assigned[-1]) < 1e-6 and math.isfinite(v)]
        if at:
            out.append((task["id"], assigned[-1], at[-1], task["chain_ready_s"]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds")
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    config = load_config(args.config) if args.config else Config()
    lags = []
    for seed in [int(s) for s in args.seeds.split(",")]:
        for task_id, assigned, plan, ready in chain_lags(args.world, seed, config):
            lags.append(ready - plan)
            print(f"seed {seed} task {task_id}: assigned {assigned:.1f} s, planned {plan:.1f} s, "
                  f"stood {ready:.1f} s, late {ready - plan:+.1f} s", flush=True)
    if lags:
        print(f"{len(lags)} chains: actual - planned median {statistics.median(lags):.1f} s, "
              f"mean {statistics.mean(lags):.1f} s, later than planned {sum(x > 0 for x in lags)} of {len(lags)}")


if __name__ == "__main__":
    main()

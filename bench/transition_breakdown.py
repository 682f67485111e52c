#!/usr/bin/env python3
"""Where the spread-to-relay transition (T3) goes, over seeded FlyKites missions.

For every served task of ``flykites`` missions on one world (its task file
beside it), seeds 0..N-1, splits T3 (confirmed to chain up) into:

* queue: from the operator's confirmation to the task's last assignment
  (the fleet serves other tasks first, or no messenger has come yet);
* per chain member: from that assignment to the member's ``relay_role``
  event (the decision travelling to it), and from there to its
  ``at_anchor`` event (its way there, with any handover meeting it keeps);
* chain up: from the last assignment to ``chain_ready_s`` (the slowest
  member and the task robot);
* anchor wait, per chain member at its anchor before the chain stood: from
  its ``at_anchor`` event to ``chain_ready_s`` (it holds there, off
  exploration, for the others);
* for the slowest member of each chain (the last at its anchor): the
  decision's way to it, then its time in transition with a handover
  meeting still ahead (stage I of III-C1), then its drive to the anchor.

Prints median, mean and maximum of each, in seconds.

Usage: .venv/bin/python bench/transition_breakdown.py WORLD [--seeds 5] [--first 0] [--config YAML]
"""

import argparse
import statistics
import sys
from typing import Dict, List, Optional, Tuple

from flykites.config import Config, load_config
from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside


def _times_after(events, agent: str, kind: str, task_id: int, t0: float) -> List[float]:
    return [e.time_s for e in events if e.agent == agent and e.kind == kind
            and dict(e.data).get("task_id") == task_id and e.time_s >= t0]


def breakdown(world_path: str, seeds: int, config: Optional[Config] = None,
              first: int = 0) -> Dict[str, List[float]]:
    """The eight lists of durations (s) over missions ``first``..``first + seeds - 1`` on ``world_path``."""
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world)
    out: Dict[str, List[float]] = {"queue": [], "decision": [], "to_anchor": [], "anchor_wait": [], "chain_up": [],
                                   "slowest_decision": [], "slowest_handover": [], "slowest_drive": []}
    for seed in range(first, first + seeds):
        # (robot, task) -> the steps it spent in transition: (time, with a meeting still ahead)
        phases: Dict[Tuple[str, int], List[Tuple[float, bool]]] = {}

        def watch(engine) -> None:
            for name, agent in engine.agents.items():
                role = getattr(agent, "role", None)
                if role is None or agent.mode != "transition":
                    continue
                handover = any(e.kind == "meet" for e in agent.plan)
                phases.setdefault((name, role.task_id), []).append((engine.time_s, handover))

        res = run_mission(world, method="flykites", robots=8, seed=seed, config=config or Config(), tasks=tasks,
                          time_limit_s=6000.0, on_step=watch)
        events = res.trace.events
        for task in res.metrics["tasks"]:
            assigned = [e for e in events if e.kind == "task_assigned" and dict(e.data).get("task_id") == task["id"]]
            if not assigned or task["chain_ready_s"] is None:
                continue
            last = assigned[-1]
            out["queue"].append(last.time_s - task["confirmed_s"])
            out["chain_up"].append(task["chain_ready_s"] - last.time_s)
            arrivals = {}
            for robot in dict(last.data)["chain"]:
                role = _times_after(events, robot, "relay_role", task["id"], last.time_s)
                anchor = _times_after(events, robot, "at_anchor", task["id"], last.time_s)
                if role and anchor:
                    out["decision"].append(role[0] - last.time_s)
                    out["to_anchor"].append(anchor[0] - role[0])
                    if anchor[0] <= task["chain_ready_s"]:
                        out["anchor_wait"].append(task["chain_ready_s"] - anchor[0])
                    arrivals[robot] = (anchor[0], role[0])
            if arrivals:
                slowest = max(arrivals, key=lambda r: arrivals[r][0])
                steps = [h for t, h in phases.get((slowest, task["id"]), []) if t >= arrivals[slowest][1]]
                dt = res.engine.config.dt_s
                handover, drive = dt * sum(steps), dt * (len(steps) - sum(steps))
                out["slowest_decision"].append(arrivals[slowest][1] - last.time_s)
                out["slowest_handover"].append(handover)
                out["slowest_drive"].append(drive)
        print(f"seed {seed}: finish {res.metrics['finish_time_s']} s", file=sys.stderr)
    return out


def main(argv) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first", type=int, default=0, help="first seed")
    ap.add_argument("--config", default=None, help="YAML parameter file (default: built-in defaults)")
    args = ap.parse_args(argv[1:])
    config = load_config(args.config) if args.config else Config()
    for name, values in breakdown(args.world, args.seeds, config, args.first).items():
        if values:
            print(f"{name:16s} median {statistics.median(values):6.1f}  mean {statistics.mean(values):6.1f}  "
                  f"max {max(values):6.1f}  (n = {len(values)})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

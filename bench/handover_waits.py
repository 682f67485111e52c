#!/usr/bin/env python3
"""How long a robot on its way to a relay role waits at its handover meetings.

Stage I of III-C1: a robot that took a relay role keeps its next meeting with
its ring successor to hand the decision on, and waits ``meeting_wait_s``
past the planned time for a partner that does not come.

``lateness WORLD... [--seeds 10]`` runs FlyKites missions (each world's task
file beside it) and records, for every handover meeting such a robot starts,
how long after the planned time it started (negative: before), and how many
it missed.

``misses DIR...`` reads the event logs of compare folders
(``runs/<world>/flykites/<seed>/events.jsonl``) and counts the meetings such
a robot missed, and among them those its partner missed too within 60 s at
the same place: a partner that was coming, only late.

Usage:
  .venv/bin/python bench/handover_waits.py lateness worlds/cave.world worlds/emporium.world --seeds 10
  .venv/bin/python bench/handover_waits.py misses DIR...
"""

import argparse
import glob
import os
import statistics
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from typing import Dict, List, Tuple

from flykites.agents import robot as robot_module
from flykites.sim.mission import run_mission
from flykites.sim.trace_files import read_events
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside

# Events that end a robot's way to its role (stage I: only then does it keep handover meetings).
ROLE_ENDS = ("at_anchor", "task_released", "role_superseded", "role_given_up")


def lateness_of(world_path: str, seed: int) -> Tuple[List[float], int]:
    """(start - planned time [s] of every handover meeting started, missed count) of one mission."""
    starts: List[float] = []
    missed = [0]
    cls = robot_module.FlyKitesRobot
    orig_start, orig_missed = cls._start_handshake, cls._missed

    def start(self, ev, actions):
        if self.role is not None and self.mode == "transition":
            starts.append(self.now - ev.time_s)
        return orig_start(self, ev, actions)

    def miss(self, ev):
        if self.role is not None and self.mode == "transition":
            missed[0] += 1
        return orig_missed(self, ev)

    cls._start_handshake, cls._missed = start, miss      # this worker process only
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world)
    run_mission(world, method="flykites", robots=8, seed=seed, tasks=tasks, time_limit_s=6000.0)
    return starts, missed[0]


def partner_misses(events: List[Dict]) -> Tuple[int, int]:
    """(meetings missed by a robot in transition, of them missed by the partner too within 60 s)."""
    in_transition: Dict[str, bool] = {}
    misses = []
    for e in events:
        agent, kind = e["agent"], e["kind"]
        if kind == "relay_role":
            in_transition[agent] = True
        elif kind in ROLE_ENDS:
            in_transition[agent] = False
        if kind == "meeting_missed":
            misses.append((e["time_s"], agent, e["data"].get("partner"), tuple(e["data"].get("point") or ()),
                           in_transition.get(agent, False)))
    ours = [m for m in misses if m[4]]
    both = sum(1 for t, a, p, point, _ in ours
               if any(m[1] == p and m[2] == a and m[3] == point and 0.0 < m[0] - t <= 60.0 for m in misses))
    return len(ours), both


def cmd_lateness(args) -> None:
    jobs = [(w, s) for w in args.worlds for s in range(args.seeds)]
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        results = list(pool.map(lateness_of, *zip(*jobs)))
    for world_path in args.worlds:
        mine = [r for (w, _), r in zip(jobs, results) if w == world_path]
        late = sorted(x for starts, _ in mine for x in starts)
        missed = sum(m for _, m in mine)
        if not late:
            print(f"{world_path}: no handover meeting started; {missed} missed")
            continue
        print(f"{world_path}: {len(late)} handover meetings started, {missed} missed; start - planned [s]: "
              f"median {statistics.median(late):.1f}, max {late[-1]:.1f}; later than 10 / 20 / 30 s: "
              f"{sum(x > 10 for x in late)} / {sum(x > 20 for x in late)} / {sum(x > 30 for x in late)}")


def cmd_misses(args) -> None:
    for folder in args.dirs:
        counts: Counter = Counter()
        for path in sorted(glob.glob(os.path.join(folder, "runs", "*", "flykites", "*", "events.jsonl"))):
            world = os.path.relpath(path, os.path.join(folder, "runs")).split(os.sep)[0]
            ours, both = partner_misses(read_events(path))
            counts[world, "missed"] += ours
            counts[world, "partner late"] += both
        for world in sorted({w for w, _ in counts}):
            print(f"{folder} {world}: {counts[world, 'missed']} handover meetings missed by a robot in "
                  f"transition; the partner missed the same meeting later in {counts[world, 'partner late']}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    a = sub.add_parser("lateness")
    a.add_argument("worlds", nargs="+", metavar="WORLD")
    a.add_argument("--seeds", type=int, default=10)
    a.add_argument("--workers", type=int, default=2)
    a.set_defaults(func=cmd_lateness)
    b = sub.add_parser("misses")
    b.add_argument("dirs", nargs="+", metavar="DIR")
    b.set_defaults(func=cmd_misses)
    args = p.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()

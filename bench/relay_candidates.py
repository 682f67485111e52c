#!/usr/bin/env python3
"""Do relays picked beyond a break in the reported ring learn their role later?

III-B2 takes the relays from the robots that follow the messenger on the
ring.  ``TaskDesk._candidates`` walks the ring as the robots report it
(each state names its successor); when that walk does not close into a
ring (a ring change still on its way, a state not yet heard) it falls back
to the operator's own ring order, and some relays may lie beyond the break,
where the decision has no reported link to follow.

This benchmark runs seeded FlyKites missions (each world's task file beside
it) and sorts every relay of every assignment into three classes: the
reported ring closed; the ring did not close but the relay is on the walk
from the messenger up to the break; the relay lies beyond the break.  For
each class it prints how long after the assignment the relay got its role
(its ``relay_role`` event) and stood at its anchor (``at_anchor``), in
seconds: mean, median and maximum.

Usage: .venv/bin/python bench/relay_candidates.py WORLD... [--seeds 12] [--workers 2]
"""

import argparse
import multiprocessing
import statistics
from typing import Dict, List, Optional, Tuple

from flykites.agents import task_desk
from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside

Row = Tuple[str, Optional[float], Optional[float]]   # (class, role delay s, anchor delay s)
_desk_rule = task_desk.TaskDesk._candidates


def _first_after(events, agent: str, kind: str, task_id: int, t0: float) -> Optional[float]:
    times = [e.time_s for e in events if e.agent == agent and e.kind == kind
             and dict(e.data).get("task_id") == task_id and e.time_s >= t0]
    return min(times) - t0 if times else None


def one_mission(args: Tuple[str, int]) -> List[Row]:
    world_path, seed = args
    # Assignment time -> (reported ring closed, reported walk), recorded by a
    # wrapper that leaves the desk's choice untouched.
    seen: Dict[float, Tuple[bool, List[str]]] = {}

    def recording(desk, messenger, count, exclude):
        out = _desk_rule(desk, messenger, count, exclude)
        walk, closed = desk.reported_walk(messenger)
        seen[round(desk.op.now, 1)] = (closed and len(walk) >= 2, walk)
        return out

    task_desk.TaskDesk._candidates = recording
    try:
        world = load_world(world_path)
        tasks = load_tasks_beside(world_path, world)
        res = run_mission(world, method="flykites", robots=8, seed=seed, config=Config(), tasks=tasks,
                          time_limit_s=6000.0)
    finally:
        task_desk.TaskDesk._candidates = _desk_rule
    events = res.trace.events
    rows: List[Row] = []
    for e in events:
        if e.kind != "task_assigned" or round(e.time_s, 1) not in seen:
            continue
        data = dict(e.data)
        closed, walk = seen[round(e.time_s, 1)]
        for name in data["chain"][1:]:
            cls = "closed ring" if closed else ("on the walk" if name in walk else "beyond break")
            rows.append((cls, _first_after(events, name, "relay_role", data["task_id"], e.time_s),
                         _first_after(events, name, "at_anchor", data["task_id"], e.time_s)))
    return rows


def _summary(values: List[float]) -> str:
    if not values:
        return "-"
    return f"{statistics.mean(values):.1f} / {statistics.median(values):.1f} / {max(values):.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("worlds", nargs="+", help="world files, each with WORLD.tasks.yaml beside it")
    parser.add_argument("--seeds", type=int, default=12, help="seeds 0..N-1 per world")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(w, s) for w in args.worlds for s in range(args.seeds)]
    rows: List[Row] = []
    with multiprocessing.Pool(args.workers) as pool:
        for done, mission_rows in enumerate(pool.imap(one_mission, jobs), start=1):
            rows += mission_rows
            print(f"\r{done}/{len(jobs)} missions", end="", flush=True)
    print()
    print("| relay | relays | never got the role | role after assignment [s] mean / median / max "
          "| at anchor after assignment [s] mean / median / max |")
    print("|---|---:|---:|---|---|")
    for cls in ("closed ring", "on the walk", "beyond break"):
        mine = [r for r in rows if r[0] == cls]
        roles = [r[1] for r in mine if r[1] is not None]
        anchors = [r[2] for r in mine if r[2] is not None]
        print(f"| {cls} | {len(mine)} | {len(mine) - len(roles)} | {_summary(roles)} | {_summary(anchors)} |")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""How long after its down-neighbour a relay reaches its anchor.

For every chain assignment of ``flykites`` missions on one world (its task
file beside it), seeds 0..N-1, takes each relay's first ``at_anchor`` event
for that assignment and the first one of the member next to it toward the
operator (chain index + 1), and prints the relay's lag behind it in seconds
(positive: the relay came later).  A live relay that lags longer than
``RELAY_ABSENT_T_H`` x T_h behind a neighbour the operator hears of could
be taken for lost (``TaskDesk._relay_absent``).

With ``--last`` it prints instead the lag of each chain's last relay (the
one linked to the operator) behind the operator standing where the chain
was planned for: from the later of the assignment and the end of the
operator's walk to that relay's first ``at_anchor``.

Usage: .venv/bin/python bench/anchor_lag.py WORLD [--seeds 4] [--last]
"""

import argparse
import sys
from typing import Dict, List, Tuple

from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside


def anchor_lags(world_path: str, seed: int, last: bool = False) -> List[float]:
    """Lags [s] of every relay behind its down-neighbour, one mission
    (``last``: of every last relay behind the operator standing)."""
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world)
    walking: List[Tuple[float, bool]] = []     # (time, walking) at every change

    def watch(engine) -> None:
        now_walking = engine.agents["operator"].is_walking()
        if not walking or walking[-1][1] != now_walking:
            walking.append((engine.time_s, now_walking))

    res = run_mission(world, method="flykites", robots=8, seed=seed, tasks=tasks, time_limit_s=6000.0,
                      on_step=watch)
    assignments: Dict[int, List[Tuple[float, List[str]]]] = {}
    arrivals: Dict[int, List[Tuple[float, int, str]]] = {}
    for ev in res.trace.events:
        data = dict(ev.data)
        if ev.kind == "task_assigned":
            assignments.setdefault(data["task_id"], []).append((ev.time_s, list(data["chain"])))
        elif ev.kind == "at_anchor":
            arrivals.setdefault(data["task_id"], []).append((ev.time_s, data["index"], ev.agent))
    lags = []
    for task_id, chains in assignments.items():
        for k, (start_s, chain) in enumerate(chains):
            end_s = chains[k + 1][0] if k + 1 < len(chains) else float("inf")
            first: Dict[int, float] = {}
            for t, index, agent in arrivals.get(task_id, []):
                if start_s <= t < end_s and agent in chain and index not in first:
                    first[index] = t
            if not last:
                lags += [first[i] - first[i + 1] for i in range(1, len(chain)) if i in first and i + 1 in first]
                continue
            top = len(chain) - 1
            if top < 1 or top not in first:
                continue
            # The operator stands from the first step at or after the
            # assignment from which it is not walking (the walk it started).
            stands = [t for t, w in walking if not w and t >= start_s]
            stood_s = start_s if not _walking_at(walking, start_s) else (stands[0] if stands else float("inf"))
            lags.append(first[top] - stood_s)
    return sorted(lags)


def _walking_at(walking: List[Tuple[float, bool]], t: float) -> bool:
    state = False
    for when, w in walking:
        if when > t:
            break
        state = w
    return state


def main(argv: List[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("world")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--last", action="store_true", help="the last relays behind the operator standing")
    args = parser.parse_args(argv)
    every = []
    for seed in range(args.seeds):
        lags = anchor_lags(args.world, seed, args.last)
        every += lags
        print(f"seed {seed}: {len(lags)} relays, lags [s] {', '.join(f'{x:.1f}' for x in lags)}", flush=True)
    if every:
        print(f"all: {len(every)} relays, longest lag {max(every):.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

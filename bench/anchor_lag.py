#!/usr/bin/env python3
"""How long after its down-neighbour a relay reaches its anchor.

For every chain assignment of ``flykites`` missions on one world (its task
file beside it), seeds 0..N-1, takes each relay's first ``at_anchor`` event
for that assignment and the first one of the member next to it toward the
operator (chain index + 1), and prints the relay's lag behind it in seconds
(positive: the relay came later).  A live relay that lags longer than
``RELAY_ABSENT_T_H`` x T_h behind a neighbour the operator hears of could
be taken for lost (``TaskDesk._relay_absent``).

Usage: .venv/bin/python bench/anchor_lag.py WORLD [--seeds 4]
"""

import argparse
import sys
from typing import Dict, List, Tuple

from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks


def anchor_lags(world_path: str, seed: int) -> List[float]:
    """Lags [s] of every relay behind its down-neighbour, one mission."""
    world = load_world(world_path)
    tasks = load_tasks(world_path.rsplit(".", 1)[0] + ".tasks.yaml", world)
    res = run_mission(world, method="flykites", robots=8, seed=seed, tasks=tasks, time_limit_s=6000.0)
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
            lags += [first[i] - first[i + 1] for i in range(1, len(chain)) if i in first and i + 1 in first]
    return sorted(lags)


def main(argv: List[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("world")
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args(argv)
    every = []
    for seed in range(args.seeds):
        lags = anchor_lags(args.world, seed)
        every += lags
        print(f"seed {seed}: {len(lags)} relays, lags [s] {', '.join(f'{x:.1f}' for x in lags)}", flush=True)
    if every:
        print(f"all: {len(every)} relays, longest lag {max(every):.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

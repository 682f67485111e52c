#!/usr/bin/env python3
"""Where the robots' time goes in one spread-mode mission (no tasks).

Runs the embedded mission with an engine observer that classifies every
robot at every step: exploring, going to a meeting or a return (moving,
waiting early, waiting late), in a handshake.  Prints the share of
robot-steps per class and the mission's times.

Usage: .venv/bin/python scripts/robot_time_shares.py WORLD [SEED]
"""

import collections
import math
import sys

from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.world import load_world


def main(argv) -> int:
    world = load_world(argv[1])
    seed = int(argv[2]) if len(argv) > 2 else 0
    counts: collections.Counter = collections.Counter()
    last = {}

    def classify(engine) -> None:
        for name, agent in engine.agents.items():
            if not name.startswith("robot"):
                continue
            xy = engine.bodies[name].xy
            moved = name in last and math.dist(last[name], xy) > 1e-3
            last[name] = xy
            ev = agent.heading_to
            if agent.handshake is not None:
                kind = "handshake"
            elif agent.mode not in ("spread", "messenger"):
                kind = "mode " + agent.mode
            elif ev is not None and ev in agent.plan:
                state = "moving" if moved else ("waiting early" if engine.time_s < ev.time_s else "waiting late")
                kind = f"to {ev.kind}, {state}"
            else:
                kind = "exploring" + ("" if moved else ", still")
            counts[kind] += 1

    result = run_mission(world, "flykites", 8, seed, Config(), tasks=[], on_step=classify)
    total = sum(counts.values())
    for kind, n in counts.most_common():
        print(f"{kind:26s} {100.0 * n / total:5.1f} %")
    m = result.metrics
    print(f"fleet 99 %: {m['exploration_time_s']} s; operator map 99 %: {m['operator_map_time_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

#!/usr/bin/env python3
"""When the operator and the fleet reach given shares of the map, spread mode only.

Runs ``flykites`` missions without tasks on one world, seeds 0..N-1, and
reads each run's coverage curves (the operator's map and the union of the
robots' maps, as fractions of the reachable free area).  Prints, for every
share, the median and range over the seeds of the first time at or above
it (seconds), and the median lag of the operator's 99 % behind the fleet's
in the same run: where the last percent of the operator time goes.

Usage: .venv/bin/python bench/coverage_milestones.py WORLD [--seeds 10] [--first 0] [--config YAML]
"""

import argparse
import statistics
import sys
from typing import Dict, Optional, Sequence

import numpy as np

from flykites.config import Config, load_config
from flykites.sim.mission import run_mission
from flykites.world.model import load_world

SHARES = (0.90, 0.95, 0.98, 0.99)


def first_time(times_s: np.ndarray, coverage: np.ndarray, share: float) -> Optional[float]:
    """First sample time [s] with ``coverage >= share``, None if never.

    ``times_s`` and ``coverage`` are (S,) arrays of the same length."""
    hits = np.nonzero(np.asarray(coverage) >= share)[0]
    return float(np.asarray(times_s)[hits[0]]) if len(hits) else None


def milestones(world_path: str, seed: int, shares: Sequence[float] = SHARES,
               config: Optional[Config] = None) -> Dict[str, Dict[float, Optional[float]]]:
    """{"operator": {share: time_s}, "fleet": {...}} of one spread-only mission."""
    result = run_mission(load_world(world_path), "flykites", 8, seed, config or Config(), tasks=[])
    trace = result.trace
    return {who: {share: first_time(trace.coverage_t, curve, share) for share in shares}
            for who, curve in (("operator", trace.operator_cov), ("fleet", trace.fleet_cov))}


def main(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=0, help="first seed")
    ap.add_argument("--config", default=None, help="YAML parameter file (default: built-in defaults)")
    args = ap.parse_args(argv)
    config = load_config(args.config) if args.config else Config()
    runs = []
    for seed in range(args.first, args.first + args.seeds):
        runs.append(milestones(args.world, seed, config=config))
        print(f"seed {seed}: operator " + ", ".join(f"{s:.0%} {runs[-1]['operator'][s]}" for s in SHARES),
              file=sys.stderr)
    print("| share | operator median [s] | operator range [s] | fleet median [s] |")
    print("|---|---:|---:|---:|")
    for share in SHARES:
        op = [r["operator"][share] for r in runs if r["operator"][share] is not None]
        fleet = [r["fleet"][share] for r in runs if r["fleet"][share] is not None]
        if not op or not fleet:
            print(f"| {share:.0%} | not reached on {args.seeds - len(op)} runs | | |")
            continue
        print(f"| {share:.0%} | {statistics.median(op):.1f} | {min(op):.1f}-{max(op):.1f} | "
              f"{statistics.median(fleet):.1f} |")
    lags = [r["operator"][0.99] - r["fleet"][0.99] for r in runs
            if r["operator"][0.99] is not None and r["fleet"][0.99] is not None]
    tails = [r["operator"][0.99] - r["operator"][0.95] for r in runs
             if r["operator"][0.99] is not None and r["operator"][0.95] is not None]
    if lags:
        print(f"operator 99 % after the fleet's, median {statistics.median(lags):.1f} s; "
              f"operator 95 -> 99 %, median {statistics.median(tails):.1f} s, max {max(tails):.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

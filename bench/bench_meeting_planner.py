"""Wall time of the meeting planner (eq. 5) on random instances.

Run by hand:  .venv/bin/python bench/bench_meeting_planner.py [--n 200] [--mip-n 30]

Prints p50 / p95 / max wall milliseconds of ``solve_tsptw`` on instances of
realistic size (8 frontiers, 6 candidates, 2 confirmed events) and of
``solve_mip`` on 5-frontier instances, plus how often each plan passed
``check_plan`` and the reward ratio of the approximate solver to the exact one.
"""

import argparse
import time
from typing import List

import numpy as np

from flykites.spread.meeting_planner import check_plan, random_problem, solve_mip, solve_tsptw


def _summary(name: str, ms: List[float]) -> str:
    a = np.asarray(ms)
    return (f"{name:<28s} n={len(a):4d}  p50={np.percentile(a, 50):7.1f} ms  "
            f"p95={np.percentile(a, 95):7.1f} ms  max={a.max():7.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="instances for solve_tsptw")
    ap.add_argument("--mip-n", type=int, default=30, help="5-frontier instances for solve_mip")
    ap.add_argument("--seed", type=int, default=10_000, help="first instance seed")
    args = ap.parse_args()

    solve_tsptw(random_problem(0))          # load OR-tools once, outside the figures
    ms, bad, reward = [], 0, []
    for k in range(args.n):
        p = random_problem(args.seed + k, n_frontiers=8, n_candidates=6, n_fixed=2)
        t = time.perf_counter()
        plan = solve_tsptw(p)
        ms.append((time.perf_counter() - t) * 1e3)
        bad += bool(check_plan(p, plan)) and plan.feasible
        reward.append(plan.reward)
    print(_summary("tsptw 8 frontiers", ms), f" invalid={bad}  mean reward={np.mean(reward):.2f}")

    ms_mip, ms_apx, ratio = [], [], []
    for k in range(args.mip_n):
        p = random_problem(args.seed + 50_000 + k, n_frontiers=5, n_candidates=6, n_fixed=2)
        t = time.perf_counter()
        exact = solve_mip(p)
        ms_mip.append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        apx = solve_tsptw(p)
        ms_apx.append((time.perf_counter() - t) * 1e3)
        ratio.append(apx.reward / exact.reward if exact.reward > 0 else 1.0)
    if not ms_mip:
        return
    print(_summary("mip 5 frontiers", ms_mip))
    print(_summary("tsptw 5 frontiers", ms_apx),
          f" reward tsptw/mip mean={np.mean(ratio):.3f} min={np.min(ratio):.3f}")


if __name__ == "__main__":
    main()

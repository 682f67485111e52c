#!/usr/bin/env python3
"""What knowing who already holds the relay decision would be worth.

Stage I of III-C1 keeps a relay's next meeting with its ring successor (and
with a predecessor in the same chain) to hand the decision on, then the
relay drives to its anchor.  The relay skips that meeting only when the
fleet's data shows the partner has the decision (``_knows_decision``); most
partners already have it from someone else by then, or have re-linked the
ring without us, and the relay learns that only by waiting
``meeting_wait_s`` at the meeting point.

This benchmark runs each mission twice: once as FlyKites is, once with an
*oracle* that no robot can have: a relay also skips a kept meeting when the
partner's true state says it holds a role of that decision (a chain
member) or no longer has us as a ring neighbour (the ring repair reached
it).  The difference bounds what any smarter handover rule could gain.

With ``--variant no-handover-map`` the second run instead keeps the
paper's rule but strips the map from a relay's data at a planned meeting
with a robot outside its chain (a ring-repair handover; chance encounters
keep it): it measures how much the map that relay brings from the
operator helps the spread robots.  ``--variant no-relay-map`` strips it at
chance encounters with such robots too.

Prints, per world, the medians (and T3's mean) of both variants and the
oracle's wins and losses by seed with a two-sided sign test, and how many
handover meetings only the oracle skipped, by kind: with a chain member
(and of those, how many within 5 s of the relay taking its own role), or
with a ring neighbour outside the chain.

Usage: .venv/bin/python bench/handover_oracle.py WORLD... [--seeds 20] [--first 0] [--workers 2]
       [--variant oracle|no-handover-map|no-relay-map]
"""

import argparse
import dataclasses
import multiprocessing
import statistics
import sys
from typing import Dict, List, Tuple

from flykites.agents import robot as robot_module
from flykites.eval.paired import sign_test_p
from flykites.sim.mission import run_mission
from flykites.world.model import load_world
from flykites.world.tasks import load_tasks_beside

#: metric name -> its label in the table (lower is better for all of them)
METRICS = {"finish_time_s": "finish [s]", "avg_task_latency_s": "avg. latency [s]",
           "max_task_latency_s": "max. latency [s]", "mean_t3_s": "mean T3 [s]",
           "exploration_time_s": "fleet exploration [s]", "operator_map_time_s": "operator map [s]"}

_paper_rule = robot_module.FlyKitesRobot._knows_decision
_paper_packet = robot_module.FlyKitesRobot.data_packet
_true_agents: Dict[str, object] = {}
#: (robot, partner, task, decision stamp) -> kind of the handover the oracle skipped, this mission
_skips: Dict[Tuple[str, str, int, float], str] = {}
FRESH_ROLE_S = 5.0   # a skip this soon after the relay took its role counts as "role just taken"


def _oracle_rule(self, partner: str) -> bool:
    """The paper's rule, or the partner's true state (see the module doc)."""
    if _paper_rule(self, partner):
        return True
    other = _true_agents.get(partner)
    role = self.role
    if role is None or other is None:
        return False
    if partner in role.chain:
        skip = other.role is not None and other.role.stamp_s >= role.stamp_s
        kind = "chain_fresh" if self.now - self.role_taken_s <= FRESH_ROLE_S else "chain_later"
    else:
        skip = self.name not in (other.pred, other.succ)
        kind = "outside"
    if skip:
        _skips.setdefault((self.name, partner, role.task_id, role.stamp_s), kind)
    return skip


def _strip_relay_map(self, meeting_with: str, to: str, planned_only: bool):
    """The paper's data packet, without the map when a relay sends it to a
    robot outside its chain: at planned meetings only (the handovers), or
    at chance encounters too."""
    data = _paper_packet(self, meeting_with, to)
    if self.role is not None and to and to != "operator" and to not in self.role.chain and \
            (meeting_with == to or not planned_only):
        data = dataclasses.replace(data, map=None)
    return data


def _packet_without_handover_map(self, meeting_with: str = "", to: str = ""):
    return _strip_relay_map(self, meeting_with, to, planned_only=True)


def _packet_without_relay_map(self, meeting_with: str = "", to: str = ""):
    return _strip_relay_map(self, meeting_with, to, planned_only=False)


def one_mission(job: Tuple[str, int, bool, str]) -> Tuple[str, int, bool, Dict[str, float]]:
    """Run one FlyKites mission (world path, seed, with the variant?, variant name); return its figures."""
    world_path, seed, changed, variant = job
    world = load_world(world_path)
    tasks = load_tasks_beside(world_path, world)
    if changed and variant == "oracle":
        robot_module.FlyKitesRobot._knows_decision = _oracle_rule
    if changed and variant == "no-handover-map":
        robot_module.FlyKitesRobot.data_packet = _packet_without_handover_map
    if changed and variant == "no-relay-map":
        robot_module.FlyKitesRobot.data_packet = _packet_without_relay_map
    _true_agents.clear()
    _skips.clear()

    def watch(engine) -> None:
        if not _true_agents:
            _true_agents.update(engine.agents)

    try:
        res = run_mission(world, method="flykites", robots=8, seed=seed, tasks=tasks,
                          time_limit_s=6000.0, on_step=watch)
    finally:
        robot_module.FlyKitesRobot._knows_decision = _paper_rule
        robot_module.FlyKitesRobot.data_packet = _paper_packet
    m = res.metrics
    t3 = [t["stages"]["T3"] for t in m["tasks"] if t["stages"].get("T3") is not None]
    figures = {k: float(m[k]) for k in METRICS if k in m and m[k] is not None}
    figures["mean_t3_s"] = statistics.mean(t3) if t3 else float("nan")
    figures["task_completion_pct"] = float(m["task_completion_pct"])
    for kind in ("chain_fresh", "chain_later", "outside"):
        figures["skips_" + kind] = float(sum(1 for k in _skips.values() if k == kind))
    return world_path, seed, changed, figures


def table(world_path: str, runs: Dict[Tuple[int, bool], Dict[str, float]], seeds: List[int], variant: str) -> str:
    lines = [f"### {world_path}, seeds {seeds[0]}-{seeds[-1]}", "",
             f"| figure | paper rule, median | {variant}, median | {variant} better - worse (p) |",
             "|---|---:|---:|---|"]
    for key, label in METRICS.items():
        base = [runs[(s, False)][key] for s in seeds]
        other = [runs[(s, True)][key] for s in seeds]
        wins = sum(1 for b, o in zip(base, other) if o < b)
        losses = sum(1 for b, o in zip(base, other) if o > b)
        if key == "mean_t3_s":
            cells = (f"{statistics.mean(base):.1f} (mean)", f"{statistics.mean(other):.1f} (mean)")
        else:
            cells = (f"{statistics.median(base):.1f}", f"{statistics.median(other):.1f}")
        lines.append(f"| {label} | {cells[0]} | {cells[1]} | {wins} - {losses} (p = {sign_test_p(wins, losses):.3f}) |")
    done = [runs[(s, o)]["task_completion_pct"] for s in seeds for o in (False, True)]
    lines.append("")
    lines.append(f"Task completion: {min(done):.0f}-{max(done):.0f} % in all {len(done)} missions.")
    if variant == "oracle":
        n = {k: int(sum(runs[(s, True)]["skips_" + k] for s in seeds)) for k in ("chain_fresh", "chain_later", "outside")}
        lines.append(f"Handovers only the oracle skipped: {sum(n.values())}; with a chain member that held the role: "
                     f"{n['chain_fresh'] + n['chain_later']} ({n['chain_fresh']} of them within {FRESH_ROLE_S:.0f} s "
                     f"of the relay taking its own); with a ring neighbour outside the chain that had re-linked "
                     f"the ring: {n['outside']}.")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("worlds", nargs="+", help="world files, each with its .tasks.yaml beside it")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--variant", choices=("oracle", "no-handover-map", "no-relay-map"), default="oracle")
    args = ap.parse_args(argv)
    seeds = list(range(args.first, args.first + args.seeds))
    jobs = [(w, s, o, args.variant) for w in args.worlds for s in seeds for o in (False, True)]
    results: Dict[str, Dict[Tuple[int, bool], Dict[str, float]]] = {w: {} for w in args.worlds}
    with multiprocessing.Pool(args.workers) as pool:
        for i, (w, s, o, figures) in enumerate(pool.imap_unordered(one_mission, jobs), 1):
            results[w][(s, o)] = figures
            print(f"\r{i}/{len(jobs)} missions", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print("\n\n".join(table(w, results[w], seeds, args.variant) for w in args.worlds))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Tests of the spread-mode meeting planner: the constrained two-vehicle routing of eq. (5).

Random instances come from ``random_problem`` (seeded numpy, Euclidean travel
times at 0.6 m/s in a 30 m square).  Quality tolerance of the approximate
solver: on 20 instances with 5 frontiers its reward must average at least
80 % of the exact (CP-SAT) reward, never exceed it, and it must find a
feasible plan whenever the exact solver does.  The exact solver itself is
checked against plain enumeration on tiny instances.  Generous time caps are
passed so that results do not depend on the machine's load.
"""

import dataclasses
import itertools
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np
import pytest

from flykites.spread.meeting_planner import (
    FixedEvent, MeetingPlan, MeetingProblem, check_plan, fallback_plan, plan_meeting,
    random_problem, solve_mip, solve_tsptw)

CAP_TSPTW = 1.0
CAP_MIP = 20.0


def line_problem(xs: Sequence[float], **kw) -> MeetingProblem:
    """Nodes on a line at positions ``xs`` (m), travelled at 1 m/s."""
    x = np.asarray(xs, dtype=float)
    args = dict(t0_s=100.0, travel_s=np.abs(x[:, None] - x[None, :]), frontier_nodes=(),
                frontier_reward=(), candidate_nodes=(0,), fixed_i=(), fixed_j=(),
                deadline_s=400.0, min_gap_s=20.0)
    args.update(kw)
    return MeetingProblem(**args)


def stop_index(plan: MeetingPlan, robot: str, kind: str) -> List[int]:
    kinds = plan.kinds_i if robot == "i" else plan.kinds_j
    return [k for k, kd in enumerate(kinds) if kd == kind]


# --------------------------------------------------------------------------
# independent optimum by enumeration (tiny instances only)
# --------------------------------------------------------------------------

def _robot_ok(p: MeetingProblem, r: int, seq: Sequence[Tuple[str, int]], meet: Optional[float]
              ) -> Tuple[bool, float]:
    """Walk ``seq`` (("f", node) / ("e", k) / ("m", node)); returns (windows ok, arrival at the meeting)."""
    fixed = p.fixed_i if r == 0 else p.fixed_j
    node = p.start_i if r == 0 else p.start_j
    st = p.start_time_i_s if r == 0 else p.start_time_j_s
    t = p.t0_s if st is None else st
    a_meet = math.inf
    for kind, ref in seq:
        v = fixed[ref].node if kind == "e" else ref
        a = t + p.travel_s[node, v]
        if kind == "e":
            if a > fixed[ref].latest_s:
                return False, a_meet
            t = max(a, fixed[ref].earliest_s) + fixed[ref].dwell_s
        elif kind == "m":
            a_meet = a
            if meet is None:
                return math.isfinite(a), a
            t = meet + p.meet_dwell_s
        else:
            t = a
        node = v
    return math.isfinite(t), a_meet


def brute_force_reward(p: MeetingProblem) -> Optional[float]:
    """Best reward over every assignment, order and meeting node (None if infeasible)."""
    frontiers = list(p.frontier_nodes)
    reward = dict(zip(p.frontier_nodes, p.frontier_reward))
    meet_nodes = sorted(set(p.candidate_nodes) | {0})
    lb = p.t0_s + p.min_gap_s
    best = None
    for c in meet_nodes:
        for owner in itertools.product((None, 0, 1), repeat=len(frontiers)):
            seqs = []
            for r, fixed in ((0, p.fixed_i), (1, p.fixed_j)):
                items = ([("f", f) for f, o in zip(frontiers, owner) if o == r]
                         + [("e", k) for k in range(len(fixed))] + [("m", c)])
                ok = []
                for perm in itertools.permutations(items):
                    ev = [ref for kind, ref in perm if kind == "e"]
                    if perm[-1][0] == "f" or ev != sorted(ev):
                        continue
                    good, a = _robot_ok(p, r, perm, None)
                    if good:
                        ok.append((a, perm))
                seqs.append(ok)
            value = sum(reward[f] for f, o in zip(frontiers, owner) if o is not None)
            if best is not None and value <= best:
                continue
            for (a_i, s_i), (a_j, s_j) in itertools.product(*seqs):
                m = max(a_i, a_j, lb)
                if m <= p.deadline_s and _robot_ok(p, 0, s_i, m)[0] and _robot_ok(p, 1, s_j, m)[0]:
                    best = value
                    break
    return best


# --------------------------------------------------------------------------
# random instances
# --------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(8))
def test_random_plans_are_valid(seed):
    p = random_problem(seed, n_frontiers=8, n_candidates=6, n_fixed=2)
    plan = solve_tsptw(p, CAP_TSPTW)
    assert plan.feasible and plan.solver in ("tsptw", "fallback")
    assert check_plan(p, plan) == []
    assert set(plan.frontiers_i).isdisjoint(plan.frontiers_j)
    assert p.t0_s + p.min_gap_s - 1e-3 <= plan.meet_time_s <= p.deadline_s + 1e-3


def test_approximation_against_exact():
    ratios = []
    for seed in range(20):
        p = random_problem(500 + seed, n_frontiers=5, n_candidates=6, n_fixed=2)
        exact = solve_mip(p, CAP_MIP)
        approx = solve_tsptw(p, CAP_TSPTW)
        assert check_plan(p, exact) == [] and check_plan(p, approx) == []
        if exact.feasible:
            assert approx.feasible
        assert approx.reward <= exact.reward + 1e-6      # the exact one is optimal
        ratios.append(approx.reward / exact.reward if exact.reward > 0 else 1.0)
    assert np.mean(ratios) >= 0.8


@pytest.mark.parametrize("seed", range(4))
def test_mip_is_exact_on_tiny_instances(seed):
    p = random_problem(900 + seed, n_frontiers=3, n_candidates=2, n_fixed=2)
    best = brute_force_reward(p)
    exact = solve_mip(p, CAP_MIP)
    assert best is not None and exact.feasible
    assert exact.reward == pytest.approx(best, abs=1e-6)
    assert solve_tsptw(p, CAP_TSPTW).reward <= best + 1e-6


# --------------------------------------------------------------------------
# hand-made instances
# --------------------------------------------------------------------------

@pytest.mark.parametrize("solver", ["tsptw", "mip"])
def test_confirmed_meeting_is_kept_and_the_new_one_follows_it(solver):
    # node 0 at 0 m, frontier 1 at 10 m, confirmed event of i at node 2 (30 m) at t0 + 40 exactly;
    # the next meeting may not be before t0 + 45, so it comes after i's event
    ev = FixedEvent(node=2, earliest_s=140.0, latest_s=140.0, dwell_s=3.0, label="meet k")
    p = line_problem([0.0, 10.0, 30.0, 20.0], frontier_nodes=(1,), frontier_reward=(5.0,),
                     candidate_nodes=(3,), fixed_i=(ev,), min_gap_s=45.0, deadline_s=200.0)
    plan = plan_meeting(p, solver, CAP_MIP if solver == "mip" else CAP_TSPTW)
    assert check_plan(p, plan) == []
    k_ev, k_meet = stop_index(plan, "i", "fixed")[0], stop_index(plan, "i", "meet")[0]
    assert plan.route_i[k_ev] == 2 and plan.arrival_i[k_ev] <= 140.0 + 1e-3
    assert k_ev < k_meet
    assert plan.meet_time_s >= 145.0 - 1e-3       # the robot waits until 140 and stays 3 s
    assert plan.reward == pytest.approx(5.0)


@pytest.mark.parametrize("solver", ["tsptw", "mip"])
def test_meeting_before_a_later_return(solver):
    # j must be back at node 2 (40 m) by t0 + 100 and stay 10 s; the deadline is t0 + 50
    ret = FixedEvent(node=2, earliest_s=100.0, latest_s=200.0, dwell_s=10.0, label="operator")
    p = line_problem([0.0, -15.0, 40.0, 5.0], frontier_nodes=(1,), frontier_reward=(3.0,),
                     candidate_nodes=(3,), fixed_j=(ret,), deadline_s=150.0)
    plan = plan_meeting(p, solver, CAP_MIP if solver == "mip" else CAP_TSPTW)
    assert check_plan(p, plan) == []
    k_ret, k_meet = stop_index(plan, "j", "fixed")[0], stop_index(plan, "j", "meet")[0]
    assert k_meet < k_ret and plan.arrival_j[k_ret] <= 200.0 + 1e-3
    assert plan.reward == pytest.approx(3.0)       # 0 -> frontier (15 s) -> meeting (20 s) fits


@pytest.mark.parametrize("solver", ["tsptw", "mip"])
def test_deadline_limits_the_frontiers(solver):
    # a frontier 40 m away: 80 s there and back, a deadline 50 s after t0, no later event
    tight = line_problem([0.0, 40.0], frontier_nodes=(1,), frontier_reward=(10.0,), deadline_s=150.0)
    loose = dataclasses.replace(tight, deadline_s=190.0)
    at_frontier = dataclasses.replace(tight, candidate_nodes=(1,))     # meet at the frontier
    for p, reward in ((tight, 0.0), (loose, 10.0), (at_frontier, 10.0)):
        plan = plan_meeting(p, solver, CAP_MIP if solver == "mip" else CAP_TSPTW)
        assert plan.feasible and check_plan(p, plan) == []
        assert plan.meet_time_s <= p.deadline_s + 1e-3
        assert plan.reward == pytest.approx(reward)
    plan = plan_meeting(at_frontier, solver, CAP_MIP if solver == "mip" else CAP_TSPTW)
    assert plan.meet_node == 1 and plan.meet_time_s == pytest.approx(140.0)


@pytest.mark.parametrize("solver", ["tsptw", "mip"])
def test_infeasible_instance_gives_the_fallback(solver):
    # i's confirmed event is 50 m away but due in 30 s: nothing can be feasible
    ev = FixedEvent(node=1, earliest_s=130.0, latest_s=130.0)
    p = line_problem([0.0, 50.0, 10.0], frontier_nodes=(2,), frontier_reward=(1.0,), fixed_i=(ev,))
    plan = plan_meeting(p, solver, 1.0)
    assert not plan.feasible and plan.solver == "fallback" and plan.reward == 0.0
    assert check_plan(p, plan) != []
    assert plan.meet_node == 0
    # both go back to node 0 after their events: i reaches node 1 at 150, node 0 at 200
    assert plan.meet_time_s == pytest.approx(200.0)
    assert fallback_plan(p).feasible is False


def test_unreachable_meeting_points_give_an_infeasible_plan():
    travel = np.array([[0.0, np.inf], [np.inf, 0.0]])
    p = MeetingProblem(t0_s=0.0, travel_s=travel, frontier_nodes=(), frontier_reward=(),
                       candidate_nodes=(1,), fixed_i=(), fixed_j=(), deadline_s=10.0,
                       start_i=0, start_j=1)
    for solver in ("tsptw", "mip"):
        plan = plan_meeting(p, solver)
        assert not plan.feasible and plan.meet_time_s == math.inf


@pytest.mark.parametrize("solver", ["tsptw", "mip"])
def test_unreachable_frontiers_are_never_chosen(solver):
    p = random_problem(77, n_frontiers=5, n_candidates=4, n_fixed=2)
    travel = p.travel_s.copy()
    cut = [1, 3]
    travel[cut, :] = np.inf
    travel[:, cut] = np.inf
    travel[cut, cut] = 0.0
    reward = tuple(1000.0 if f in cut else w for f, w in zip(p.frontier_nodes, p.frontier_reward))
    q = dataclasses.replace(p, travel_s=travel, frontier_reward=reward)
    plan = plan_meeting(q, solver, CAP_MIP if solver == "mip" else CAP_TSPTW)
    assert plan.feasible and check_plan(q, plan) == []
    assert not set(cut) & set(plan.frontiers_i + plan.frontiers_j)
    assert plan.reward > 0


def test_deadline_is_relaxed_before_the_gap():
    p = line_problem([0.0, 3.0], frontier_nodes=(1,), frontier_reward=(2.0,), deadline_s=110.0)
    for plan in (solve_tsptw(p, CAP_TSPTW), solve_mip(p, CAP_MIP)):   # t0 + min_gap = 120 > deadline
        assert plan.feasible and plan.deadline_relaxed and not plan.min_gap_relaxed
        assert check_plan(p, plan) == []
        assert plan.meet_time_s >= 120.0 - 1e-3
        assert plan.reward == pytest.approx(2.0)
        strict = dataclasses.replace(plan, deadline_relaxed=False)
        assert any("after the deadline" in v for v in check_plan(p, strict))
    loose = solve_tsptw(dataclasses.replace(p, deadline_s=200.0), CAP_TSPTW)
    assert not loose.deadline_relaxed and not loose.min_gap_relaxed


def test_over_committed_pair_meets_after_its_events():
    # Robot i must be at node 1 (40 s away) at t = 150; no meeting fits by
    # the deadline (130): the pair meets at node 1 once both can be there,
    # keeping the gap (not on the spot, now).
    ev = FixedEvent(1, 150.0, 150.0, 2.0, "meet:k")
    p = line_problem([0.0, 40.0], candidate_nodes=(0, 1), fixed_i=(ev,), deadline_s=130.0)
    plan = solve_tsptw(p, CAP_TSPTW)
    assert plan.feasible and plan.deadline_relaxed and not plan.min_gap_relaxed
    assert check_plan(p, plan) == []
    assert plan.meet_node == 1 and plan.meet_time_s == pytest.approx(140.0, abs=1e-2)


def test_min_gap_is_relaxed_only_when_needed():
    # The confirmed event leaves no 20 s before it, and nothing after it
    # fits the relaxed deadline either (back at node 0 by 150 + 50 > 180).
    ev = FixedEvent(1, 150.0, 150.0, 0.0, "meet:k")
    p = line_problem([0.0, 50.0], fixed_i=(ev,), deadline_s=130.0)
    for plan in (solve_tsptw(p, CAP_TSPTW), solve_mip(p, CAP_MIP)):
        assert plan.feasible and plan.min_gap_relaxed and check_plan(p, plan) == []
        assert plan.meet_time_s < 120.0
        strict = dataclasses.replace(plan, min_gap_relaxed=False)
        assert any("earlier than t0 + gap" in v for v in check_plan(p, strict))


def test_different_start_times_and_nodes():
    p = dataclasses.replace(random_problem(5, n_frontiers=6), start_j=7, start_time_j_s=1015.0)
    for solver in ("tsptw", "mip"):
        plan = plan_meeting(p, solver, CAP_MIP if solver == "mip" else CAP_TSPTW)
        assert plan.feasible and check_plan(p, plan) == []
        assert plan.arrival_j[0] >= 1015.0 + p.travel_s[7, plan.route_j[0]] - 1e-6


def test_results_are_deterministic():
    p = random_problem(123, n_frontiers=8)
    for solver, cap in (("tsptw", CAP_TSPTW), ("mip", CAP_MIP)):
        a = plan_meeting(p, solver, cap)
        b = plan_meeting(dataclasses.replace(p, travel_s=p.travel_s.copy()), solver, cap)
        a.wall_ms = b.wall_ms = 0.0
        assert a == b


# --------------------------------------------------------------------------
# validator and dispatcher
# --------------------------------------------------------------------------

def test_check_plan_finds_violations():
    p = random_problem(3, n_frontiers=8)
    plan = solve_tsptw(p, CAP_TSPTW)
    assert plan.reward > 0 and check_plan(p, plan) == []
    # without the role lists the validator matches the route by itself
    assert check_plan(p, dataclasses.replace(plan, kinds_i=[], kinds_j=[])) == []
    late = dataclasses.replace(plan, meet_time_s=p.deadline_s + 5.0)
    assert any("deadline" in v for v in check_plan(p, late))
    f = (plan.frontiers_i + plan.frontiers_j)[0]
    shared = dataclasses.replace(plan, frontiers_i=sorted(set(plan.frontiers_i) | {f}),
                                 frontiers_j=sorted(set(plan.frontiers_j) | {f}))
    assert any("both robots" in v for v in check_plan(p, shared))
    fast = dataclasses.replace(plan, arrival_i=[a - 5.0 for a in plan.arrival_i])
    assert any("before" in v for v in check_plan(p, fast))
    k = stop_index(plan, "i", "fixed")[0]
    dropped = dataclasses.replace(plan, route_i=plan.route_i[:k] + plan.route_i[k + 1:],
                                  arrival_i=plan.arrival_i[:k] + plan.arrival_i[k + 1:],
                                  kinds_i=plan.kinds_i[:k] + plan.kinds_i[k + 1:])
    assert any("confirmed events" in v for v in check_plan(p, dropped))
    rich = dataclasses.replace(plan, reward=plan.reward + 1.0)
    assert any("reward" in v for v in check_plan(p, rich))


def test_plan_meeting_dispatch_and_bad_input():
    p = random_problem(11, n_frontiers=4)
    for solver in ("tsptw", "mip"):
        plan = plan_meeting(p, solver, 2.0)
        assert plan.wall_ms > 0 and plan.solver in (solver, "fallback")
    with pytest.raises(ValueError):
        plan_meeting(p, "greedy")
    with pytest.raises(ValueError):
        plan_meeting(dataclasses.replace(p, frontier_nodes=(99,), frontier_reward=(1.0,)))
    with pytest.raises(ValueError):
        plan_meeting(dataclasses.replace(p, travel_s=p.travel_s[:, :3]))

"""Glue between a robot's map and the meeting planner (eq. 5) and the return rule (eq. 6).

:func:`next_meeting` turns what the planning robot knows at a meeting c_ij
(the merged map M_ij, its frontiers F_ij, both robots' confirmed events and
the fleet's return times) into a :class:`MeetingProblem`, solves it, and
applies the latency-bounded return rule:

* eq. 6: ``T^_h(t) = T_h - t + max_i t^i_h``.  Returns already confirmed by
  some messenger count as future ``t^i_h`` (a careful reading: a robot that
  knows a messenger is on its way must not send a second one).
* After the planned meeting (p+, t+), if neither robot could reach the
  operator by ``t + T^_h(t)``, the preceding robot (the planner) becomes the
  messenger: a return event to the operator's last known position is added
  to its plan and eq. 5 is solved again with it.
"""

import dataclasses
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..agents.packets import PlanEvent
from ..config import Config
from ..frontier import Frontier
from ..nav import NavGraph
from .meeting_planner import FixedEvent, MeetingPlan, MeetingProblem, plan_meeting

Point = Tuple[float, float]

EXCHANGE_S = 3.0   # time a meeting or a return takes (handshake over the radio)
UNKNOWN_WAY_FACTOR = 2.0   # a way home not on the map: this many times the straight line


@dataclass
class MeetingDecision:
    """The outcome of one planning call at a meeting c_ij."""

    meet_point: Point
    meet_time_s: float
    goals_i: List[Point]          # frontier goals of the planner, in route order
    goals_j: List[Point]          # frontier goals of the partner
    return_event: Optional[PlanEvent]   # the planner's return to the operator (eq. 6), if any
    plans: List[MeetingPlan]      # every solver call made (for metrics)


def return_deadline(returns: Dict[str, float], planned: Dict[str, float], latency_s: float) -> float:
    """``t + T^_h(t)`` of eq. 6: the latest time the next return may happen."""
    # A non-finite time (a return whose way was unknown, from an older
    # version or a bad packet) would put every meeting at t = inf.
    last = max([t for t in list(returns.values()) + list(planned.values()) if math.isfinite(t)] + [0.0])
    return last + latency_s


def _select_frontiers(frontiers: Sequence[Frontier], here_dist: np.ndarray, k: int) -> List[int]:
    """The k frontiers with the best gain per metre from the meeting point."""
    scores = []
    for index, f in enumerate(frontiers):
        d = here_dist[index]
        if not math.isfinite(d):
            continue
        scores.append((-(f.gain + 1.0) / (d + 5.0), index))
    scores.sort()
    return [index for _, index in scores[:k]]


def next_meeting(nav: NavGraph, frontiers: Sequence[Frontier], here: Point, now_s: float,
                 events_i: Sequence[PlanEvent], events_j: Sequence[PlanEvent],
                 returns: Dict[str, float], planned_returns: Dict[str, float],
                 operator_point: Point, config: Config,
                 allow_return: bool = True, news_for_operator: bool = False) -> MeetingDecision:
    """Plan the next meeting of the planner i and its partner j (eq. 5 + eq. 6).

    Args:
        nav: navigation graph of the merged map M_ij.
        frontiers: frontiers F_ij of the merged map.
        here: the meeting point p_ij (both robots stand there), metres.
        now_s: t_ij.
        events_i, events_j: the other confirmed events of each robot
            (chronological); they stay fixed.
        returns, planned_returns: t^k_h known to the pair, and arrival times
            of returns already confirmed.
        operator_point: the operator's last known position.
        allow_return: False when the planner already has a return planned.
        news_for_operator: the pair holds news of its own task that the
            operator has not heard of: the planner becomes the messenger now,
            however much of T^_h is left (not in the paper; config
            task_news_goes_home).
    """
    speed = config.robot_speed_mps
    slack = config.nav_slack
    sel_field = nav.field(here)
    if sel_field is not None and frontiers:
        here_dist = sel_field.distances_to(np.array([f.goal for f in frontiers], dtype=float))
    else:
        here_dist = np.full(len(frontiers), math.inf)
    chosen = _select_frontiers(frontiers, here_dist, config.max_plan_frontiers)
    deadline = return_deadline(returns, planned_returns, config.return_latency_s)
    plans: List[MeetingPlan] = []
    home = nav.field(operator_point)
    # News of a task is what the operator waits for (stage T1): it goes now.
    urgent = deadline - now_s < 0.5 * config.return_latency_s or news_for_operator
    if not urgent or not allow_return:
        decision = _solve(nav, frontiers, chosen, here, now_s, events_i, events_j, deadline, config, plans)
        if not allow_return:
            return decision
        # Return rule (eq. 6): can either robot still reach the operator in
        # time after the planned meeting?
        back = _way_home_s(home, decision.meet_point, operator_point, speed, slack)
        if decision.meet_time_s + EXCHANGE_S + back <= deadline:
            return decision
    # Either the check failed, or so little of T^_h is left that no useful
    # meeting fits before it (a careful reading: waiting for the check to
    # fail only idles the pair), or the pair has task news: the planner
    # becomes the messenger now.
    arrival = now_s + _way_home_s(home, here, operator_point, speed, slack)
    ret = PlanEvent("return", "operator", tuple(operator_point), arrival)
    events_i2 = sorted(list(events_i) + [ret], key=lambda e: e.time_s)
    new_deadline = max(deadline, arrival + config.return_latency_s)
    decision = _solve(nav, frontiers, chosen, here, now_s, events_i2, events_j, new_deadline, config, plans,
                      return_event=ret, return_by=deadline + config.messenger_slack_s)
    return decision


def _way_home_s(home, start: Point, operator_point: Point, speed: float, slack: float) -> float:
    """Travel time [s] from ``start`` to the operator's last known place on the
    merged map (``home``: its distance field, or None).  When that place is not
    linked to ``start`` on the map (the operator walked into a part this pair
    has not seen), UNKNOWN_WAY_FACTOR x the straight line: an infinite time
    would make T^_h infinite and every later meeting of the fleet planned at
    t = inf, and it passed eq. 6's check after the meeting unexamined."""
    metres = home.distance_to(start) if home is not None else math.inf
    if not math.isfinite(metres):
        metres = math.hypot(start[0] - operator_point[0], start[1] - operator_point[1]) * UNKNOWN_WAY_FACTOR
    return metres / speed * slack


def _solve(nav: NavGraph, frontiers: Sequence[Frontier], chosen: List[int], here: Point, now_s: float,
           events_i: Sequence[PlanEvent], events_j: Sequence[PlanEvent], deadline: float, config: Config,
           plans: List[MeetingPlan], return_event: Optional[PlanEvent] = None,
           return_by: float = math.inf) -> MeetingDecision:
    points: List[Point] = [here]
    frontier_nodes = []
    rewards = []
    for index in chosen:
        frontier_nodes.append(len(points))
        points.append(tuple(frontiers[index].goal))
        rewards.append(float(frontiers[index].gain) + 1.0)

    def fixed(events: Sequence[PlanEvent]) -> Tuple[FixedEvent, ...]:
        out = []
        for ev in events:
            node = len(points)
            points.append(tuple(ev.point))
            if ev.kind == "return":
                # Any time within an hour (the solver needs finite windows).
                latest = max(ev.time_s, now_s) + 3600.0
                if ev is return_event:
                    # Eq. 6's new return is due by ``return_by`` (config
                    # messenger_slack_s), or at once if it cannot make that:
                    # with the open window the route may put it after far
                    # frontiers (cave seed 7, spread only: a return planned
                    # 700 s ahead held every pair's deadline, and nobody
                    # came home for 290 s).
                    latest = min(latest, max(return_by, ev.time_s))
                out.append(FixedEvent(node, now_s, latest, EXCHANGE_S, "return"))
            else:
                # A confirmed meeting may be reached a little late (the partner
                # waits up to meeting_wait_s); an overdue one is due right now.
                t = max(ev.time_s, now_s)
                out.append(FixedEvent(node, t, t + 0.5 * config.meeting_wait_s, EXCHANGE_S,
                                      f"{ev.kind}:{ev.partner}"))
        return tuple(out)

    fixed_i = fixed(events_i)
    fixed_j = fixed(events_j)
    candidates = [0] + frontier_nodes
    travel = nav.distance_matrix(points) / config.robot_speed_mps * config.nav_slack
    problem = MeetingProblem(
        t0_s=now_s, travel_s=travel, frontier_nodes=tuple(frontier_nodes), frontier_reward=tuple(rewards),
        candidate_nodes=tuple(candidates), fixed_i=fixed_i, fixed_j=fixed_j,
        deadline_s=max(deadline, now_s + config.min_meeting_gap_s), min_gap_s=config.min_meeting_gap_s,
        meet_dwell_s=EXCHANGE_S)
    plan = plan_meeting(problem, solver=config.meeting_solver, time_cap_s=config.planner_time_cap_s)
    plans.append(plan)
    if config.relax_for_far_frontiers and plan.reward_before <= 0.0 and frontier_nodes:
        # Not in the paper: no frontier fits before t + T^_h (eq. 5), so the
        # pair would meet again at once and put its frontiers off to after
        # that meeting, at every meeting: it stays where it is while the last
        # frontiers lie farther than T^_h (cave, seed 0: one pair met five
        # times in a row from t = 1570 s, 20 s apart, while the fleet's map
        # stayed at 98.5 % from 1500 to 2100 s).  The deadline is stretched so that the nearest frontier
        # fits after both robots' confirmed events; the return rule (eq. 6)
        # then makes one of them the messenger.
        nearest = float(np.min(travel[0, frontier_nodes]))
        busy_until = max([now_s] + [ev.earliest_s + ev.dwell_s for ev in fixed_i + fixed_j
                                    if ev.label != "return"])
        late = busy_until + nearest + config.min_meeting_gap_s
        if math.isfinite(nearest) and late > problem.deadline_s:
            stretched = plan_meeting(dataclasses.replace(problem, deadline_s=late), solver=config.meeting_solver,
                                     time_cap_s=config.planner_time_cap_s)
            plans.append(stretched)
            if stretched.reward_before > 0.0:
                plan = stretched
    goals_i = [points[n] for n in plan.route_i if n in plan.frontiers_i]
    goals_j = [points[n] for n in plan.route_j if n in plan.frontiers_j]
    if return_event is not None:
        # The planned arrival at the operator is where the route puts it.
        ret_nodes = [f.node for f, ev in zip(fixed_i, events_i) if ev is return_event]
        if ret_nodes and ret_nodes[0] in plan.route_i:
            k = plan.route_i.index(ret_nodes[0])
            if k < len(plan.arrival_i) and math.isfinite(plan.arrival_i[k]):
                return_event = PlanEvent("return", "operator", return_event.point,
                                         max(float(plan.arrival_i[k]), now_s))
    meet_time = float(plan.meet_time_s)
    if not math.isfinite(meet_time):
        # Infeasible and some confirmed event cannot be reached on the merged
        # map (the planner then gives an infinite time): a meeting nobody can
        # keep would tie the pair forever, so they meet at the latest
        # admissible time instead (the unreachable event is missed and retried).
        meet_time = problem.deadline_s
    return MeetingDecision(meet_point=points[plan.meet_node], meet_time_s=meet_time,
                           goals_i=goals_i, goals_j=goals_j, return_event=return_event, plans=plans)

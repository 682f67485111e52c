"""The robot-side adapter of the meeting planner (flykites.spread.coordination)."""

import math

import numpy as np

from flykites.agents.packets import PlanEvent
from flykites.config import Config
from flykites.frontier import Frontier
from flykites.nav import NavGraph
from flykites.spread.coordination import EXCHANGE_S, _select_frontiers, next_meeting, return_deadline

RES = 0.1


def two_rooms() -> NavGraph:
    """Two 4 m x 4 m rooms, known free, with a solid wall between them (no door)."""
    m = np.zeros((40, 90), dtype=np.int8)
    m[:, 40:50] = 100
    return NavGraph(m, RES, (0.0, 0.0), radius_m=0.15)


def operator_behind_the_wall():
    """(nav, pair's place, one frontier, operator's place): the pair in the left
    of :func:`two_rooms`, the operator in the right room, not linked on this map."""
    frontier = Frontier(id=0, cells=np.zeros((1, 2), dtype=np.int64), centroid=(3.0, 3.0), goal=(3.0, 3.0),
                        size=10, gain=40.0)
    return two_rooms(), (1.0, 1.0), frontier, (7.0, 2.0)


def corridor_pair(frontier_x: float):
    """A 30 m x 2 m known-free corridor: the pair at x = 5 m, the operator at
    x = 1 m, one frontier (gain 40) at ``frontier_x``."""
    nav = NavGraph(np.zeros((20, 300), dtype=np.int8), RES, (0.0, 0.0), radius_m=0.15)
    goal = (frontier_x, 1.0)
    frontier = Frontier(id=0, cells=np.zeros((1, 2), dtype=np.int64), centroid=goal, goal=goal, size=10, gain=40.0)
    return nav, (5.0, 1.0), (1.0, 1.0), frontier


def test_a_confirmed_event_nobody_can_reach_gives_a_finite_meeting_time():
    """An infeasible plan with an unreachable event once made the pair meet
    at t = inf, which froze both robots for the rest of the mission."""
    nav = two_rooms()
    here = (1.0, 1.0)
    frontier = Frontier(id=0, cells=np.zeros((1, 2), dtype=np.int64), centroid=(3.0, 3.0), goal=(3.0, 3.0),
                        size=10, gain=40.0)
    behind_the_wall = PlanEvent("meet", "robot_9", (7.0, 2.0), 20.0)   # in the other room
    config = Config()
    decision = next_meeting(nav, [frontier], here, 10.0, [behind_the_wall], [], {"robot_1": 10.0}, {},
                            here, config, allow_return=False)
    assert math.isfinite(decision.meet_time_s)
    assert 10.0 < decision.meet_time_s <= 10.0 + config.return_latency_s + config.min_meeting_gap_s
    assert not decision.plans[-1].feasible


def test_an_operator_off_the_merged_map_gives_a_finite_return():
    """The operator walked where the pair has not mapped (the other room):
    the messenger's arrival was once inf, T^_h became inf with it, and the
    whole fleet planned its meetings at t = inf (a soak deadlock)."""
    nav, here, frontier, operator = operator_behind_the_wall()
    config = Config()
    now = 100.0
    last_return = now - config.return_latency_s + 5.0   # T^_h nearly spent: a messenger is due
    decision = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": last_return}, {},
                            operator, config)
    assert decision.return_event is not None
    straight = math.hypot(operator[0] - here[0], operator[1] - here[1])
    assert now + straight / config.robot_speed_mps <= decision.return_event.time_s < math.inf
    assert math.isfinite(decision.meet_time_s)


def test_the_return_deadline_ignores_times_that_are_not_finite():
    assert return_deadline({"robot_1": 100.0}, {"robot_2": math.inf}, 60.0) == 160.0
    assert return_deadline({}, {"robot_2": math.nan}, 60.0) == 60.0


def test_a_pair_whose_frontiers_lie_beyond_the_deadline_goes_for_them():
    """Cave, seed 0: the last frontiers lay farther than t + T^_h, so every
    plan met again 20 s later and put them off to after that meeting (one
    pair five times in a row).  The deadline is stretched to the nearest
    frontier (not in the paper), and without the stretch the old plan comes back."""
    corridor = np.zeros((20, 600), dtype=np.int8)       # 60 m x 2 m, known free
    nav = NavGraph(corridor, RES, (0.0, 0.0), radius_m=0.15)
    here, far = (1.0, 1.0), (55.0, 1.0)
    frontier = Frontier(id=0, cells=np.zeros((1, 2), dtype=np.int64), centroid=far, goal=far, size=10, gain=40.0)
    now = 100.0
    config = Config()
    deadline = now + config.return_latency_s
    travel = 54.0 / config.robot_speed_mps
    assert travel > config.return_latency_s
    stretched = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now}, {}, here, config,
                             allow_return=False)
    assert stretched.plans[-1].reward_before > 0
    assert stretched.meet_time_s > deadline and stretched.meet_time_s >= now + travel
    plain = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now}, {}, here,
                         config.replace(relax_for_far_frontiers=False), allow_return=False)
    assert plain.plans[-1].reward_before == 0
    assert plain.meet_time_s <= deadline


def test_news_of_a_task_makes_the_planner_the_messenger_while_the_deadline_is_far():
    """Not in the paper (config task_news_goes_home): a pair that holds news
    of a task the operator has not heard of sends its messenger now, even
    with most of T^_h left; without news the return rule sends none."""
    nav, here, operator, frontier = corridor_pair(8.0)
    now = 100.0
    config = Config()
    quiet = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now}, {}, operator, config)
    assert quiet.return_event is None
    news = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now}, {}, operator, config,
                        news_for_operator=True)
    assert news.return_event is not None
    assert news.return_event.time_s >= now + 4.0 / config.robot_speed_mps


def test_the_messengers_return_is_due_within_the_latency_bound():
    """Eq. 6: the messenger reaches the operator by t + T^_h (config
    messenger_slack_s = 0); an open window lets the route visit a frontier
    first and come home after the bound."""
    nav, here, operator, frontier = corridor_pair(16.0)
    now = 100.0
    returns = {"robot_1": now - 50.0}
    config = Config()
    deadline = return_deadline(returns, {}, config.return_latency_s)
    bound = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator,
                         config.replace(messenger_slack_s=0.0))
    assert bound.return_event is not None
    assert bound.return_event.time_s <= deadline
    assert bound.meet_time_s > bound.return_event.time_s        # home first, the frontier after
    loose = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator,
                         config.replace(messenger_slack_s=float("inf")))
    assert loose.return_event.time_s > deadline + 30.0



def test_eq6_checks_the_way_back_after_the_meeting_when_the_operator_is_off_the_map():
    """With the operator's place not linked on the merged map, the check
    "can either robot still reach the operator in time after the planned
    meeting?" once passed unexamined (an infinite way counted as fitting):
    no messenger until T^_h was nearly spent.  It now uses the same estimate
    as the messenger's arrival."""
    nav, here, frontier, operator = operator_behind_the_wall()
    config = Config()
    now = 100.0
    # 35 s of T^_h left: not yet urgent (that is < T_h / 2).  The pair meets at
    # (3, 3) at 120 s; from there the estimate home is 2 x 4.1 m at 0.6 m/s
    # x 1.15 = 15.8 s, so 120 + 3 + 15.8 s is past the deadline of 135 s.
    last_return = now - 25.0
    decision = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": last_return}, {},
                            operator, config)
    assert decision.return_event is not None
    assert math.isfinite(decision.return_event.time_s) and math.isfinite(decision.meet_time_s)
    # with time to spare the same meeting needs no messenger
    calm = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now}, {}, operator, config)
    assert calm.return_event is None


def _frontier(goal, gain: float = 40.0) -> Frontier:
    return Frontier(id=0, cells=np.zeros((1, 2), dtype=np.int64), centroid=goal, goal=goal, size=10, gain=gain)


def test_the_return_deadline_counts_confirmed_returns_as_future_returns():
    """Eq. 6 with a messenger on its way: t + T^_h = max over the known and
    the confirmed return times, plus T_h."""
    assert return_deadline({"robot_1": 100.0}, {"robot_2": 150.0}, 60.0) == 210.0
    assert return_deadline({"robot_1": 100.0, "robot_2": 120.0}, {"robot_3": 90.0}, 60.0) == 180.0
    assert return_deadline({}, {"robot_2": 40.0}, 60.0) == 100.0


def test_a_pair_that_knows_a_messenger_is_on_its_way_sends_no_second_one():
    """Only 5 s of T^_h are left from the last return, but robot_3 has
    confirmed a return at t + 30 s: the deadline lies 90 s ahead and the
    planner stays an explorer; without that confirmed return it goes home."""
    nav, here, operator, frontier = corridor_pair(8.0)
    now, config = 100.0, Config()
    returns = {"robot_1": now - config.return_latency_s + 5.0}
    alone = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config)
    assert alone.return_event is not None
    known = next_meeting(nav, [frontier], here, now, [], [], returns, {"robot_3": now + 30.0}, operator, config)
    assert known.return_event is None


def test_with_under_half_of_t_h_left_the_planner_goes_home_although_a_meeting_would_fit():
    """With less than T_h / 2 of T^_h left the planner becomes the messenger
    now, even when the planned meeting still passes eq. 6's check (here: 28 s
    left, a meeting 1 m from the operator); with 31 s left it does not."""
    nav, _, _, _ = corridor_pair(8.0)
    here, operator, frontier = (2.0, 1.0), (1.0, 1.0), _frontier((3.0, 1.0))
    now, config = 100.0, Config()
    left = 28.0
    assert left < 0.5 * config.return_latency_s
    returns = {"robot_1": now - config.return_latency_s + left}
    plain = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config, allow_return=False)
    way_back = math.dist(plain.meet_point, operator) / config.robot_speed_mps * config.nav_slack
    assert plain.meet_time_s + EXCHANGE_S + way_back <= now + left        # the check alone would pass
    urgent = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config)
    assert urgent.return_event is not None
    assert urgent.return_event.time_s <= now + left
    calm = next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now - config.return_latency_s + 31.0}, {},
                        operator, config)
    assert calm.return_event is None


def test_a_planner_with_a_return_planned_never_becomes_a_second_messenger():
    """allow_return=False (the planner already has a return in its plan): no
    return event, even with T^_h nearly spent, where it would otherwise go."""
    nav, here, operator, frontier = corridor_pair(8.0)
    now, config = 100.0, Config()
    returns = {"robot_1": now - config.return_latency_s + 5.0}
    assert next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config).return_event is not None
    busy = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config, allow_return=False)
    assert busy.return_event is None
    assert len(busy.plans) == 1 and busy.meet_time_s > now


def test_the_plan_considers_the_frontiers_with_the_best_gain_per_metre():
    """_select_frontiers keeps the k best by (gain + 1) / (distance + 5 m),
    best first, and never one that cannot be reached."""
    frontiers = [_frontier((0.0, 0.0), 40.0), _frontier((0.0, 0.0), 40.0), _frontier((0.0, 0.0), 200.0),
                 _frontier((0.0, 0.0), 0.0), _frontier((0.0, 0.0), 1000.0)]
    dist = np.array([2.0, 30.0, 10.0, 0.0, math.inf])        # scores 5.9, 1.2, 13.4, 0.2, unreachable
    assert _select_frontiers(frontiers, dist, 2) == [2, 0]
    assert _select_frontiers(frontiers, dist, 10) == [2, 0, 1, 3]
    # through the planner: with one frontier allowed, the near rich one is the goal, not the far poor one
    nav, here, operator, _ = corridor_pair(8.0)
    near, far = _frontier((8.0, 1.0), 40.0), _frontier((25.0, 1.0), 5.0)
    decision = next_meeting(nav, [far, near], here, 100.0, [], [], {"robot_1": 100.0}, {}, operator,
                            Config().replace(max_plan_frontiers=1), allow_return=False)
    goals = decision.goals_i + decision.goals_j
    assert (8.0, 1.0) in goals and (25.0, 1.0) not in goals


def test_eq6_checks_the_way_home_from_the_planned_meeting_point():
    """The check is "can either robot reach the operator by t + T^_h after
    the planned meeting (p+, t+)?": the way is measured from p+, not from
    where the pair stands now.  Here p+ is the frontier 14 m from the
    operator: from p+ it does not fit 45 s, from here (4 m) it would."""
    nav, here, operator, frontier = corridor_pair(15.0)
    now, config = 100.0, Config()
    left = 45.0
    returns = {"robot_1": now - config.return_latency_s + left}

    def way(p) -> float:
        return math.dist(p, operator) / config.robot_speed_mps * config.nav_slack

    plain = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config, allow_return=False)
    assert plain.meet_point == (15.0, 1.0)
    assert plain.meet_time_s + EXCHANGE_S + way(plain.meet_point) > now + left
    assert plain.meet_time_s + EXCHANGE_S + way(here) <= now + left
    decision = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config)
    assert decision.return_event is not None
    # with T_h still whole the same meeting needs no messenger
    assert next_meeting(nav, [frontier], here, now, [], [], {"robot_1": now}, {}, operator,
                        config).return_event is None


def test_the_messengers_return_restarts_the_latency_bound_for_the_next_meeting():
    """Once the messenger has reached the operator, T^_h counts from that
    arrival: the pair's next meeting may lie up to arrival + T_h, past the
    old deadline, so a frontier 11 m on is reached before the meeting
    (without the deadline stretch for far frontiers)."""
    nav, here, operator, frontier = corridor_pair(16.0)
    now = 100.0
    config = Config().replace(relax_for_far_frontiers=False)
    returns = {"robot_1": now - 50.0}
    old_deadline = return_deadline(returns, {}, config.return_latency_s)
    decision = next_meeting(nav, [frontier], here, now, [], [], returns, {}, operator, config)
    assert decision.return_event is not None
    arrival = now + math.dist(here, operator) / config.robot_speed_mps * config.nav_slack
    assert old_deadline + config.min_meeting_gap_s / 2 < decision.meet_time_s <= arrival + config.return_latency_s
    assert decision.plans[-1].reward_before > 0
    assert decision.meet_point == (16.0, 1.0)

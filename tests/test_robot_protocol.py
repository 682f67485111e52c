"""Robot protocol corner cases: who plans a meeting when two ring views disagree,
and where a robot looks for an operator that is not where it last heard it is."""

import dataclasses
import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from flykites.agents.interface import MissionSetup, NavStatus
from flykites.agents.packets import RobotState, TaskNews
from flykites.agents.robot import FlyKitesRobot
from flykites.config import Config

ROBOTS = tuple(f"robot_{i}" for i in range(1, 9))


def robot(name: str, pred: str, succ: str, cells: int = 20, config: Config = Config()) -> FlyKitesRobot:
    """A robot on a ``cells`` x ``cells`` grid of 0.1 m cells (default 2 x 2 m)."""
    setup = MissionSetup(grid_shape=(cells, cells), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS,
                         start=(1.0, 1.0))
    r = FlyKitesRobot(name, setup, config)
    r.pred, r.succ = pred, succ
    return r


def settled(a: FlyKitesRobot, b: FlyKitesRobot) -> "tuple[bool, bool]":
    """Both sides' planner role once each holds the other's state (as after the data exchange)."""
    a.states[b.name] = RobotState(b.name, (1.0, 1.0), 0.0, "spread", (), b.pred, b.succ)
    b.states[a.name] = RobotState(a.name, (1.0, 1.0), 0.0, "spread", (), a.pred, a.succ)
    return (a._settle_planner(b.name, a._is_planner(b.name)),
            b._settle_planner(a.name, b._is_planner(a.name)))


def test_consistent_ring_views_keep_the_predecessor_as_planner():
    a, b = robot("robot_6", "robot_5", "robot_1"), robot("robot_1", "robot_6", "robot_2")
    assert settled(a, b) == (True, False)


def test_both_waiting_for_the_other_settles_on_one_planner():
    """The soak's deadlock: robot_1 thinks robot_6 is its predecessor (so
    robot_6 plans), robot_6 thinks the ring is just the two of them (so the
    smaller name, robot_1, plans).  Neither planned; every handshake timed out."""
    a, b = robot("robot_1", "robot_6", "robot_7"), robot("robot_6", "robot_1", "robot_1")
    assert not a._is_planner("robot_6") and not b._is_planner("robot_1")
    assert settled(a, b) == (True, False)


def test_every_pair_of_views_gives_exactly_one_planner():
    names = ("robot_2", "robot_5")
    others = ("robot_3", "robot_8", "")
    for (pa, sa), (pb, sb) in itertools.product(itertools.product(others + ("robot_5",), repeat=2),
                                                itertools.product(others + ("robot_2",), repeat=2)):
        a, b = robot(names[0], pa, sa), robot(names[1], pb, sb)
        roles = settled(a, b)
        assert roles[0] != roles[1], (pa, sa, pb, sb, roles)


def test_a_robot_that_misses_the_operator_twice_at_a_place_looks_for_it_elsewhere():
    """(Not the paper's: the operator walked while its news did not reach us.)"""
    from flykites.agents.packets import OperatorState, RelayAssignment
    r = robot("robot_3", "robot_2", "robot_4")
    r.operator = r.operator_heard = OperatorState((1.0, 1.0), (1.0, 1.0), 100.0)
    r.here = (1.0, 1.0)
    r.states["robot_5"] = RobotState("robot_5", (15.0, 2.0), 300.0, "spread")      # newer than the operator's news
    r.relays[(4, "robot_6")] = RelayAssignment(4, "robot_6", (9.0, 9.0), 1, ("robot_7", "robot_6"), 250.0)
    r._search_operator()
    assert r.operator.target == (1.0, 1.0)             # the first miss: wait, it may come back
    r._search_operator()
    assert r.operator.target == (9.0, 9.0)             # the end of a chain decided after that news
    assert r.operator.stamp_s == 100.0                 # a guess: any real news replaces it
    r.here = (9.0, 9.0)
    r._search_operator()
    r._search_operator()
    assert r.operator.target == (15.0, 2.0)            # then the newest robot position


def test_the_operators_own_word_ends_a_search_even_when_it_is_no_newer():
    """A robot that found the operator while searching kept its guess (the
    operator's news had the stamp the guess kept) and drove off to the
    guessed place (soak, cave 40).  The operator's own data ends the guess; a
    robot's copy of the same old news does not (it may send us back to a place
    already searched)."""
    from flykites.agents.packets import DataExchange, OperatorState
    stale = OperatorState((1.0, 1.0), (6.0, 6.0), 100.0)
    for sender in ("operator", "robot_5"):
        r = robot("robot_3", "robot_2", "robot_4")
        r.operator = r.operator_heard = stale
        r.here = (6.0, 6.0)
        r.states["robot_5"] = RobotState("robot_5", (15.0, 2.0), 300.0, "spread")
        r._search_operator()
        r._search_operator()
        guess = r.operator
        assert guess.target != stale.target and guess.stamp_s == 100.0
        r._absorb(DataExchange(sender, 400.0, operator=stale))
        assert (r.operator == stale) == (sender == "operator")
        assert r.operator_heard == stale
        if sender == "robot_5":
            assert r.operator is guess


def test_a_robot_that_searched_every_place_of_its_news_tries_one_new_place_per_round():
    """(Not the paper's.)  An orphan robot that only cycled through its stale
    news never found an operator that had walked after the fleet (cave,
    seed 3, max_plan_frontiers 5: 4400 s).  Once every place of its news is
    searched it tries the reachable place farthest from every place
    searched, then its news again: rounds of news and new places in turn."""
    from flykites.agents.packets import OperatorState
    r = robot("robot_3", "robot_2", "robot_4", cells=300)
    m = r.knowledge.data
    m[:, :] = 100
    m[10:40, 10:290] = 0                               # a corridor, x 1-29 m, y 1-4 m
    r.knowledge.version += 1
    r.operator = r.operator_heard = OperatorState((2.0, 2.5), (2.0, 2.5), 100.0)
    r.states["robot_5"] = RobotState("robot_5", (10.0, 2.5), 300.0, "spread")
    r.here = (2.0, 2.5)
    targets = []
    for _ in range(9):
        r._search_operator()
        if r.operator.target != r.here:
            assert r.operator.stamp_s == 100.0         # a guess: any real news replaces it
            targets.append(r.operator.target)
            r.here = r.operator.target
    news = [(10.0, 2.5), (2.0, 2.5)]
    assert targets[0] == news[0]
    assert targets[1][0] > 25.0                        # new: the far end of the corridor
    assert targets[2] == news[1]                       # the news again
    assert 14.0 < targets[3][0] < 24.0                 # new: between the far end and the news
    assert targets[4] == news[0]
    new_places = [targets[1], targets[3]]
    assert math.dist(*new_places) > r.config.link_range_m


@pytest.mark.parametrize("robot_news_s", [50.0, 300.0])
def test_a_robot_looks_for_the_operator_where_it_stood_when_it_announced_its_walk(robot_news_s):
    """The operator may never have left (or walked back for a chain that
    never came up): the place it stood comes before robot positions, older
    (50 s) or newer (300 s) than the operator's news.  Cave soak run 41: the
    echo of a walk was lost, so the operator never left; the robots searched
    one newer robot position after another for 2600 s."""
    from flykites.agents.packets import OperatorState
    r = robot("robot_3", "robot_2", "robot_4")
    r.operator = r.operator_heard = OperatorState((4.0, 14.0), (14.0, 14.0), 100.0)   # stood, target
    r.here = (14.0, 14.0)
    r.states["robot_5"] = RobotState("robot_5", (15.0, 2.0), robot_news_s, "spread")
    r._search_operator()
    assert r.operator.target == (4.0, 14.0)         # missed at the told target: where it told it, at once
    assert r.operator_heard.target == (14.0, 14.0)   # a guess, the news stays
    r.here = (4.0, 14.0)
    r._search_operator()
    r._search_operator()
    assert r.operator.target == (15.0, 2.0)


def test_a_robot_looks_for_a_walking_operator_toward_the_task_it_walks_for():
    from flykites.agents.packets import OperatorState, TaskNews
    r = robot("robot_3", "robot_2", "robot_4")
    r.operator = r.operator_heard = OperatorState((1.0, 1.0), (1.0, 1.0), 100.0)
    r.here = (1.0, 1.0)
    r.states["robot_5"] = RobotState("robot_5", (15.0, 2.0), 300.0, "spread")
    r.tasks[2] = TaskNews(2, (12.0, 12.0), "robot_7", 1.0, "confirmed", stamp_s=200.0)
    r.tasks[3] = TaskNews(3, (5.0, 15.0), "robot_8", 1.0, "done", stamp_s=250.0)
    r._search_operator()
    r._search_operator()
    assert r.operator.target == (12.0, 12.0)           # the operator may walk toward p_2, not p_3 (done)
    r.here = (12.0, 12.0)
    r._search_operator()
    r._search_operator()
    assert r.operator.target == (15.0, 2.0)


def search_rounds(r: FlyKitesRobot, rounds: int) -> list:
    """The places ``r`` searches for the operator, missing it twice at each
    (the first miss waits there), over ``rounds`` rounds."""
    targets = []
    for _ in range(rounds):
        r._search_operator()
        r._search_operator()
        targets.append(r.operator.target)
        r.here = r.operator.target
    return targets


def test_a_robot_looks_for_the_operator_at_a_confirmed_task_before_one_just_discovered():
    """willow_full seed 4: the operator walked to the chain of a confirmed
    task; the robots searched first at a task found later, which the
    operator had not heard of, and reached it 370 s later than at the
    confirmed task's place.  A confirmed task comes before a received one,
    and a received one before one only discovered, whatever their ages."""
    from flykites.agents.packets import OperatorState
    r = robot("robot_3", "robot_2", "robot_4")
    r.operator = r.operator_heard = OperatorState((1.0, 1.0), (1.0, 1.0), 100.0)
    r.here = (1.0, 1.0)
    r.tasks[2] = TaskNews(2, (12.0, 12.0), "robot_8", 1.0, "confirmed", stamp_s=150.0)
    r.tasks[3] = TaskNews(3, (15.0, 2.0), "robot_7", 1.0, "discovered", stamp_s=300.0)
    r.tasks[4] = TaskNews(4, (2.0, 15.0), "robot_6", 1.0, "received", stamp_s=250.0)
    assert search_rounds(r, 3) == [(12.0, 12.0), (2.0, 15.0), (15.0, 2.0)]


def test_a_robot_looks_for_the_operator_at_an_open_task_heard_of_before_its_news():
    """Cave soak run 12: the operator left on a direct transition to a task
    queued before the messenger's news of it; the messenger searched where
    the operator had stood and then robot positions only, and its data never
    came home.  An open task known before that news comes after the place the
    operator stood and before robot positions; a finished one never."""
    from flykites.agents.packets import OperatorState
    r = robot("robot_3", "robot_2", "robot_4")
    r.operator = r.operator_heard = OperatorState((4.0, 14.0), (14.0, 14.0), 100.0)   # stood, target
    r.here = (14.0, 14.0)
    r.states["robot_5"] = RobotState("robot_5", (2.0, 2.0), 300.0, "spread")
    r.tasks[2] = TaskNews(2, (12.0, 4.0), "robot_7", 1.0, "received", stamp_s=60.0)
    r.tasks[3] = TaskNews(3, (5.0, 5.0), "robot_8", 1.0, "done", stamp_s=70.0)
    targets = search_rounds(r, 4)
    assert targets[:3] == [(4.0, 14.0), (12.0, 4.0), (2.0, 2.0)]
    assert (5.0, 5.0) not in targets


def test_a_relay_whose_anchor_it_cannot_reach_holds_the_nearest_place_it_can():
    """An anchor planned on the operator's map may lie beyond a wall on the relay's own map."""
    from flykites.agents.interface import NavigateTo, Pose
    from flykites.agents.packets import RelayAssignment
    r = robot("robot_3", "robot_2", "robot_4")
    grid = np.zeros((20, 20), dtype=np.int8)
    grid[:, 12:] = 100                                  # the relay's map: a wall from x = 1.2 m on
    r.knowledge.data[:] = grid                          # (nothing planned on it yet)
    r.role = RelayAssignment(4, "robot_3", (1.5, 1.0), 1, ("robot_7", "robot_3"), 10.0)
    r.mode = "transition"
    r.here, r.now = (0.4, 1.0), 20.0
    r.role_taken_s = 15.0
    actions = []
    r._relay_move(SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(0.4, 1.0, 0.0)), actions)
    held = r.role.anchor
    assert held != (1.5, 1.0) and held[0] < 1.2 and math.dist(held, (1.5, 1.0)) <= 2.0
    assert any(isinstance(a, NavigateTo) and a.goal == held for a in actions)
    assert any(e.kind == "anchor_moved" for e in r.log.drain())


def test_a_relay_whose_anchor_it_cannot_reach_holds_a_place_that_keeps_both_links():
    """The nearest reachable place to an anchor off the graph may lie behind
    a corner from a chain neighbour (as the operator's did in a soak run);
    the relay then holds the nearest place that sees the members below and
    above it, as the roles it holds place them, by links no longer than the
    planned ones (a re-planned chain keeps them short where links flicker)."""
    from flykites.agents.base import LINK_SLACK_M, keeps_links
    from flykites.agents.interface import NavigateTo, Pose
    from flykites.agents.packets import RelayAssignment
    r = robot("robot_3", "robot_2", "robot_4", cells=100)
    r.knowledge.data[:] = 0
    r.knowledge.data[0, :] = 100                        # the south wall
    r.knowledge.data[1:17, 60] = 100                    # a stub wall 1.6 m high at x = 6 m
    r.knowledge.version += 1
    anchor, below, above = (5.0, 0.05), (2.0, 2.5), (7.0, 2.5)
    chain = ("robot_7", "robot_3", "robot_5")
    r.relays[(4, "robot_7")] = RelayAssignment(4, "robot_7", below, 0, chain, 10.0)
    r.relays[(4, "robot_5")] = RelayAssignment(4, "robot_5", above, 2, chain, 10.0)
    r.role = r.relays[(4, "robot_3")] = RelayAssignment(4, "robot_3", anchor, 1, chain, 10.0)
    r.mode = "transition"
    r.here, r.now = (4.0, 3.0), 20.0
    r.role_taken_s = 15.0
    linked = r.knowledge.link_test()
    nearest = r._nearest_reachable(anchor)
    assert nearest is not None and not linked(nearest, above)    # the old choice: no line of sight up
    actions = []
    r._relay_move(SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(4.0, 3.0, 0.0)), actions)
    held = r.role.anchor
    assert held != nearest and linked(held, above) and linked(held, below) and math.dist(held, anchor) <= 2.0
    for q in (below, above):
        assert math.dist(held, q) <= math.dist(anchor, q) + LINK_SLACK_M
    assert any(isinstance(a, NavigateTo) and a.goal == held for a in actions)
    # A place that sees a neighbour but lengthens the link does not keep it.
    assert linked((4.0, 1.0), (2.0, 4.0)) and not keeps_links((4.0, 1.0), (3.0, 1.5), [(2.0, 4.0)], linked)
    assert keeps_links((3.0, 1.5), (4.0, 1.0), [(2.0, 4.0)], linked)
    del r.relays[(4, "robot_5")]                        # a neighbour's role we do not hold is left out
    r.role = r.relays[(4, "robot_3")]
    assert r._nearest_linked_place(r.role, anchor)[0] == r.driver.nearest_reachable(
        r.here, anchor, r.now, prefer=lambda p: keeps_links(p, anchor, [below], linked))


@pytest.mark.parametrize("neighbours_known", [False, True])
def test_a_relay_that_held_a_place_short_of_its_anchor_takes_the_anchor_back_once_it_can(neighbours_known):
    """The role came while the relay was far away and its map had no way to
    the anchor, so it held the nearest place it could reach.  Unless that
    place was known to keep both chain links, it takes the planned anchor
    back once its map shows a way there: held for good, such a place kept a
    chain from standing for 480 s (soak, cave seed 36 with a speed spread)."""
    from flykites.agents.interface import NavigateTo, Pose
    from flykites.agents.packets import RelayAssignment
    r = robot("robot_3", "robot_2", "robot_4")
    r.knowledge.data[:] = 0
    r.knowledge.data[:, 12:] = 100                      # a wall from x = 1.2 m on, on the relay's map
    r.knowledge.version += 1
    anchor, chain = (1.5, 1.0), ("robot_7", "robot_3", "robot_5")
    if neighbours_known:                                # both neighbours stand beside the held place
        r.relays[(4, "robot_7")] = RelayAssignment(4, "robot_7", (1.0, 0.5), 0, chain, 10.0)
        r.relays[(4, "robot_5")] = RelayAssignment(4, "robot_5", (1.0, 1.5), 2, chain, 10.0)
    r.role = RelayAssignment(4, "robot_3", anchor, 1, chain, 10.0)
    r.mode = "transition"
    r.here, r.now = (0.4, 1.0), 20.0
    r.role_taken_s = 15.0
    r._relay_move(SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(0.4, 1.0, 0.0)), [])
    held = r.role.anchor
    assert held != anchor and held[0] < 1.2
    r.knowledge.data[:, 12:] = 0                        # the way is mapped now
    r.knowledge.version += 1
    for t in (20.5, 23.0):
        r.now = t
        actions = []
        r._relay_move(SimpleNamespace(nav=NavStatus.ACTIVE, pose=Pose(0.4, 1.0, 0.0)), actions)
    restored = [e for e in r.log.drain() if e.kind == "anchor_restored"]
    if neighbours_known:
        assert r.role.anchor == held and not restored   # a place that keeps the links is kept
    else:
        assert r.role.anchor == anchor and len(restored) == 1
        assert any(isinstance(a, NavigateTo) and a.goal == anchor for a in actions)


def test_a_relay_whose_anchor_lies_off_its_map_drives_to_the_known_place_nearest_to_it():
    """A relay that held its last task's place has not mapped where the
    next chain goes: it drives to the reachable place nearest to the anchor
    (that maps the way on) and keeps the planned anchor; it stood still
    930 s in a cave_fingers soak run and the chain was given up."""
    from flykites.agents.interface import NavigateTo, Pose
    from flykites.agents.packets import RelayAssignment
    r = robot("robot_3", "robot_2", "robot_4", cells=100)
    r.knowledge.data[:] = -1
    r.knowledge.data[:, :50] = 0                        # known free for x < 5 m, unknown beyond
    anchor = (8.0, 5.0)
    r.role = RelayAssignment(4, "robot_3", anchor, 1, ("robot_7", "robot_3"), 10.0)
    r.mode = "transition"
    r.here, r.now = (1.0, 1.0), 20.0
    r.role_taken_s = 15.0
    actions = []
    r._relay_move(SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0)), actions)
    goals = [a.goal for a in actions if isinstance(a, NavigateTo)]
    assert goals and 4.0 < goals[-1][0] < 5.0 and abs(goals[-1][1] - 5.0) < 0.5
    assert r.role.anchor == anchor                       # the chain's place is kept
    assert not any(e.kind == "anchor_moved" for e in r.log.drain())


def test_a_robot_whose_way_home_lies_off_its_map_drives_to_the_known_place_nearest_to_it():
    """The operator's point, planned on the operator's map, may lie where
    the robot's own map has a gap: the robot heads for the reachable place
    nearest to it, and waiting there counts as waiting at the operator's
    point (a robot that retried the point every step stood still for the
    rest of a willow mission)."""
    from flykites.agents.interface import NavigateTo
    from flykites.agents.packets import OperatorState, PlanEvent
    from flykites.agents.robot import OPERATOR
    r = robot("robot_3", "", "", cells=100)
    r.knowledge.data[:] = -1
    r.knowledge.data[:, :50] = 0                        # known free for x < 5 m, unknown beyond
    home = (8.0, 5.0)
    r.operator = r.operator_heard = OperatorState(home, home, 10.0)
    r.here, r.now = (1.0, 1.0), 20.0
    r.plan = [PlanEvent("return", OPERATOR, home, 20.0)]
    obs = SimpleNamespace(nav=NavStatus.IDLE, neighbours={})
    actions = []
    r._move(obs, actions)
    goals = [a.goal for a in actions if isinstance(a, NavigateTo)]
    assert goals and 4.0 < goals[-1][0] < 5.0 and abs(goals[-1][1] - 5.0) < 0.5
    assert [e.kind for e in r.log.drain() if e.kind == "return_detour"] == ["return_detour"]
    r.here = goals[-1]
    r.now = 20.0 + r.config.meeting_wait_s + 1.0
    r._events(obs, [])
    assert r.plan == [] and "return_missed" in [e.kind for e in r.log.drain()]


def test_a_robot_does_not_go_back_to_a_frontier_goal_it_reached_and_scanned_from():
    """A frontier left after the scan on arrival hides from its goal (behind
    a pillar, as seen from there): the robot takes another frontier instead
    of standing there again (willow: full-comm robots stood at such goals
    for the whole mission)."""
    from flykites.agents.interface import NavigateTo, Observation, Pose
    r = robot("robot_3", "", "", cells=100)
    r.knowledge.data[:] = -1
    r.knowledge.data[:, :50] = 0                        # known free for x < 5 m, unknown beyond
    r.here, r.now = (1.0, 5.0), 10.0
    frontiers = r.knowledge.frontiers(10.0)
    nav = r.knowledge.nav(10.0)
    nearest = min(frontiers, key=lambda f: math.dist(f.goal, r.here))
    r.driver.goal = nearest.goal
    r.step(Observation(time_s=20.0, pose=Pose(nearest.goal[0], nearest.goal[1], 0.0), nav=NavStatus.SUCCEEDED))
    left = r._reachable(r.knowledge.frontiers(20.0), nav)
    assert nearest.goal not in [f.goal for f in left] and len(left) == len(frontiers) - 1
    goals = []
    r._explore(None, goals)
    goals = [a.goal for a in goals if isinstance(a, NavigateTo)]
    assert goals and goals[0] != nearest.goal and goals[0] in [f.goal for f in left]


def test_a_chain_member_that_never_gets_to_its_place_goes_home():
    from flykites.agents.packets import RelayAssignment
    from flykites.agents.relay_role import RELAY_GIVE_UP_T_H
    r = robot("robot_3", "robot_2", "robot_4")
    r.here, r.now = (0.4, 1.0), 10.0
    r._take_role(RelayAssignment(4, "robot_3", (1.5, 1.0), 1, ("robot_7", "robot_3"), 9.0))
    assert r.mode == "transition" and r.role is not None
    r.now = 10.0 + RELAY_GIVE_UP_T_H * r.config.return_latency_s + 1.0
    r._relay_move(SimpleNamespace(nav=NavStatus.FAILED), [])
    assert r.role is None and r.mode == "spread"
    assert [e.kind for e in r.plan] == ["return"]               # home with its data
    r._take_role(RelayAssignment(4, "robot_3", (1.5, 1.0), 1, ("robot_7", "robot_3"), 9.0))
    assert r.role is None                                      # not the role it gave up ...
    r._take_role(RelayAssignment(4, "robot_3", (1.5, 1.0), 1, ("robot_7", "robot_3"), 900.0))
    assert r.role is not None                                  # ... but a new one for the same task


def test_a_task_robot_nobody_comes_to_link_goes_home_and_one_linked_stays():
    """i_k waits TASK_ROBOT_GIVE_UP_T_H from its first role's stamp (the
    desk's clock, not its arrival), so it is heard of again before the desk
    presumes it lost at RELAY_GIVE_UP_T_H; a re-plan keeps the start."""
    from flykites.agents.interface import Pose
    from flykites.agents.packets import ChainPing, RelayAssignment
    from flykites.agents.relay_role import RELAY_GIVE_UP_T_H, TASK_ROBOT_GIVE_UP_T_H
    t_h = Config().return_latency_s
    assert TASK_ROBOT_GIVE_UP_T_H + 4.0 <= RELAY_GIVE_UP_T_H     # time to come home and be heard
    for linked in (False, True):
        r = robot("robot_7", "robot_2", "robot_4")
        r.here, r.now = (1.5, 1.0), 100.0                       # the role took 91 s to reach it
        r._take_role(RelayAssignment(4, "robot_7", (1.5, 1.0), 0, ("robot_7", "robot_3"), 9.0))
        obs = SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.5, 1.0, 0.0),
                              neighbours=frozenset({"robot_3"} if linked else ()))
        actions = []
        r._relay_move(obs, actions)
        assert r.mode == "task"                                 # at p_k, pinging up the chain
        assert any(isinstance(a.packet.body, ChainPing) for a in actions)
        r.now = 9.0 + TASK_ROBOT_GIVE_UP_T_H * t_h / 2
        r._take_role(RelayAssignment(4, "robot_7", (1.5, 1.0), 0, ("robot_7", "robot_3"), r.now - 1.0))
        r._relay_move(obs, [])                                  # re-planned chain: still at p_k
        r.now = 9.0 + TASK_ROBOT_GIVE_UP_T_H * t_h - 1.0
        r._relay_move(obs, [])
        assert r.role is not None                               # not yet
        r.now = 9.0 + TASK_ROBOT_GIVE_UP_T_H * t_h + 1.0
        r._relay_move(obs, [])
        assert (r.role is not None) == linked
        if not linked:
            assert r.mode == "spread" and [e.kind for e in r.plan] == ["return"]


def test_a_chain_member_whose_standing_chain_goes_silent_above_it_goes_home():
    """The notice down the chain missed us (lost packets) and the robots above
    left: after CHAIN_SILENT_T_H without our up-neighbour we go home.  A member
    whose up-neighbour has not arrived yet (the chain never stood) waits on."""
    from flykites.agents.interface import Pose
    from flykites.agents.packets import ChainPing, RelayAssignment
    from flykites.agents.relay_role import CHAIN_SILENT_T_H, CHAIN_STOOD_S, RELAY_GIVE_UP_T_H
    t_h = Config().return_latency_s
    assert CHAIN_SILENT_T_H < RELAY_GIVE_UP_T_H
    chain = ("robot_7", "robot_3", "robot_5")
    for case in ("stood", "never", "passing"):
        stood = case == "stood"
        r = robot("robot_3", "robot_2", "robot_4")
        r.here, r.now = (1.0, 1.0), 50.0
        r._take_role(RelayAssignment(4, "robot_3", (1.0, 1.0), 1, chain, 40.0))
        up = frozenset({"robot_7"} if case == "never" else {"robot_7", "robot_5"})
        obs = SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0), neighbours=up)
        r._relay_move(obs, [])
        assert r.mode == "relay"
        linked_s = CHAIN_STOOD_S + 2 if case != "passing" else CHAIN_STOOD_S / 2
        for k in range(int(linked_s)):                           # the heartbeat from below, every second
            r.now = 50.0 + k
            if k % 4 == 3:
                r._relay_move(SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0),
                                              neighbours=frozenset({"robot_7"})), [])   # flicker holes
                continue
            r._forward_ping("robot_7", ChainPing(4, r.now), [])
            r._relay_move(obs, [])
        left = r.now
        alone = SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0), neighbours=frozenset({"robot_7"}))
        r.now = left + CHAIN_SILENT_T_H * t_h - 1.0
        r._relay_move(alone, [])
        assert r.role is not None                                # a hole, not yet silence
        r.now = left + CHAIN_SILENT_T_H * t_h + 1.0
        r._relay_move(alone, [])
        assert (r.role is None) == stood
        if stood:
            assert r.mode == "spread" and [e.kind for e in r.plan] == ["return"]
            assert any(e.kind == "chain_silent" for e in r.drain_events())


def test_a_relay_whose_up_side_never_comes_goes_home_despite_the_heartbeat_from_below():
    """The task robot below pings every step, but the robot above never came
    (the decision did not reach it): the heartbeat from below alone does not
    keep the relay at its anchor past RELAY_GIVE_UP_T_H (it used to hold it,
    and the task robot beside it, for good)."""
    from flykites.agents.interface import Pose
    from flykites.agents.packets import ChainPing, RelayAssignment
    from flykites.agents.relay_role import RELAY_GIVE_UP_T_H
    t_h = Config().return_latency_s
    r = robot("robot_5", "robot_4", "robot_6")
    r.here, r.now = (1.0, 1.0), 100.0
    r._take_role(RelayAssignment(1, "robot_5", (1.0, 1.0), 1, ("robot_1", "robot_5", "robot_3"), 90.0))
    below = SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0), neighbours=frozenset({"robot_1"}))
    r._relay_move(below, [])
    assert r.mode == "relay"
    t = 100.0
    while t < 100.0 + RELAY_GIVE_UP_T_H * t_h + 5.0 and r.role is not None:
        t += 1.0
        r.now = t
        r._forward_ping("robot_1", ChainPing(1, t), [])
        r._relay_move(below, [])
    assert r.role is None and r.mode == "spread"
    assert t > 100.0 + RELAY_GIVE_UP_T_H * t_h - 2.0             # not before its time


def test_a_relay_that_learns_the_end_of_its_task_from_data_passes_it_down_the_chain():
    """The end-of-task notice was lost; the operator's data says "done".
    The relay rebuilds the notice (with the new roles) for the robot below it,
    whether it rejoins the ring or takes its next role straight away."""
    from flykites.agents.packets import DataExchange, RelayAssignment, TaskNews
    chain = ("robot_7", "robot_3")
    for next_role in (False, True):
        r = robot("robot_3", "robot_2", "robot_4")
        r.here, r.now = (1.0, 1.0), 50.0
        r._take_role(RelayAssignment(4, "robot_3", (1.0, 1.0), 1, chain, 10.0))
        done = TaskNews(4, (2.0, 1.0), "robot_7", 1.0, "done", stamp_s=49.0)
        roles = (RelayAssignment(5, "robot_7", (3.0, 3.0), 0, chain, 49.0),
                 RelayAssignment(5, "robot_3", (2.0, 3.0), 1, chain, 49.0)) if next_role else ()
        r._absorb(DataExchange("operator", 49.5, tasks=(done,), relays=roles))
        assert (r.role is not None and r.role.task_id == 5) == next_role
        notice = r.forward_notice
        assert r.forward_to == "robot_7" and notice is not None and notice.task_id == 4
        assert notice.status == "done" and {ra.robot for ra in notice.relays} == ({"robot_7", "robot_3"} if next_role else set())


def test_a_task_robot_whose_task_is_confirmed_waits_for_its_role_at_the_task():
    """Its ring partner left (for the chain, maybe): at the first missed
    meeting it stops retrying, drives to p_k and holds there for its role;
    after TASK_ROBOT_GIVE_UP_T_H at p_k it goes home."""
    from flykites.agents.interface import NavigateTo, Pose
    from flykites.agents.packets import PlanEvent
    from flykites.agents.robot import GIVE_UP_MISSES
    from flykites.agents.relay_role import TASK_ROBOT_GIVE_UP_T_H
    r = robot("robot_4", "robot_3", "robot_5")
    r.knowledge.data[:] = 0                                    # a free 2 x 2 m room
    r.here, r.now = (1.0, 1.0), 100.0
    r.operator = dataclasses.replace(r.operator, point=(-9.0, 1.0), target=(-9.0, 1.0))   # far away
    r.tasks[2] = TaskNews(2, (1.7, 1.7), "robot_4", 1.0, "confirmed", 50.0, stamp_s=90.0)
    ev = PlanEvent("meet", "robot_3", (1.0, 1.0), 50.0)
    r.plan = [ev]
    r._missed(ev)
    assert r.misses["robot_3"] >= GIVE_UP_MISSES and r.pred == "" and r.plan == []   # no retry
    obs = SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0), neighbours=frozenset())
    actions = []
    r._move(obs, actions)
    goals = [a.goal for a in actions if isinstance(a, NavigateTo)]
    assert goals and math.dist(goals[-1], (1.7, 1.7)) < 1e-6           # to p_k, not home
    assert not any(e.kind == "return" for e in r.plan)
    r.here = (1.7, 1.7)
    held = []
    r._move(SimpleNamespace(nav=NavStatus.SUCCEEDED, pose=Pose(1.7, 1.7, 0.0), neighbours=frozenset()), held)
    assert not any(isinstance(a, NavigateTo) for a in held) and r.awaiting == (2, 100.0)
    r.now = 100.0 + TASK_ROBOT_GIVE_UP_T_H * r.config.return_latency_s + 1.0
    r._move(SimpleNamespace(nav=NavStatus.SUCCEEDED, pose=Pose(1.7, 1.7, 0.0), neighbours=frozenset()), [])
    assert [e.kind for e in r.plan] == ["return"] and 2 in r.await_done and r._own_confirmed_task() is None
    from flykites.agents.packets import RelayAssignment
    r._take_role(RelayAssignment(2, "robot_4", (1.7, 1.7), 0, ("robot_4", "robot_3"), 150.0))
    assert r.role is not None and r.role.task_id == 2      # a role decided while it waited is still taken
    kinds = [e.kind for e in r.log.drain()]
    assert "await_role" in kinds and "await_gave_up" in kinds


def test_a_task_robot_that_left_its_task_for_a_meeting_drives_back_to_wait_there():
    """Cave seed 2, task 4: waiting at p_k, the task robot was given a meeting
    by a ring change, went there, lost it, and then waited where it stood;
    the chain formed at p_k without it and took it for lost."""
    from flykites.agents.interface import NavigateTo, Pose
    r = robot("robot_4", "", "")
    r.knowledge.data[:] = 0
    r.operator = dataclasses.replace(r.operator, point=(-9.0, 1.0), target=(-9.0, 1.0))
    r.tasks[2] = TaskNews(2, (1.7, 1.7), "robot_4", 1.0, "confirmed", 50.0, stamp_s=90.0)
    r.awaiting = (2, 100.0)                          # it waited at p_k from t = 100 s
    r.here, r.now = (0.3, 0.3), 160.0                # and stands elsewhere now, with no event left
    r.plan = []
    actions = []
    r._move(SimpleNamespace(nav=NavStatus.SUCCEEDED, pose=Pose(0.3, 0.3, 0.0), neighbours=frozenset()), actions)
    goals = [a.goal for a in actions if isinstance(a, NavigateTo)]
    assert goals and math.dist(goals[-1], (1.7, 1.7)) < 1e-6
    assert r.awaiting == (2, 100.0)                  # the wait's clock keeps its start


def test_a_robot_without_a_confirmed_task_of_its_own_retries_a_missed_meeting():
    from flykites.agents.packets import PlanEvent
    r = robot("robot_4", "robot_3", "robot_5")
    r.now = 100.0
    r.tasks[2] = TaskNews(2, (1.7, 1.7), "robot_4", 1.0, "discovered", stamp_s=90.0)   # not yet at the operator
    r.tasks[3] = TaskNews(3, (1.5, 1.5), "robot_6", 1.0, "confirmed", 50.0, stamp_s=90.0)  # another robot's
    ev = PlanEvent("meet", "robot_3", (1.0, 1.0), 50.0)
    r.plan = [ev]
    r._missed(ev)
    assert r.misses["robot_3"] == 1 and r.pred == "robot_3"
    assert [(e.kind, e.partner) for e in r.plan] == [("meet", "robot_3")]            # retried later


def test_a_task_robot_with_two_tasks_waits_at_the_one_the_operator_serves_first():
    r = robot("robot_4", "robot_3", "robot_5")
    r.tasks[2] = TaskNews(2, (1.7, 1.7), "robot_4", 1.0, "confirmed", 50.0, received_s=40.0, stamp_s=90.0)
    r.tasks[3] = TaskNews(3, (0.3, 1.7), "robot_4", 1.0, "confirmed", 30.0, received_s=20.0, stamp_s=90.0)
    assert r._own_confirmed_task().task_id == 3                 # received first, same priority
    r.tasks[2] = dataclasses.replace(r.tasks[2], priority=2.0)
    assert r._own_confirmed_task().task_id == 2                 # more urgent
    r.tasks[3] = dataclasses.replace(r.tasks[3], status="assigned")
    assert r._own_confirmed_task().task_id == 3                 # its chain is decided: it waits there


def test_a_robot_asked_for_a_meeting_it_does_not_have_answers_with_its_data():
    """Ring views that differ: robot_3 asks robot_2 for a meeting robot_2 has
    no event for.  robot_3's packets keep robot_2's spontaneous cooldown from
    running out, so robot_2 answers once per cooldown; with robot_2's state
    robot_3 sees there is no such meeting and counts the miss."""
    from flykites.agents.interface import Send
    from flykites.agents.packets import DataExchange, PlanEvent
    asker, other = robot("robot_3", "robot_2", "robot_2"), robot("robot_2", "robot_4", "robot_4")
    asker.plan = [PlanEvent("meet", "robot_2", (1.0, 1.0), 20.0)]
    other.plan = []                                   # its view: no meeting with robot_3
    obs = SimpleNamespace(nav=NavStatus.IDLE, neighbours=frozenset({"robot_3"}))
    answers = []
    for t in (10.0, 11.0, 12.0):
        asker.now = other.now = t
        request = []
        asker._send_data("robot_2", request, meeting_with="robot_2")
        for action in request:
            other._on_packet(action.packet, obs, answers)
    replies = [a for a in answers if isinstance(a, Send) and isinstance(a.packet.body, DataExchange)]
    assert len(replies) == 1 and replies[0].packet.dst == "robot_3"     # once per cooldown
    assert other.handshake is None                                      # it plans nothing with robot_3
    asker._on_packet(replies[0].packet, obs, [])
    assert asker.states["robot_2"].pred == "robot_4"                    # its view reached the asker


def test_a_robot_whose_neighbour_always_sends_first_still_sends_its_data():
    """Two robots that stay in link (one waiting at its task beside a relay):
    each packet received restarts the spontaneous cooldown, so the one that
    always sends first would starve the other.  The other still sends once
    per cooldown while its neighbour's copy of its data is old."""
    from flykites.agents.interface import Send
    from flykites.agents.packets import DataExchange
    first, second = robot("robot_5", "robot_4", "robot_6"), robot("robot_3", "robot_2", "robot_4")
    obs = SimpleNamespace(nav=NavStatus.IDLE, neighbours=frozenset({"robot_5"}))
    sent = []
    for k in range(200):                                     # 100 s at 0.5 s steps
        t = 0.5 * k
        first.now = second.now = t
        if k % 60 == 0:                                      # every 30 s, always a step ahead
            out = []
            first._send_data("robot_3", out)
            for action in out:
                second._on_packet(action.packet, obs, [])
        actions = []
        second._spontaneous(obs, actions)
        for a in actions:
            if isinstance(a, Send) and isinstance(a.packet.body, DataExchange):
                sent.append(t)
                first._on_packet(a.packet, SimpleNamespace(nav=NavStatus.IDLE, neighbours=frozenset({"robot_3"})), [])
    assert sent and len(sent) <= 4                           # heard from, at most once per cooldown
    assert "robot_3" in first.states                         # its data reached the other


def test_a_task_given_up_and_reopened_with_its_chain_at_once_gives_its_robot_the_role():
    """The operator presumed the task robot lost (news "unservable"), heard of
    it again and reopened the task, assigning its chain in the same step: the
    news says "assigned", never "confirmed".  The robot takes its role from
    that very packet (it ignored the task's roles for good before)."""
    from flykites.agents.packets import DataExchange, RelayAssignment
    r = robot("robot_3", "robot_2", "robot_4")
    r.here, r.now = (1.0, 1.0), 100.0
    lost = TaskNews(1, (2.0, 1.0), "robot_3", 1.0, "unservable", 60.0, stamp_s=90.0)
    r._absorb(DataExchange("operator", 90.0, tasks=(lost,)))
    assert 1 in r.finished_tasks
    r.now = 130.0
    again = TaskNews(1, (2.0, 1.0), "robot_3", 1.0, "assigned", 60.0, stamp_s=129.0)
    role = RelayAssignment(1, "robot_3", (2.0, 1.0), 0, ("robot_3", "robot_8"), 129.0)
    r._absorb(DataExchange("operator", 129.0, tasks=(again,), relays=(role,)))
    assert r.role is not None and r.role.task_id == 1 and 1 not in r.finished_tasks


def test_a_task_robot_that_gave_up_its_role_waits_again_when_the_operator_plans_the_task_again():
    """The task robot of two tasks gave up its role for the first (its chain
    fell silent) and came home, where the operator had planned that task
    again ("confirmed", news newer than the give-up).  It waits at that
    task's place, where the operator sends the new chain, not at its other
    task's (cave_fingers soak, seed 48: neither chain came up for 900 s)."""
    from flykites.agents.packets import DataExchange, RelayAssignment
    r = robot("robot_1", "robot_8", "robot_2")
    r.now = 700.0
    r._take_role(RelayAssignment(1, "robot_1", (42.0, 6.0), 0, ("robot_1", "robot_7", "robot_6"), 700.0))
    r.now = 1914.0
    r._give_up_role()
    r.tasks[2] = TaskNews(2, (71.0, 55.0), "robot_1", 1.0, "confirmed", 70.0, received_s=1148.0, stamp_s=1900.0)
    # news from before the give-up, or of the old chain, does not bring the first task back
    r.tasks[1] = TaskNews(1, (42.0, 6.0), "robot_1", 1.0, "confirmed", 60.0, received_s=617.0, stamp_s=1900.0)
    assert r._own_confirmed_task().task_id == 2
    r.tasks[1] = TaskNews(1, (42.0, 6.0), "robot_1", 1.0, "assigned", 60.0, received_s=617.0, stamp_s=1938.0)
    assert r._own_confirmed_task().task_id == 2
    # the operator's re-plan, heard at home after the give-up: wait for it first
    replanned = TaskNews(1, (42.0, 6.0), "robot_1", 1.0, "confirmed", 60.0, received_s=617.0, stamp_s=1939.0)
    r._absorb(DataExchange("operator", 1939.0, tasks=(replanned,)))
    assert r._own_confirmed_task().task_id == 1
    # an older role of that task stays refused; the new chain's role is taken
    r._take_role(RelayAssignment(1, "robot_1", (42.0, 6.0), 0, ("robot_1", "robot_7", "robot_6"), 700.0))
    assert r.role is None
    r._take_role(RelayAssignment(1, "robot_1", (42.0, 6.0), 0, ("robot_1", "robot_7"), 1991.0))
    assert r.role is not None and r.role.stamp_s == 1991.0


def test_a_task_robot_that_waited_out_its_task_once_waits_again_after_a_later_role_is_given_up():
    """The robot once waited out its task at p_k (no role came) and went
    home; later it took a role for that task, its chain fell silent and it
    gave the role up; the operator planned the task again.  It waits at
    p_k again: the earlier wait must not hide the re-plan (else it goes to
    its other task's place, the cave_fingers soak 48 failure)."""
    from flykites.agents.packets import DataExchange, RelayAssignment
    r = robot("robot_1", "robot_8", "robot_2")
    r.await_done[1] = 900.0                                  # waited out at p_1 once
    r.tasks[2] = TaskNews(2, (71.0, 55.0), "robot_1", 1.0, "confirmed", 70.0, received_s=1148.0, stamp_s=1000.0)
    r.tasks[1] = TaskNews(1, (42.0, 6.0), "robot_1", 1.0, "confirmed", 60.0, received_s=617.0, stamp_s=1000.0)
    r.now = 1000.0
    assert r._own_confirmed_task().task_id == 2               # p_1 waited out: not again on its own
    r.now = 1200.0
    r._take_role(RelayAssignment(1, "robot_1", (42.0, 6.0), 0, ("robot_1", "robot_7"), 1200.0))
    assert r.role is not None
    r.now = 1914.0
    r._give_up_role()
    replanned = TaskNews(1, (42.0, 6.0), "robot_1", 1.0, "confirmed", 60.0, received_s=617.0, stamp_s=1939.0)
    r._absorb(DataExchange("operator", 1939.0, tasks=(replanned,)))
    assert r._own_confirmed_task().task_id == 1


def test_a_task_robot_waits_on_the_operators_clock_when_its_task_is_planned_again():
    """The operator restarts the task robot's wait when it reopens the task
    (or re-plans it for a lost relay).  A robot that kept the start of its
    first role gave up at once and went home while the operator still
    waited for it: a 600 s stall in the soak."""
    from flykites.agents.packets import RelayAssignment
    r = robot("robot_6", "robot_5", "robot_7")
    r.now = 1000.0
    first = RelayAssignment(4, "robot_6", (3.0, 3.0), 0, ("robot_6", "robot_5"), 1000.0, wait_since_s=1000.0)
    r._take_role(first)
    assert r.ask_since_s == 1000.0
    r.now = 1500.0
    again = RelayAssignment(4, "robot_6", (3.0, 3.0), 0, ("robot_6", "robot_8"), 1500.0, wait_since_s=1500.0)
    r._take_role(again)
    assert r.ask_since_s == 1500.0
    # a re-plan that keeps the operator's wait keeps ours
    r.now = 1600.0
    kept = RelayAssignment(4, "robot_6", (3.0, 3.0), 0, ("robot_6", "robot_3"), 1600.0, wait_since_s=1500.0)
    r._take_role(kept)
    assert r.ask_since_s == 1500.0


def test_a_robot_that_follows_the_walking_operator_logs_one_return_per_visit():
    """Beside a walking operator a robot without meetings goes for its
    target again every few seconds; that is one visit, not one return each
    time (the metrics count returns; cave soak run 12 logged one every 3 s)."""
    from flykites.agents.packets import PlanEvent
    r = robot("robot_3", "", "")
    for t in (10.0, 13.0, 16.0, 40.0):
        r.now = t
        r.plan.append(PlanEvent("return", "operator", (1.0, 1.0), t))
        r._returned([])
    assert [e.time_s for e in r.drain_events() if e.kind == "return"] == [10.0, 40.0]


@pytest.mark.parametrize("meet_in_s, visited_s_ago, goes", [(100.0, 1000.0, True), (4.0, 1000.0, False),
                                                            (100.0, 10.0, False)])
def test_a_robot_with_nothing_to_explore_before_its_meeting_visits_the_operator_if_it_fits(
        meet_in_s, visited_s_ago, goes):
    """Not in the paper: the time a robot would wait at a meeting point
    carries its data home when the way there and on to the meeting fits
    (and it has not just been there)."""
    from flykites.agents.packets import OperatorState, PlanEvent
    r = robot("robot_4", "robot_3", "robot_5")
    r.config = r.config.replace(spare_visits=True)
    r.knowledge.data[:] = 0                                    # a free 2 x 2 m room, no frontier
    r.here, r.now = (1.0, 1.0), 500.0
    r.operator = OperatorState((0.2, 0.2), (0.2, 0.2), 400.0)
    r.at_operator_s = r.now - visited_s_ago
    ev = PlanEvent("meet", "robot_5", (1.8, 1.8), r.now + meet_in_s)
    r.plan = [ev]
    r._explore(ev, [])
    assert any(e.kind == "return" for e in r.plan) == goes
    assert any(e.kind == "spare_return" for e in r.drain_events()) == goes
    off = robot("robot_4", "robot_3", "robot_5")               # the default: no such visit
    off.knowledge.data[:] = 0
    off.here, off.now, off.operator, off.at_operator_s = r.here, r.now, r.operator, r.at_operator_s
    off.plan = [ev]
    off._explore(ev, [])
    assert not any(e.kind == "return" for e in off.plan)


@pytest.mark.parametrize("enabled, frontier_left, goes_home", [(True, False, True), (False, False, False),
                                                               (True, True, False)])
def test_a_robot_whose_map_has_no_frontier_left_goes_home_instead_of_waiting_for_its_meetings(
        enabled, frontier_left, goes_home):
    """Not in the paper (config home_when_explored): with no frontier left on
    its map the robot holds the whole place, so it brings the map home now
    and drops its meetings (cave, seed 3: a robot with the last 2 % waited
    115 s at a far meeting point).  With a frontier left it keeps them."""
    from flykites.agents.packets import OperatorState, PlanEvent
    r = robot("robot_4", "robot_3", "robot_5", cells=100, config=Config(home_when_explored=enabled))
    r.knowledge.data[:] = 0                                    # a free 10 x 10 m room, all known
    if frontier_left:
        r.knowledge.data[:, 70:] = -1                          # its east part still unknown
    r.here, r.now = (5.0, 5.0), 500.0
    r.operator = OperatorState((1.0, 1.0), (1.0, 1.0), 400.0)  # 5.7 m away: out of link
    ev = PlanEvent("meet", "robot_5", (6.0, 6.0), r.now + 300.0)
    r.plan = [ev]
    r._explore(ev, [])
    assert (ev not in r.plan) == goes_home
    assert any(e.kind == "return" for e in r.plan) == goes_home
    assert any(e.kind == "meeting_dropped" and dict(e.data)["partner"] == "robot_5"
               for e in r.drain_events()) == goes_home


@pytest.mark.parametrize("enabled, already_carried, meet_in_s, goes", [
    (True, False, 300.0, True), (False, False, 300.0, False), (True, True, 300.0, False),
    (True, False, 10.0, False)])
def test_a_robot_that_found_a_task_takes_the_news_home_when_the_visit_fits_before_its_meeting(
        enabled, already_carried, meet_in_s, goes):
    """Not in the paper (config task_news_goes_home): the news of a task
    goes home at once (stage T1) when the way to the operator and on to
    the next meeting fits; not when a messenger already carries it, nor
    when the meeting is too close."""
    from flykites.agents.packets import OperatorState, PlanEvent
    r = robot("robot_4", "robot_3", "robot_5", cells=100, config=Config(task_news_goes_home=enabled))
    r.knowledge.data[:] = 0
    r.knowledge.data[:, 70:] = -1                              # something left to explore
    r.here, r.now = (5.0, 5.0), 500.0
    r.operator = OperatorState((1.0, 1.0), (1.0, 1.0), 400.0)
    r.tasks[2] = TaskNews(2, (5.5, 5.0), "robot_4", 1.0, discovered_s=490.0, stamp_s=490.0)
    if already_carried:
        r.news_sent.add(2)
    ev = PlanEvent("meet", "robot_5", (6.0, 6.0), r.now + meet_in_s)
    r.plan = [ev]
    r._explore(ev, [])
    assert ev in r.plan
    assert any(e.kind == "return" for e in r.plan) == goes
    assert any(e.kind == "news_return" for e in r.drain_events()) == goes


def test_the_partner_of_a_messenger_counts_its_task_news_as_carried_home():
    """A partner whose data left with the planner's messenger sends no
    second messenger for the same news at its next meeting."""
    from flykites.agents.packets import MeetingAgreement, PlanEvent
    r = robot("robot_4", "robot_3", "robot_5")
    r.now = 200.0
    r.tasks[2] = TaskNews(2, (1.5, 1.0), "robot_4", 1.0, discovered_s=190.0, stamp_s=190.0)
    assert [n.task_id for n in r._unsent_news()] == [2]
    ret = PlanEvent("return", "operator", (1.0, 1.0), 260.0)
    r._adopt_agreement(MeetingAgreement("robot_3", "robot_4", PlanEvent("meet", "robot_3", (1.0, 1.0), 300.0),
                                        messenger="robot_3", return_event=ret))
    assert r._unsent_news() == []
    assert r.planned_returns["robot_3"] == 260.0


@pytest.mark.parametrize("walk_m, first", [(10.0, "stood"), (30.0, "task")])
def test_after_a_short_walk_a_robot_looks_where_the_operator_stood_before_newer_task_places(walk_m, first):
    """A short walk (an announcement, III-B3 (II)) may never have begun: its
    echo was lost.  Soak, cave_fingers 12: every robot searched three far
    task places found after that news first, and the operator, which never
    left, heard of nobody from 60 s to 2300 s.  After a long walk (for a
    chain) the task place still comes first."""
    from flykites.agents.packets import OperatorState
    r = robot("robot_3", "robot_2", "robot_4")
    stood, target = (4.0, 14.0), (4.0 + walk_m, 14.0)
    r.operator = r.operator_heard = OperatorState(stood, target, 100.0)
    r.here = target
    r.tasks[2] = TaskNews(2, (60.0, 40.0), "robot_7", 1.0, "discovered", stamp_s=200.0)
    r._search_operator()
    if first == "stood":
        # A walk of its own that may never have begun (cave, seed 15,
        # speed_spread 0.02: nobody reached the operator for 840 s while
        # every messenger went to the told target): where it stood, at once.
        assert r.operator.target == stood
        return
    assert r.operator.target == target              # the first miss: wait here
    r._search_operator()
    assert r.operator.target == (60.0, 40.0)


def _replan_setup(name: str):
    """``name`` standing at its anchor (1.0, 1.0) of task 4's chain robot_7 (task
    robot), robot_3, robot_5 (next to the operator), and the operator's re-plan
    notice that moves both relays to (1.5, 1.5)."""
    from flykites.agents.interface import Pose
    from flykites.agents.packets import ChainNotice, RelayAssignment
    chain = ("robot_7", "robot_3", "robot_5")
    r = robot(name, "robot_2", "robot_4")
    r.knowledge.data[:] = 0                              # all known free
    r.here, r.now = (1.0, 1.0), 50.0
    r._take_role(RelayAssignment(4, name, (1.0, 1.0), chain.index(name), chain, 40.0))
    r._relay_move(SimpleNamespace(nav=NavStatus.IDLE, pose=Pose(1.0, 1.0, 0.0), neighbours=frozenset()), [])
    assert r.mode == "relay"
    roles = tuple(RelayAssignment(4, n, (1.5, 1.5) if i else (1.0, 1.0), i, chain, 60.0) for i, n in enumerate(chain))
    return r, ChainNotice(4, "replan", 60.0, (), roles)


def _step(r, t: float, inbox=()):
    from flykites.agents.interface import Observation, Pose
    return r.step(Observation(time_s=t, pose=Pose(1.0, 1.0, 0.0), nav=NavStatus.IDLE, inbox=list(inbox)))


@pytest.mark.parametrize("echoed", [True, False])
def test_a_relay_given_a_new_anchor_holds_its_place_until_the_relay_below_echoes_the_replan(echoed):
    """Leaving at once broke the link to the relay below before the notice got
    through, and the chain below kept its old anchors (soak, emporium 37).  The
    relay holds its place while it sends the notice down, and leaves once the
    relay below echoes it, or after REPLAN_HOLD_S (the relay below may be dead)."""
    from flykites.agents.interface import NavigateTo, Packet, Send
    from flykites.agents.relay_role import REPLAN_HOLD_S
    r, notice = _replan_setup("robot_5")

    def sent_down(actions):
        return any(isinstance(a, Send) and a.packet.dst == "robot_3" and a.packet.body == notice for a in actions)

    def drives(actions):
        return any(isinstance(a, NavigateTo) and a.goal == (1.5, 1.5) for a in actions)

    actions = _step(r, 61.0, [Packet("operator", "robot_5", notice)])
    assert r.role.anchor == (1.5, 1.5) and sent_down(actions) and not drives(actions)
    for t in (62.0, 70.0, 61.0 + REPLAN_HOLD_S - 1.0):
        actions = _step(r, t)
        assert sent_down(actions) and not drives(actions)
    if echoed:
        actions = _step(r, 61.0 + REPLAN_HOLD_S - 0.5, [Packet("robot_3", "robot_5", notice)])
    else:
        actions = _step(r, 61.0 + REPLAN_HOLD_S + 0.5)
    assert drives(actions)
    assert not sent_down(_step(r, 61.0 + REPLAN_HOLD_S + 1.0))


def test_a_relay_echoes_a_replan_to_the_relay_above_and_waits_for_the_one_below():
    """The echo goes to the sender when that is our neighbour toward the
    operator, also for a copy of a notice we already took; the same notice
    from the robot below is its echo, and we leave for our new anchor."""
    from flykites.agents.interface import NavigateTo, Packet, Send
    r, notice = _replan_setup("robot_3")

    def sends(actions, to):
        return [a for a in actions if isinstance(a, Send) and a.packet.dst == to and a.packet.body == notice]

    actions = _step(r, 61.0, [Packet("robot_5", "robot_3", notice)])
    assert sends(actions, "robot_5") and sends(actions, "robot_7")     # the echo up, the notice down
    assert r.role.anchor == (1.5, 1.5)
    assert sends(_step(r, 61.5, [Packet("robot_5", "robot_3", notice)]), "robot_5")    # a copy
    assert not sends(_step(r, 62.0, [Packet("robot_2", "robot_3", notice)]), "robot_2")   # not our chain
    actions = _step(r, 62.5, [Packet("robot_7", "robot_3", notice)])
    assert any(isinstance(a, NavigateTo) and a.goal == (1.5, 1.5) for a in actions)
    assert not sends(actions, "robot_5")
    actions = _step(r, 63.0)
    assert not sends(actions, "robot_7") and not sends(actions, "robot_5")


@pytest.mark.parametrize("near_m, open_task, goes_near", [(20.0, False, True), (0.0, False, False),
                                                          (20.0, True, False)])
def test_a_frontier_found_near_on_the_way_comes_before_the_allotted_far_one(near_m, open_task, goes_near):
    """Not in the paper (config near_frontier_m): between meetings a robot
    takes a frontier this near (by way) before the one its meeting plan
    allotted it, when its next event still fits; left for later, such a
    frontier was often far from every later plan (cave, spread only: a dead
    end's mouth seen mid-route was reached 980 s later).  With a task open
    (or the option off) it keeps to its allotted goal."""
    from flykites.agents.interface import NavigateTo
    from flykites.agents.packets import PlanEvent
    r = robot("robot_4", "robot_3", "robot_5", cells=300, config=Config(near_frontier_m=near_m))
    r.knowledge.data[:] = -1
    r.knowledge.data[138:162, 30:270] = 100                    # walls of a corridor 3-27 m long ...
    r.knowledge.data[140:160, 30:270] = 0                      # ... known free, open at both ends
    r.here, r.now = (5.0, 15.0), 500.0
    frontiers = r.knowledge.frontiers(r.now)
    west = min(frontiers, key=lambda f: f.goal[0])
    east = max(frontiers, key=lambda f: f.goal[0])
    assert west.goal[0] < 4.0 and east.goal[0] > 26.0
    r.goals = [tuple(east.goal)]                               # the meeting plan allotted the far end
    if open_task:
        r.tasks[1] = TaskNews(1, (20.0, 15.0), "robot_8", 1.0, status="confirmed")
    ev = PlanEvent("meet", "robot_5", (15.0, 15.0), r.now + 300.0)
    r.plan = [ev]
    actions = []
    r._explore(ev, actions)
    goals = [a.goal for a in actions if isinstance(a, NavigateTo)]
    assert goals, "the robot should drive to a frontier"
    assert (math.dist(goals[0], west.goal) < 0.5) == goes_near
    assert (math.dist(goals[0], east.goal) < 0.5) == (not goes_near)


def _role_setup():
    """robot_3 with robot_4 as its ring predecessor, robot_4 outside robot_3's chain."""
    from flykites.agents.packets import RelayAssignment
    relay = robot("robot_3", "robot_4", "robot_6")
    relay.now = 100.0
    role = RelayAssignment(3, "robot_3", (1.5, 1.0), 1, ("robot_7", "robot_3", "robot_6"), 90.0)
    return relay, role


def test_a_relay_takes_no_new_meeting_from_a_predecessor_outside_its_chain():
    """Stage I of III-C1 keeps only the meetings that hand the decision on:
    an agreement from a planner who did not yet know of the role adds no
    meeting, or the relay keeps meeting it instead of going to its anchor
    (cave seed 11: four meetings in 540 s, T3 732.5 s)."""
    from flykites.agents.packets import MeetingAgreement, PlanEvent
    relay, role = _role_setup()
    relay._take_role(role)
    relay._adopt_agreement(MeetingAgreement("robot_4", "robot_3", PlanEvent("meet", "robot_4", (1.2, 1.2), 300.0),
                                            partner_goals=((1.8, 1.8),)))
    assert not any(e.kind == "meet" and e.partner == "robot_4" for e in relay.plan)
    assert relay.goals == []
    # A chain member's agreement still counts (it hands the same decision on).
    relay._adopt_agreement(MeetingAgreement("robot_7", "robot_3", PlanEvent("meet", "robot_7", (1.2, 1.2), 300.0)))
    assert any(e.kind == "meet" and e.partner == "robot_7" for e in relay.plan)
    # Without a role the same agreement is a spread meeting, as before.
    spread = robot("robot_3", "robot_4", "robot_6")
    spread.now = 100.0
    spread._adopt_agreement(MeetingAgreement("robot_4", "robot_3", PlanEvent("meet", "robot_4", (1.2, 1.2), 300.0),
                                             partner_goals=((1.8, 1.8),)))
    assert [e.time_s for e in spread.plan if e.kind == "meet" and e.partner == "robot_4"] == [300.0]
    assert spread.goals == [(1.8, 1.8)]


@pytest.mark.parametrize("partner_mode, plans_meeting", [("transition", False), ("relay", False), ("spread", True)])
def test_a_planner_plans_no_next_meeting_with_a_partner_that_left_for_a_chain(partner_mode, plans_meeting):
    """The planner sees from the partner's data that it holds a role: it
    hands over (no next meeting) instead of planning one the relay would not keep."""
    from flykites.agents.robot import Handshake
    from flykites.agents.packets import PlanEvent
    planner = robot("robot_4", "robot_1", "robot_3")
    planner.now = 100.0
    planner.knowledge.data[:, :] = 0          # all free: frontiers only at the unknown border, none here
    planner.knowledge.data[0, :] = -1         # one unknown row: a frontier to plan for
    planner.states["robot_3"] = RobotState("robot_3", (1.0, 1.0), 99.0, partner_mode, (), "robot_4", "robot_6")
    ev = PlanEvent("meet", "robot_3", (1.0, 1.0), 100.0)
    planner.plan = [ev]
    planner.here = (1.0, 1.0)
    hs = Handshake(ev, "robot_3", True, 99.0)
    hs.got_data = True
    actions = []
    planner._plan_with(hs, actions)
    assert hs.agreement is not None
    assert (hs.agreement.next_meeting.kind == "meet") == plans_meeting
    assert any(e.kind == "meet" and e.partner == "robot_3" for e in planner.plan) == plans_meeting


def test_a_robot_leaves_a_role_of_a_chain_that_a_newer_chain_of_its_task_leaves_it_out_of():
    """The operator planned task 3 again with other robots (after a walk
    back): a relay of the old chain that hears of the new one goes home at
    once, the old role does not come back, a robot offered its old role
    together with the new chain does not take it, and a member of the new
    chain takes its new role."""
    from flykites.agents.packets import DataExchange, RelayAssignment
    old_chain, new_chain = ("robot_7", "robot_8", "robot_2", "robot_4"), ("robot_7", "robot_5")
    old = {n: RelayAssignment(3, n, (1.0 + 0.2 * k, 1.0), k, old_chain, 1148.0) for k, n in enumerate(old_chain)}
    new = tuple(RelayAssignment(3, n, (1.0, 1.0 + 0.2 * k), k, new_chain, 1670.0) for k, n in enumerate(new_chain))
    holder = robot("robot_8", "robot_7", "robot_1")
    holder.here, holder.now = (1.2, 1.0), 1700.0
    holder._take_role(old["robot_8"])
    holder._absorb(DataExchange("robot_7", 1700.0, relays=(old["robot_8"],)))    # nothing newer: it keeps it
    assert holder.role == old["robot_8"]
    holder._absorb(DataExchange("robot_7", 1700.5, relays=(old["robot_8"],) + new))
    assert holder.role is None and holder.mode == "spread" and [e.kind for e in holder.plan] == ["return"]
    assert "role_superseded" in [e.kind for e in holder.log.drain()]
    holder.now = 1701.0
    holder._absorb(DataExchange("robot_7", 1701.0, relays=(old["robot_8"],)))    # the old role once more
    assert holder.role is None
    late = robot("robot_4", "robot_3", "robot_5")
    late.now = 1710.0
    late._absorb(DataExchange("robot_2", 1710.0, relays=(old["robot_4"],) + new))
    assert late.role is None and late.mode == "spread"
    member = robot("robot_5", "robot_4", "robot_6")
    member.now = 1710.0
    member._absorb(DataExchange("robot_2", 1710.0, relays=tuple(old.values()) + new))
    assert member.role == new[1]


def _silent_partner_run(first_heard_s: float, until_s: float) -> FlyKitesRobot:
    """robot_4 with a meeting with robot_3 at 20 s; robot_3 stands in link from
    ``first_heard_s`` on, its last packet then, and sends nothing after (a
    node that died while its body, and so its place on the radio, stayed)."""
    from flykites.agents.interface import Observation, Pose
    from flykites.agents.packets import DataExchange, PlanEvent
    r = robot("robot_4", "robot_3", "robot_5")
    r.plan = [PlanEvent("meet", "robot_3", (1.0, 1.0), 20.0)]
    hello = robot("robot_3", "robot_2", "robot_4")
    hello.now = first_heard_s
    out: list = []
    hello._send_data("robot_4", out)
    t = 0.0
    while t <= until_s:
        inbox = [a.packet for a in out] if t == first_heard_s else []
        neighbours = frozenset({"robot_3"}) if t >= first_heard_s else frozenset()
        r.step(Observation(t, Pose(1.0, 1.0, 0.0), neighbours=neighbours, inbox=inbox))
        t += 0.5
    assert any(isinstance(a.packet.body, DataExchange) for a in out)
    return r


def test_a_partner_in_link_that_never_answers_is_given_up():
    r = _silent_partner_run(first_heard_s=0.0, until_s=400.0)
    kinds = [e.kind for e in r.log.drain()]
    assert kinds.count("meeting_missed") >= 3 and "partner_lost" in kinds
    assert r.pred == ""                                  # left; it goes home to be put back into the ring


@pytest.mark.parametrize("first_heard_s, until_s", [(10.0, 40.0), (0.0, 110.0)])
def test_a_partner_silent_for_a_while_only_is_asked_again(first_heard_s, until_s):
    """Just come into link and busy with its other neighbour, or a messenger
    waiting at the operator for a relay decision (cave seed 13: silent to its
    ring neighbour for 50 s in link): no miss."""
    r = _silent_partner_run(first_heard_s=first_heard_s, until_s=until_s)
    kinds = [e.kind for e in r.log.drain()]
    assert "handshake_timeout" in kinds and "meeting_missed" not in kinds
    assert r.pred == "robot_3"

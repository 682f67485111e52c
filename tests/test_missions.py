"""Whole missions on a small world: full-comm and FlyKites' spread mode."""

import math

import pytest

from flykites.config import Config
from flykites.sim.mission import run_mission
from flykites.spread.coordination import EXCHANGE_S


def test_full_comm_reaches_full_coverage(rooms_world):
    result = run_mission(rooms_world, method="full-comm", robots=3, seed=0, time_limit_s=600)
    m = result.metrics
    assert m["exploration_time_s"] is not None and m["fleet_coverage"] >= 0.99
    assert m["operator_map_time_s"] == m["exploration_time_s"]   # shared map, instantly


def test_full_comm_is_deterministic(rooms_world):
    a = run_mission(rooms_world, method="full-comm", robots=3, seed=3, time_limit_s=200).metrics
    b = run_mission(rooms_world, method="full-comm", robots=3, seed=3, time_limit_s=200).metrics
    for key in ("exploration_time_s", "explored_area_m2", "sim_s"):
        assert a[key] == b[key]


@pytest.fixture(scope="module")
def spread_run(rooms_world_module):
    return run_mission(rooms_world_module, method="flykites", robots=3, seed=0, time_limit_s=1500)


def test_flykites_operator_ends_with_full_map(spread_run):
    m = spread_run.metrics
    assert m["operator_map_time_s"] is not None
    assert m["operator_coverage"] >= 0.99
    assert m["meetings"] > 0 and m["returns"] > 0 and m["planner_calls"] > 0


def test_ring_invariant_after_every_meeting(spread_run):
    """Each robot keeps exactly its two ring neighbours, and every meeting is
    with one of them (spontaneous ones are counted apart)."""
    agents = spread_run.engine.agents
    ring = ["robot_1", "robot_2", "robot_3"]
    for k, name in enumerate(ring):
        assert agents[name].pred == ring[k - 1]
        assert agents[name].succ == ring[(k + 1) % 3]
    for ev in spread_run.trace.events:
        if ev.kind == "meeting":
            robot = agents[ev.agent]
            assert ev.get("partner") == robot.succ      # the predecessor plans each meeting


def test_every_confirmed_meeting_is_kept_or_counted_missed(spread_run):
    events = spread_run.trace.events
    planned = [(ev.agent, ev.get("partner"), ev.get("next_time_s")) for ev in events
               if ev.kind == "meeting" and ev.get("next_time_s") is not None]
    held = [(ev.agent, ev.get("partner"), ev.time_s) for ev in events if ev.kind == "meeting"]
    missed = [(ev.agent, ev.get("partner"), ev.time_s) for ev in events if ev.kind == "meeting_missed"]
    end = spread_run.engine.time_s
    for agent, partner, t in planned:
        if t + 60.0 > end:
            continue   # still pending when the mission ended
        kept = any(a == agent and p == partner and t - 130.0 <= h <= t + 60.0 for a, p, h in held)
        lost = any({a, p} == {agent, partner} and h >= t for a, p, h in missed)
        assert kept or lost, (agent, partner, t)


LATENCY_S = 40.0    # T_h of the run below: about a third of that mission, so eq. 6 must act


@pytest.fixture(scope="module")
def bounded_return_run(rooms_world_module):
    """FlyKites with T_h = 40 s and the messenger due by t + T^_h (messenger_slack_s = 0)."""
    config = Config().replace(return_latency_s=LATENCY_S, messenger_slack_s=0.0)
    return run_mission(rooms_world_module, method="flykites", robots=3, seed=0, config=config, time_limit_s=1500)


def test_operator_update_gap_is_bounded(bounded_return_run):
    """Eq. 6: the operator hears from a robot at least every T_h.

    With messenger_slack_s = 0 the messenger is due at the operator by
    t + T^_h, and eq. 6's check after each meeting sends it while it can
    still make that.  So the longest gap between operator updates is T_h
    plus at most one handshake (EXCHANGE_S: the exchange at the operator);
    travel estimates carry nav_slack and err on the early side.  Also a
    mission of S seconds then needs at least floor(S / T_h) returns."""
    m = bounded_return_run.metrics
    gap = m["max_operator_update_gap_s"]
    assert gap is not None and gap <= LATENCY_S + EXCHANGE_S
    assert m["sim_s"] > 2 * LATENCY_S
    assert m["returns"] >= math.floor(m["sim_s"] / LATENCY_S)


def test_a_full_comm_robot_does_not_go_back_to_a_frontier_goal_it_scanned_from():
    """A frontier left after the scan on arrival hides from its goal; going
    back kept every robot of a willow mission standing at one for good."""
    from flykites.agents.interface import MissionSetup, NavigateTo, NavStatus, Observation, Pose
    from flykites.methods.full_comm import FullCommRobot, SharedBoard
    setup = MissionSetup(grid_shape=(100, 100), resolution=0.1, origin=(0.0, 0.0), robots=("robot_1",),
                         start=(1.0, 5.0))
    board = SharedBoard(setup, Config())
    board.knowledge.data[:, :50] = 0                   # known free for x < 5 m, unknown beyond
    r = FullCommRobot("robot_1", setup, Config(), board)
    frontiers = board.knowledge.frontiers(0.0)
    nearest = min(frontiers, key=lambda f: math.dist(f.goal, (1.0, 5.0)))
    r.driver.goal = nearest.goal
    actions = r.step(Observation(time_s=10.0, pose=Pose(nearest.goal[0], nearest.goal[1], 0.0),
                                 nav=NavStatus.SUCCEEDED))
    goals = [a.goal for a in actions if isinstance(a, NavigateTo)]
    assert goals and goals[0] != nearest.goal and goals[0] in [f.goal for f in frontiers]

"""Where the operator walks on its own (III-B3 (II)): toward the fleet, or,
when the fleet is around it, toward frontiers too far for a round trip of T_h."""

import numpy as np

from flykites.agents.interface import MissionSetup, Observation, Packet, Pose
from flykites.agents.operator import REGROUP_T_H, FlyKitesOperator
from flykites.agents.packets import DataExchange, OperatorState, RobotState
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2")


def operator_in_corridor(known_m: float) -> FlyKitesOperator:
    """A 2 m x 40 m corridor known up to ``known_m`` from its west end; the
    operator and both robots stand at its west end."""
    setup = MissionSetup(grid_shape=(20, 400), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS,
                         start=(1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), script={})
    m = op.knowledge.data
    m[:, :] = -1
    m[1:19, 1:int(known_m * 10)] = 0
    m[0, :int(known_m * 10)] = m[19, :int(known_m * 10)] = m[:, 0] = 100
    op.knowledge.version += 1
    op.now = 100.0
    for name in ROBOTS:
        op.states[name] = RobotState(name, (1.5, 1.0), 99.0, "spread")
    return op


def test_operator_walks_toward_a_frontier_beyond_a_round_trip_of_t_h():
    op = operator_in_corridor(known_m=30.0)
    op._follow_fleet()
    c = op.config
    assert op.target[0] > op.here[0] + 0.5 * c.operator_step_m     # it walks east ...
    assert np.hypot(op.target[0] - op.here[0], op.target[1] - op.here[1]) <= c.operator_step_m + 1e-6
    assert any(e.kind == "operator_move" for e in op.log.drain())


def test_operator_stays_when_a_frontier_is_within_a_round_trip():
    op = operator_in_corridor(known_m=10.0)
    op._follow_fleet()
    assert op.target == op.setup.start
    assert not any(e.kind == "operator_move" for e in op.log.drain())


def walked_toward_the_fleet():
    """The operator chose a walk east after a robot's update; ``start`` is
    the target the fleet knew before."""
    op = operator_in_corridor(known_m=30.0)
    start = op.target
    op._follow_fleet()
    assert op.target != start
    op.drain_events()
    return op, start


def step(op: FlyKitesOperator, t: float, inbox=()) -> None:
    op.step(Observation(time_s=t, pose=Pose(*op.here), inbox=list(inbox)))


def test_an_operator_whose_walk_no_robot_echoed_walks_back_after_a_long_silence():
    """A passing robot took the update but not the reply: nobody knows the
    new target, and the fleet looks for the operator at the old one."""
    op, start = walked_toward_the_fleet()
    silence = REGROUP_T_H * op.config.return_latency_s
    step(op, 100.0 + silence - 1.0)
    assert op.target != start                      # not yet: a messenger may still come
    step(op, 100.0 + silence + 1.0)
    assert op.target == start
    assert any(e.kind == "operator_regroup" for e in op.drain_events())


def test_an_operator_whose_walk_a_robot_echoed_stays_however_long_the_silence():
    op, start = walked_toward_the_fleet()
    target = op.target
    echo = DataExchange(sender="robot_1", stamp_s=101.0, operator=OperatorState(op.here, target, op.state.stamp_s))
    step(op, 101.0, [Packet("robot_1", "operator", echo)])
    step(op, 101.0 + 10 * op.config.return_latency_s)
    assert op.target == target
    assert not any(e.kind == "operator_regroup" for e in op.drain_events())


def test_an_operator_told_nothing_new_by_the_robots_that_came_still_walks_back():
    """Robots that came but still hold the older state do not count as an echo."""
    op, start = walked_toward_the_fleet()
    old = DataExchange(sender="robot_2", stamp_s=101.0, operator=OperatorState(start, start, 0.0))
    step(op, 101.0, [Packet("robot_2", "operator", old)])
    step(op, 101.0 + REGROUP_T_H * op.config.return_latency_s + 1.0)
    assert op.target == start

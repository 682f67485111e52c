"""Where the operator walks on its own (III-B3 (II)): toward the fleet, or,
when the fleet is around it, toward frontiers too far for a round trip of T_h."""

import numpy as np

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import RobotState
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


def test_the_operator_walks_on_a_messengers_return_not_for_a_robot_passing_by():
    """III-B3: "upon each messenger's return".  A returning robot keeps
    sending until our answer reaches it, so it leaves with the new target; a
    soak run lost the operator for good after walking on the update of a
    robot that passed by and missed the answer."""
    from flykites.agents.packets import PlanEvent
    op = operator_in_corridor(known_m=30.0)
    op.desk.ring = list(ROBOTS)
    meet = PlanEvent("meet", "robot_2", (5.0, 1.0), 200.0)
    op.states["robot_1"] = RobotState("robot_1", (1.5, 1.0), 100.0, "spread", (meet,), "robot_2", "robot_2")
    op._after_update("robot_1")
    assert op.target == op.setup.start
    back = PlanEvent("return", "operator", (1.0, 1.0), 100.0)
    op.states["robot_1"] = RobotState("robot_1", (1.5, 1.0), 100.0, "messenger", (back, meet), "robot_2", "robot_2")
    op._after_update("robot_1")
    assert op.target[0] > op.here[0] + 0.5 * op.config.operator_step_m

"""Where the operator walks on its own (III-B3 (II)): toward the fleet, or,
when the fleet is around it, toward frontiers too far for a round trip of T_h."""

import numpy as np

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import DataExchange, OperatorState, PlanEvent, RobotState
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
    told = op.state.target
    assert told[0] > op.here[0] + 0.5 * c.operator_step_m     # it walks east ...
    assert np.hypot(told[0] - op.here[0], told[1] - op.here[1]) <= c.operator_step_m + 1e-6
    assert any(e.kind == "operator_announce" for e in op.log.drain())


def test_operator_stays_when_a_frontier_is_within_a_round_trip():
    op = operator_in_corridor(known_m=10.0)
    op._follow_fleet()
    assert op.state.target == op.setup.start
    assert not any(e.kind in ("operator_announce", "operator_move") for e in op.log.drain())


def _ring_robot_visits(op: FlyKitesOperator, stamp_s: float) -> None:
    op.desk.ring = list(ROBOTS)
    meet = PlanEvent("meet", "robot_2", (5.0, 1.0), stamp_s + 100.0)
    op.states["robot_1"] = RobotState("robot_1", (1.5, 1.0), stamp_s, "spread", (meet,), "robot_2", "robot_2")


def _data_from(op: FlyKitesOperator, operator_state) -> DataExchange:
    return DataExchange(sender="robot_1", stamp_s=op.now, map=None, states=(op.states["robot_1"],),
                        returns=(), tasks=(), operator=operator_state)


def test_the_operator_walks_only_once_a_robot_echoes_its_new_target():
    """A robot passing by may leave before our answer reaches it (a soak run
    lost the operator for good that way): the new target is told at once,
    the walk starts only when a robot's data holds it."""
    op = operator_in_corridor(known_m=30.0)
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    told = op.state
    assert told.target[0] > op.here[0] + 0.5 * op.config.operator_step_m
    assert op.data_packet().operator == told          # our answer carries it
    assert op._pending_walk is None and op.target == op.here   # ... but we stand
    op.now += 2.0
    op._absorb("robot_1", _data_from(op, OperatorState((1.0, 1.0), (1.0, 1.0), 0.0)))   # an old copy
    assert op._pending_walk is None
    op._absorb("robot_1", _data_from(op, told))       # the echo
    assert op._pending_walk == told.target == op.target


def test_a_told_walk_is_dropped_when_a_chain_is_planned_from_where_the_operator_stands():
    """A soak run: the echo came after a chain was assigned, the operator
    walked, and the chain's top link flickered for the rest of the task."""
    from flykites.agents.task_record import TaskRecord
    op = operator_in_corridor(known_m=30.0)
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    told = op.state
    op.desk.tasks[7] = TaskRecord(7, (20.0, 1.0), "robot_2", 1.0, 30.0, status="assigned")
    op.now += 1.0
    op._drop_announcement_for_chains()
    assert op.state.target == op.here and op.state.stamp_s > told.stamp_s     # the robots learn we stay
    op._absorb("robot_1", _data_from(op, told))       # a late echo of the old target
    assert op._pending_walk is None and op.target == op.here


def test_an_unechoed_announcement_is_replaced_after_t_h_not_before():
    op = operator_in_corridor(known_m=30.0)
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    first = op.state
    op.now += 10.0
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    assert op.state == first                          # still told, nobody echoed yet
    op.now += op.config.return_latency_s
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    assert op.state.stamp_s == op.now and op._pending_walk is None


def test_a_walk_the_operator_is_asked_for_starts_at_once():
    op = operator_in_corridor(known_m=30.0)
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    op.set_target((8.0, 1.0))
    assert op._pending_walk == (8.0, 1.0) and op._announced is None


def test_a_robot_told_a_new_target_echoes_it_at_once_and_the_operator_goes():
    from types import SimpleNamespace

    from flykites.agents.interface import OPERATOR, NavStatus, Packet, Send
    from flykites.agents.robot import FlyKitesRobot
    op = operator_in_corridor(known_m=30.0)
    _ring_robot_visits(op, op.now)
    op._after_update("robot_1")
    rob = FlyKitesRobot("robot_1", op.setup, Config())
    rob.now = op.now
    obs = SimpleNamespace(nav=NavStatus.IDLE, neighbours=frozenset({OPERATOR}))
    out = []
    rob._on_packet(Packet(OPERATOR, "robot_1", op.data_packet()), obs, out)
    echoes = [a.packet.body for a in out if isinstance(a, Send) and a.packet.dst == OPERATOR
              and isinstance(a.packet.body, DataExchange)]
    assert len(echoes) == 1 and echoes[0].operator == op.state
    op._absorb("robot_1", echoes[0])
    assert op._pending_walk == op.state.target
    out = []
    rob._on_packet(Packet(OPERATOR, "robot_1", op.data_packet()), obs, out)     # nothing new: no echo
    assert not [a for a in out if isinstance(a, Send) and a.packet.dst == OPERATOR]


def _announced_in_mid_walk() -> FlyKitesOperator:
    """An operator 3 m along its walk to (8, 1) when a ring robot visits and
    it announces its next walk."""
    op = operator_in_corridor(known_m=30.0)
    op.set_target((8.0, 1.0))
    op._walk()
    op.here = (3.0, 1.0)                               # on the way
    _ring_robot_visits(op, op.now)
    op._follow_fleet()
    return op


def _step_at(op: FlyKitesOperator, xy, nav, after_s: float):
    """One operator step ``after_s`` later, standing at ``xy``, with navigation status ``nav``."""
    from types import SimpleNamespace
    obs = SimpleNamespace(time_s=op.now + after_s, pose=SimpleNamespace(xy=xy), inbox=[],
                          nav=nav, neighbours=frozenset())
    return op.step(obs)


def test_a_walk_under_way_goes_on_when_a_told_walk_is_dropped_for_a_chain():
    """An emporium run: the drop set the target to the place mid-walk while
    the operator walked on, so it looked as walking for ever and the desk
    never started T_k."""
    from flykites.agents.task_record import TaskRecord
    op = _announced_in_mid_walk()
    assert op._announced is not None
    op.desk.tasks[7] = TaskRecord(7, (20.0, 1.0), "robot_2", 1.0, 30.0, status="assigned")
    op._drop_announcement_for_chains()
    assert op.target == (8.0, 1.0) and op.state.target == (8.0, 1.0)


def test_a_walk_announced_in_mid_walk_tells_where_the_operator_will_wait():
    """Until its echo an announced walk does not begin, so the operator
    waits where the walk under way ends: that is the point it tells (robots
    that miss it at the new target look there).  It used to tell where it
    was when it announced: an emporium run (operator_step_m 24) announced
    5.3 m short of its walk's end, and no robot found it for 4600 s."""
    from flykites.agents.interface import NavStatus
    op = _announced_in_mid_walk()
    told = op.state
    assert op._announced is not None and told.target == op._announced
    assert told.point == (8.0, 1.0) == op.target       # the walk's end, not (3, 1)
    # arrived, nobody echoed: it waits there, and what it tells still holds
    assert _step_at(op, (8.0, 1.0), NavStatus.SUCCEEDED, 5.0) == []
    assert op.target == (8.0, 1.0) and op.state == told


def test_an_operator_that_stopped_short_of_its_target_stands_where_it_stopped():
    from flykites.agents.interface import NavStatus
    op = operator_in_corridor(known_m=30.0)
    op.set_target((8.0, 1.0))
    op._walk()
    assert op.driver.goal is not None
    _step_at(op, (4.0, 1.0), NavStatus.FAILED, 5.0)
    assert op.driver.goal is None and op.target == (4.0, 1.0) and op.state.target == (4.0, 1.0)


def test_a_walk_announced_in_mid_walk_and_then_stopped_short_is_told_from_where_it_stopped():
    """The walk under way fails after the next walk was announced: the
    operator stands where it stopped and still tells the announced walk,
    so the state an echo confirms is the walk that then begins (it used
    to tell "standing here, going nowhere" while keeping the announcement,
    and the next echo started a walk that no robot knew of)."""
    from flykites.agents.interface import NavStatus
    op = _announced_in_mid_walk()
    told = op._announced
    assert told is not None and op.driver.goal is not None
    _step_at(op, (3.5, 1.0), NavStatus.FAILED, 1.0)
    assert op.target == (3.5, 1.0) and op.state.point == (3.5, 1.0) and op.state.target == told
    op.now += 1.0
    op._absorb("robot_1", _data_from(op, op.state))      # a robot echoes what we told
    actions = op._walk()
    assert actions and op.target == told and op.state.target == told


def test_a_walk_to_a_place_off_the_graph_goes_to_the_nearest_reachable_place():
    """A chain's place planned on the map may lie just off the operator's
    navigation graph (in a soak run, 1 m away in a wall's clearance); the
    operator holds the nearest place it can reach, not where it stood."""
    op = operator_in_corridor(known_m=30.0)
    wall = (10.0, 0.05)                 # inside the corridor's south wall
    assert op.driver.go(op.here, wall, op.now) is None
    op.set_target(wall)
    actions = op._walk()
    assert len(actions) == 1
    held = actions[0].goal
    assert 0.1 < np.hypot(held[0] - wall[0], held[1] - wall[1]) <= 2.0
    assert op.target == held and op.state.target == held and op.is_walking()
    assert any(e.kind == "operator_place_moved" for e in op.log.drain())


def test_a_chain_walk_off_the_graph_holds_a_place_that_sees_the_chain_top():
    """The nearest reachable place to a chain's place off the graph may not
    see the chain's top member (a soak run: 0.21 m off, behind a corner, and
    the chain never stood); the walk then holds the nearest place that does."""
    op = operator_in_corridor(known_m=30.0)
    op.knowledge.data[1:6, 110] = 100    # a stub wall 0.5 m high from the south wall, at x = 11 m
    op.knowledge.version += 1
    wall, top = (10.0, 0.05), (12.0, 0.4)
    linked, _ = op.desk.linked_on_map()
    nearest = op.driver.nearest_reachable(op.here, wall, op.now)
    assert nearest is not None and not linked(nearest, top)      # the old choice: no line of sight
    op.set_target(wall, link_to=top)
    actions = op._walk()
    assert len(actions) == 1
    held = actions[0].goal
    assert linked(held, top) and np.hypot(held[0] - wall[0], held[1] - wall[1]) <= 2.0
    assert op.target == held
    op.set_target(wall)                  # a walk of no chain keeps the nearest place
    assert op._walk()[0].goal == nearest


def test_a_walk_with_no_reachable_place_near_it_stands():
    op = operator_in_corridor(known_m=30.0)
    op.set_target((38.0, 1.0))          # unknown part of the corridor, 8 m beyond the map
    assert op._walk() == []
    assert op.target == op.here and not op.is_walking()

"""Ring changes of the transitions (III-C): after robots leave the spread ring
for a chain, or come back into a ring of two, every link of the new ring
keeps a meeting at both ends, so a decision can still travel along it."""

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import PlanEvent, RelayAssignment, RobotState
from flykites.agents.robot import FlyKitesRobot
from flykites.agents.task_record import TaskRecord
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2", "robot_3")
MEETING = (3.0, 1.0)


def corridor_operator(robots=ROBOTS) -> FlyKitesOperator:
    """The operator at (1, 1) in a 12 m x 2 m corridor, all known free, at 100 s."""
    setup = MissionSetup(grid_shape=(20, 120), resolution=0.1, origin=(0.0, 0.0), robots=tuple(robots),
                         start=(1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), script={})
    op.knowledge.data[:, :] = 0
    op.knowledge.data[[0, -1], :] = 100
    op.now = 100.0
    return op


def ring_of_two(op: FlyKitesOperator, mode_1: str = "spread") -> None:
    """robot_1 and robot_2 are the whole ring; their one meeting is at 200 s."""
    for name, other, mode in (("robot_1", "robot_2", mode_1), ("robot_2", "robot_1", "spread")):
        meet = (PlanEvent("meet", other, MEETING, 200.0),)
        op.states[name] = RobotState(name, (2.0, 1.0), op.now, mode, meet, other, other)
    op.desk.ring = ["robot_1", "robot_2"]


def robots_after_the_changes(op: FlyKitesOperator) -> "dict[str, FlyKitesRobot]":
    """Each robot as it stood in the operator's states, with the desk's ring change applied."""
    setup = op.setup
    out = {}
    for name in setup.robots:
        r = FlyKitesRobot(name, setup, Config())
        st = op.states.get(name)
        if st is not None:
            r.pred, r.succ, r.plan = st.pred, st.succ, list(st.plan)
        r.now = op.now
        if name in op.desk.ring_changes:
            r._apply_ring_change(op.desk.ring_changes[name])
        out[name] = r
    return out


def unmet_links(robots: "dict[str, FlyKitesRobot]", ring) -> "list[tuple[str, str]]":
    """Links a -> b of ``ring`` whose ends do not both hold a meeting with the other."""
    missing = []
    for k, a in enumerate(ring):
        b = ring[(k + 1) % len(ring)]
        assert robots[a].succ == b and robots[b].pred == a, (a, b, robots[a].succ, robots[b].pred)
        if robots[a]._event_with(b) is None or robots[b]._event_with(a) is None:
            missing.append((a, b))
    return missing


def test_a_robot_waiting_at_the_operator_joins_a_ring_of_two_and_every_link_keeps_its_meeting():
    """The messenger robot_1 brings robot_3 (waiting here) into the ring
    robot_1 <-> robot_2.  The meeting of the two was both links of the old
    ring; it stays the link robot_2 -> robot_1 of the new one (soak, cave 4:
    with it dropped, a relay never learnt its role from its predecessor)."""
    op = corridor_operator()
    ring_of_two(op, mode_1="messenger")
    op.states["robot_3"] = RobotState("robot_3", (1.0, 1.0), op.now, "spread", (), "", "")
    op.desk.waiting = ["robot_3"]
    op.desk.insert_waiting("robot_1")
    assert op.desk.ring == ["robot_1", "robot_3", "robot_2"]
    robots = robots_after_the_changes(op)
    assert unmet_links(robots, op.desk.ring) == []
    assert robots["robot_2"]._event_with("robot_1").time_s == 200.0


def test_a_relay_released_into_a_ring_of_two_leaves_every_link_with_its_meeting():
    """A chain ends; its relay robot_3 (anchor at the ring's meeting point)
    goes back into the ring robot_1 <-> robot_2 by eq. 8.  The meeting it
    joins (c_j*) stays the link between the two old members."""
    op = corridor_operator()
    ring_of_two(op)
    rec = TaskRecord(7, (10.0, 1.0), "robot_1", priority=1.0, duration_s=30.0)
    rec.roles = {"robot_3": RelayAssignment(7, "robot_3", MEETING, 1, ("robot_1", "robot_3"), 50.0)}
    op.desk.tasks[7] = rec
    changes = op.desk._reinsert(rec, ["robot_3"])
    assert changes and any(e.kind == "reinsertion" for e in op.log.drain())
    assert sorted(op.desk.ring) == sorted(ROBOTS)
    robots = robots_after_the_changes(op)
    assert unmet_links(robots, op.desk.ring) == []


def test_a_robot_whose_two_neighbours_both_leave_for_a_chain_is_linked_on_both_sides():
    """Ring 1-2-3-4-5; robot_2 and robot_4 leave (say a relay and the task
    robot of one chain).  robot_3 loses both neighbours: it must take
    robot_1 as predecessor and robot_5 as successor, with a meeting with
    each and none with a robot that left.  (Its two changes used to
    replace each other: it kept the leaving robot_2 as predecessor and
    its meeting with it.)"""
    names = tuple(f"robot_{i}" for i in range(1, 6))
    op = corridor_operator(names)
    ring = list(names)
    for k, name in enumerate(ring):
        pred, succ = ring[k - 1], ring[(k + 1) % len(ring)]
        # each pair meets once, at 150 + 10 k s on its link
        plan = (PlanEvent("meet", pred, (2.0, 1.0), 150.0 + 10.0 * ((k - 1) % 5)),
                PlanEvent("meet", succ, (2.0, 1.0), 150.0 + 10.0 * k))
        op.states[name] = RobotState(name, (2.0, 1.0), op.now, "spread", plan, pred, succ)
    op.desk.ring = list(ring)
    op.desk._repair_ring(["robot_2", "robot_4"], task_id=7)
    assert op.desk.ring == ["robot_1", "robot_3", "robot_5"]
    robots = robots_after_the_changes(op)
    assert unmet_links(robots, op.desk.ring) == []
    for name in op.desk.ring:
        assert {e.partner for e in robots[name].plan if e.kind == "meet"} <= set(op.desk.ring) - {name}, name


def test_a_second_ring_change_in_one_step_reaches_a_robot_that_applied_the_first():
    """A re-insertion and a new chain's ring repair in the same step both
    change robot_4: the re-inserted robot applies the first at once, and
    must still apply the second (equal stamps made it keep its successor
    robot_1, gone to the chain, for 960 s: cave, speed_spread 0.02)."""
    from flykites.agents.packets import RingChange
    names = ("robot_1", "robot_4", "robot_6")
    op = corridor_operator(names)
    first = RingChange("robot_4", op.now, pred="robot_6", succ="robot_1", drop_partner="*",
                       events=(PlanEvent("meet", "robot_1", MEETING, 150.0),), task_id=4)
    second = RingChange("robot_4", op.now, succ="robot_6", drop_partner="robot_1",
                        events=(PlanEvent("meet", "robot_6", MEETING, 160.0),), task_id=2)
    op.desk._change(first)
    robot = FlyKitesRobot("robot_4", op.setup, Config())
    robot.now = op.now
    robot._apply_ring_change(op.desk.ring_changes["robot_4"])    # heard at once, with its release
    assert robot.succ == "robot_1"
    op.desk._change(second)
    issued = op.desk.ring_changes["robot_4"]
    assert issued.stamp_s > first.stamp_s and issued.succ == "robot_6"
    robot._apply_ring_change(issued)                             # heard later, from a messenger
    assert robot.succ == "robot_6" and robot._event_with("robot_1") is None
    assert robot._event_with("robot_6") is not None


def split_ring(op: FlyKitesOperator) -> None:
    """The operator counts robot_1..robot_4 on the ring in the order 1, 3, 2,
    4, but the robots report two cycles of two: 1 <-> 2 and 3 <-> 4 (a
    re-insertion whose ring change has reached only some of them)."""
    for name, other in (("robot_1", "robot_2"), ("robot_2", "robot_1"), ("robot_3", "robot_4"), ("robot_4", "robot_3")):
        op.states[name] = RobotState(name, (2.0, 1.0), op.now, "spread", (), other, other)
    op.desk.ring = ["robot_1", "robot_3", "robot_2", "robot_4"]


def test_relays_follow_the_ring_the_robots_report_when_it_has_robots_enough():
    op = corridor_operator(("robot_1", "robot_2", "robot_3", "robot_4"))
    split_ring(op)
    assert op.desk._candidates("robot_1", 2, set()) == ["robot_1", "robot_2"]


def test_a_reported_ring_too_short_for_the_chain_gives_way_to_the_operators_ring():
    # The messenger is the task robot (excluded) and its reported cycle holds
    # one other robot; the chain needs two: before, no relay was assigned and
    # the task robot left without its decision (cave, seed 11).
    op = corridor_operator(("robot_1", "robot_2", "robot_3", "robot_4"))
    split_ring(op)
    assert op.desk._candidates("robot_1", 2, {"robot_1"}) == ["robot_3", "robot_2"]
    assert op.desk._candidates("robot_1", 3, set()) == ["robot_1", "robot_3", "robot_2"]
    # Not enough free robots on either ring: none.
    assert op.desk._candidates("robot_1", 4, {"robot_1"}) == []


def waiting_pair(op: FlyKitesOperator) -> None:
    """robot_1 and robot_2 stand at the operator with no meeting; the ring is empty."""
    for name in ("robot_1", "robot_2"):
        op.states[name] = RobotState(name, (1.0, 1.0), op.now, "spread", (), "", "")
    op.desk.ring = []
    op.desk.waiting = ["robot_1", "robot_2"]


def test_robots_waiting_at_the_operator_start_a_new_ring_while_the_map_has_a_frontier():
    op = corridor_operator()
    op.knowledge.data[1:-1, 60:] = -1      # the corridor's far half is still unknown
    waiting_pair(op)
    op.desk.insert_waiting("robot_2")
    assert sorted(op.desk.ring) == ["robot_1", "robot_2"]
    assert op.desk.waiting == []
    assert [e.kind for e in op.log.drain()].count("ring_restart") == 1


def test_robots_waiting_at_the_operator_stay_there_once_its_map_has_no_frontier():
    """A ring started with nothing to explore met at once, came back and
    was started again every few seconds (emporium seed 8: 92 ring changes
    after the map was complete)."""
    op = corridor_operator()
    waiting_pair(op)
    op.desk.insert_waiting("robot_2")
    assert op.desk.ring == []
    assert op.desk.waiting == ["robot_1", "robot_2"]
    assert op.desk.ring_changes == {}
    assert "ring_restart" not in [e.kind for e in op.log.drain()]


def test_a_robot_waiting_here_carries_a_walk_once_the_map_has_no_frontier():
    """The ring is one robot far away; robot_1 and robot_2 wait here.  With
    a frontier left the walk waits for that ring robot to come as the
    messenger; with none, no ring starts here again, so a waiting robot
    carries the walk (soak, cave 55: a flaky chain was re-planned 214 s
    later when nobody could)."""
    op = corridor_operator()
    waiting_pair(op)
    op.desk.ring = ["robot_3"]
    op.states["robot_3"] = RobotState("robot_3", (11.0, 1.0), op.now, "spread", (), "", "")
    assert op.desk._messenger_tells_ring("robot_1", set())
    assert op.desk._messenger_tells_ring("robot_3", set())      # on the ring
    op.knowledge.data[1:-1, 100:] = -1
    op.knowledge.version += 1
    assert not op.desk._messenger_tells_ring("robot_1", set())
    assert op.desk._messenger_tells_ring("robot_1", {"robot_3"})    # no ring robot is free to come

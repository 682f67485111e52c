"""The last robot left: when every other robot is lost, the survivor
explores alone (the operator's ring of one) instead of waiting beside the
operator for a partner that never comes."""

from flykites.sim.faults import FaultInjector, FaultSchedule, RobotDeath
from flykites.sim.mission import run_mission


def test_the_last_robot_explores_the_whole_map_alone(rooms_world):
    schedule = FaultSchedule([RobotDeath(1, 10.0), RobotDeath(2, 10.0)])   # robot_1 and robot_2
    result = run_mission(rooms_world, method="flykites", robots=3, seed=0, time_limit_s=1500.0,
                         on_step=FaultInjector(schedule))
    kinds = [(e.agent, e.kind) for e in result.trace.events]
    assert ("operator", "ring_of_one") in kinds
    assert result.metrics["operator_coverage"] >= 0.99
    assert result.metrics["operator_map_time_s"] is not None


def test_a_robot_back_first_from_a_chain_of_the_whole_fleet_is_not_alone():
    """The ring is empty because every robot served the chain that just
    ended; the others, heard of just now, come home next (willow_full soak
    seed 68 made the first one a ring of one)."""
    from flykites.agents.packets import RobotState
    from tests.test_task_desk_lost import ROBOTS, operator_at
    op = operator_at(500.0)
    for name in ROBOTS:
        op.states[name] = RobotState(name, (2.0, 2.0), 499.0, "spread", (), "", "")
    op.desk.ring, op.desk.waiting = [], ["robot_1"]
    op.desk.insert_waiting("robot_1")
    assert not [e for e in op.log.drain() if e.kind == "ring_of_one"]
    op.now = 500.0 + 4.0 * op.config.return_latency_s + 1.0      # the others unheard of for 4 T_h
    op.states["robot_1"] = RobotState("robot_1", (2.0, 2.0), op.now, "spread", (), "", "")
    op.desk.insert_waiting("robot_1")
    assert [e.get("robot") for e in op.log.drain() if e.kind == "ring_of_one"] == ["robot_1"]
    assert op.desk.ring == ["robot_1"] and op.desk.ring_changes["robot_1"].pred == "robot_1"

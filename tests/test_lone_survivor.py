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

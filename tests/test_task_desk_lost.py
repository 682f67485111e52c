"""When the operator's task desk presumes a robot lost, and when it takes it back."""

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import RobotState, TaskNews
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2", "robot_3", "robot_4")


def operator_at(now_s: float) -> FlyKitesOperator:
    setup = MissionSetup(grid_shape=(50, 50), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS,
                         start=(1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), script={7: (1.0, 30.0)})
    op.now = now_s
    return op


def heard(op: FlyKitesOperator, name: str, stamp_s: float, pred: str, succ: str, mode: str = "spread") -> None:
    op.states[name] = RobotState(name, (2.0, 2.0), stamp_s, mode, (), pred, succ)


def test_a_silent_robot_is_lost_but_not_one_waiting_for_its_chain():
    op = operator_at(0.0)
    for k, name in enumerate(ROBOTS):
        heard(op, name, 0.0, ROBOTS[k - 1], ROBOTS[(k + 1) % 4])
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    horizon = 4.0 * op.config.return_latency_s
    op.now = 0.5 * horizon
    assert op.desk.lost_robots() == []
    op.now = 10.0 * horizon      # nobody heard of for 10 x 4 T_h
    lost = op.desk.lost_robots()
    assert "robot_1" in lost and "robot_3" in lost
    assert "robot_2" not in lost  # it asked for help and waits at p_k: silence is expected


def test_a_robot_dropped_as_lost_goes_back_into_the_ring_when_heard_again():
    op = operator_at(0.0)
    for k, name in enumerate(ROBOTS):
        heard(op, name, 0.0, ROBOTS[k - 1], ROBOTS[(k + 1) % 4])
    horizon = 4.0 * op.config.return_latency_s
    op.now = horizon + 10.0
    for name in ("robot_1", "robot_2", "robot_4"):
        heard(op, name, op.now, "", "")
    op.desk._replan_broken()
    assert op.desk.ring == ["robot_1", "robot_2", "robot_4"]
    op.now += 10.0
    op.desk._replan_broken()
    assert op.desk.ring == ["robot_1", "robot_2", "robot_4"]     # still silent: stays out
    heard(op, "robot_3", op.now, "robot_2", "robot_4")            # a messenger brings its news
    op.now += 10.0
    op.desk._replan_broken()
    assert op.desk.ring == ["robot_1", "robot_2", "robot_3", "robot_4"]
    assert any(e.kind == "ring_restored" and e.get("robot") == "robot_3" for e in op.log.drain())

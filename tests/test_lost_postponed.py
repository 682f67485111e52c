"""A postponed task given up for its robot presumed lost keeps its
postponement when it reopens."""

from flykites.agents.packets import RobotState, TaskNews
from tests.test_task_desk_lost import ROBOTS, operator_at


def _heard(op, name, stamp_s):
    op.states[name] = RobotState(name, (2.0, 2.0), stamp_s, "spread", (), "", "")


def _robot_2_silent():
    """An operator at 3 x 4 T_h that last heard of robot_2 at 0 s, of the others just now."""
    op = operator_at(0.0)
    for name in ROBOTS:
        _heard(op, name, 0.0)
    op.now = 3.0 * 4.0 * op.config.return_latency_s
    for name in ("robot_1", "robot_3", "robot_4"):
        _heard(op, name, op.now)
    return op


def test_a_reopened_task_keeps_the_operators_postponement():
    """The operator put task 7 off by 1e7 s; its robot fell silent, so the
    task was given up before its confirmation, and reopened when the robot
    was heard of again.  Reopening used to reset the confirmation to now +
    T2, dropping the postponement (the cave, task 5: confirmed 10 s after it
    reopened); the later of the two is kept."""
    op = _robot_2_silent()
    delay = 1e7
    op.desk.postponed[7] = delay
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=5.0))
    rec = op.desk.tasks[7]
    due = rec.received_s + op.config.operator_interaction_s + delay
    assert rec.confirm_due_s == due
    op.desk._replan_broken()
    assert rec.status == "unservable" and rec.confirmed_s < 0.0      # given up while only received
    _heard(op, "robot_2", op.now + 1.0)
    op.now += 2.0
    op.desk._replan_broken()
    assert rec.status == "received" and rec.confirm_due_s == due     # reopened, still put off
    op.now += 10.0 * op.config.operator_interaction_s
    op.desk.tick()
    assert rec.status == "received"


def test_a_reopened_task_without_a_postponement_waits_t2_from_now():
    op = _robot_2_silent()
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=5.0))
    rec = op.desk.tasks[7]
    op.desk._replan_broken()
    assert rec.status == "unservable"
    _heard(op, "robot_2", op.now + 1.0)
    op.now += 2.0
    op.desk._replan_broken()
    assert rec.status == "received" and rec.confirm_due_s == op.now + op.config.operator_interaction_s

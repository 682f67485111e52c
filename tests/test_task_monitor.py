"""Def. 2 checked from the true state (flykites.sim.task_monitor): the task
robot must stand at p_k while a chain of links joins it to the operator."""

from typing import Dict, Tuple

from flykites.agents.interface import OPERATOR
from flykites.config import Config
from flykites.sim.task_monitor import AT_TASK_M, TaskMonitor
from flykites.world.tasks import TaskSpec

TASK = TaskSpec(7, (5.0, 5.0), 1.0, 10.0)
CHAIN = {("robot_1", "robot_2"), (OPERATOR, "robot_2")}   # robot_1 - robot_2 - operator, linked


def _positions(task_robot: Tuple[float, float]) -> Dict[str, Tuple[float, float]]:
    return {"robot_1": task_robot, "robot_2": (3.0, 5.0), OPERATOR: (1.0, 5.0)}


def test_a_linked_chain_with_the_task_robot_away_from_the_task_is_not_accomplishing():
    """The chain is linked the whole time, but robot_1 stands 2 m from p_k:
    no hold starts and the task is never done; at p_k it is done T_k later."""
    monitor = TaskMonitor([TASK], None, Config())
    away = (TASK.location[0] + 2.0, TASK.location[1])
    assert 2.0 > AT_TASK_M
    for step in range(60):                                   # 30 s, three times T_k
        monitor.observe(step * 0.5, _positions(away), {7: "robot_1"}, CHAIN)
    truth = monitor.tasks[7]
    assert truth.robot == "robot_1" and truth.discovered_s == 0.0
    assert truth.hold_start_s is None and truth.completed_s is None and truth.breaks == 0
    near = (TASK.location[0] + 0.5 * AT_TASK_M, TASK.location[1])
    for step in range(60, 90):
        monitor.observe(step * 0.5, _positions(near), {7: "robot_1"}, CHAIN)
    assert truth.chain_ready_s == 30.0 and truth.completed_s == 40.0
    assert truth.chain == ("robot_1", "robot_2", OPERATOR)


def test_leaving_the_task_breaks_the_hold_and_restarts_the_clock():
    """Def. 2: T_k of unbroken service; the robot stepping off p_k for one
    observation is a break, and the T_k restart when it is back."""
    monitor = TaskMonitor([TASK], None, Config())
    away = (TASK.location[0] + 1.0, TASK.location[1])
    for step in range(40):
        here = away if step == 10 else TASK.location           # off p_k at t = 5 s only
        monitor.observe(step * 0.5, _positions(here), {7: "robot_1"}, CHAIN)
    truth = monitor.tasks[7]
    assert truth.breaks == 1
    assert truth.chain_ready_s == 5.5 and truth.completed_s == 15.5

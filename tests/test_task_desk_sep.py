"""sep's gate: when the operator takes exploration as over and starts serving."""

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.task_desk import SEP_QUIET_T_H, DeskOptions
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2", "robot_3", "robot_4")


def sep_operator() -> FlyKitesOperator:
    """An operator of sep whose map is a known 4 x 4 m room with a frontier
    on its open east side (unknown beyond x = 3 m)."""
    setup = MissionSetup(grid_shape=(40, 40), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS,
                         start=(1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), desk_options=DeskOptions(serve_after_exploration=True))
    op.knowledge.data[:, :30] = 0
    op.knowledge.version += 1
    return op


def test_sep_waits_while_its_map_grows_and_serves_once_it_stays_quiet():
    op = sep_operator()
    desk = op.desk
    quiet_s = SEP_QUIET_T_H * op.config.return_latency_s
    assert op.knowledge.frontiers(0.0)            # a reachable frontier: not explored
    op.now = 10.0
    assert not desk._exploration_over("robot_1")
    # The map grows with every delivery: exploration goes on, however long.
    for k in range(1, 8):
        op.now = 10.0 + k * quiet_s / 2
        op.knowledge.data[0, k] = 100
        op.knowledge.version += 1
        assert not desk._exploration_over(ROBOTS[k % 4])
    grew_s = op.now
    # Quiet for long enough, but only one robot brought data: not yet.
    op.now = grew_s + quiet_s + 1.0
    assert not desk._exploration_over("robot_1")
    # A second robot (half the fleet) brings nothing new either: over, and it stays over.
    assert desk._exploration_over("robot_2")
    assert [e.kind for e in op.log.drain() if e.kind == "exploration_over"] == ["exploration_over"]
    op.knowledge.data[0, 20] = 100
    op.knowledge.version += 1
    assert desk._exploration_over("robot_3")


def test_sep_serves_at_once_when_no_reachable_frontier_is_left():
    op = sep_operator()
    op.knowledge.data[:] = 100
    op.knowledge.data[1:39, 1:39] = 0             # a closed, fully known room
    op.knowledge.version += 1
    op.now = 5.0
    assert op.desk._exploration_over("robot_1")

"""The operator's choice (config walk_when_sooner, not in the paper) between a
relay chain and walking to the task robot itself: it walks only when it would
link the robot sooner than the chain would stand (or, with walk_margin_s, at
most that much later)."""

import dataclasses

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import PlanEvent, RobotState, TaskNews
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2", "robot_3")
TASK = (10.0, 1.0)


def desk_with_task(walk_when_sooner: bool = True, relay_learns_s: float = 300.0, relay_here: bool = False,
                   walk_margin_s: float = 0.0):
    """A 12 m x 2 m corridor, all known free; the operator at (1, 1), task 7
    of robot_2 at (10, 1), 9 m away: one relay (robot_3) is needed.  robot_3
    learns its role at the operator now (``relay_here``) or at its next
    meeting with its ring predecessor robot_1, ``relay_learns_s`` ahead."""
    setup = MissionSetup(grid_shape=(20, 120), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS,
                         start=(1.0, 1.0))
    config = dataclasses.replace(Config(), walk_when_sooner=walk_when_sooner, walk_margin_s=walk_margin_s)
    op = FlyKitesOperator(setup, config, script={7: (1.0, 30.0)})
    op.knowledge.data[:, :] = 0
    op.knowledge.data[[0, -1], :] = 100
    op.now = 100.0
    op.desk.on_news(TaskNews(7, TASK, "robot_2", 1.0, "discovered", stamp_s=0.0))
    meet = PlanEvent("meet", "robot_1", (2.0, 1.0), op.now + relay_learns_s)
    op.states["robot_3"] = RobotState("robot_3", (2.0, 1.0), op.now, "spread", (meet,), "robot_1", "robot_2")
    op.contacts_now = {"robot_3"} if relay_here else set()
    rec = op.desk.tasks[7]
    topo = op.desk._topology(rec, fresh_map=True)
    roles = op.desk._assign_roles(rec, ["robot_3"], topo.anchors)
    return op, rec, topo, roles


def choice(op, rec, topo, roles, standing=False):
    return op.desk._walk_if_sooner(rec, "robot_3", roles, ["robot_3"], topo, None, standing, set())


def test_the_operator_walks_when_the_relay_would_learn_its_role_late():
    op, rec, topo, roles = desk_with_task(relay_learns_s=300.0)
    assert topo.n_relays == 1 and list(roles) == ["robot_3"]
    walk = choice(op, rec, topo, roles)
    assert walk is not None
    target, walked = walk
    assert walked.n_relays == 0 and target == walked.operator
    assert abs(target[0] - TASK[0]) <= op.config.link_range_m and target[0] > 1.0
    events = [e for e in op.log.drain() if e.kind == "walk_instead_of_chain"]
    assert len(events) == 1
    assert events[0].get("walk_s") < events[0].get("chain_s")
    assert events[0].get("chain_s") >= 300.0


def test_the_chain_stays_when_the_relay_is_here_and_drives_there_first():
    # robot_3 at the operator drives ~3 m at 0.6 m/s; the operator would walk ~4 m at 0.3 m/s.
    op, rec, topo, roles = desk_with_task(relay_here=True)
    assert choice(op, rec, topo, roles) is None


def test_a_margin_lets_the_operator_walk_when_the_chain_would_stand_a_little_sooner():
    # As above the chain stands first (the relay drives ~3 m, the operator walks ~4 m at half the
    # speed), but by less than 60 s: with walk_margin_s 60 the operator walks, with 5 s it does not.
    op, rec, topo, roles = desk_with_task(relay_here=True, walk_margin_s=60.0)
    walk = choice(op, rec, topo, roles)
    assert walk is not None and walk[1].n_relays == 0
    event = next(e for e in op.log.drain() if e.kind == "walk_instead_of_chain")
    assert event.get("chain_s") < event.get("walk_s") < event.get("chain_s") + 60.0
    op, rec, topo, roles = desk_with_task(relay_here=True, walk_margin_s=5.0)
    assert choice(op, rec, topo, roles) is None


def test_no_walk_when_switched_off_or_while_another_chain_stands():
    op, rec, topo, roles = desk_with_task(walk_when_sooner=False, walk_margin_s=600.0)
    assert choice(op, rec, topo, roles) is None
    op, rec, topo, roles = desk_with_task()
    assert choice(op, rec, topo, roles, standing=True) is None
    assert choice(op, rec, topo, {}) is None        # no relay needed: nothing to choose


"""The operator's view of a standing chain: holes in its heartbeat, and the
re-plan with short links that a flaky chain gets."""

import math

from flykites.agents.interface import MissionSetup
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import RelayAssignment, TaskNews
from flykites.agents.task_desk import TIGHT_LINK_MARGIN
from flykites.agents.task_record import NOTICE_S, TaskRecord
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2", "robot_3")


def standing_chain() -> "tuple[FlyKitesOperator, TaskRecord]":
    setup = MissionSetup(grid_shape=(50, 120), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS,
                         start=(1.0, 1.0))
    op = FlyKitesOperator(setup, Config(), script={7: (1.0, 30.0)})
    op.now = 100.0
    op.desk.on_news(TaskNews(7, (9.0, 1.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    rec = op.desk.tasks[7]
    chain = ("robot_2", "robot_3")
    # 8 m from the operator: one relay at 95 % of the 5 m range suffices.
    rec.roles = {"robot_2": RelayAssignment(7, "robot_2", (9.0, 1.0), 0, chain, 90.0),
                 "robot_3": RelayAssignment(7, "robot_3", (4.3, 1.0), 1, chain, 90.0)}
    rec.chain = chain
    rec.status = "assigned"
    rec.confirmed_s = 95.0
    return op, rec


def ping_steps(op: FlyKitesOperator, origins) -> None:
    """The operator receives one ping per step, sent two hops earlier at each origin."""
    dt = op.config.dt_s
    for origin in origins:
        op.now = origin + 2 * dt
        op.desk.on_ping(7, origin)


def test_a_hole_in_the_heartbeat_restarts_the_count_and_asks_for_short_links():
    op, rec = standing_chain()
    dt = op.config.dt_s
    ping_steps(op, [100.0 + k * dt for k in range(20)])
    assert rec.status == "active" and rec.ping_since == 101.0 and not rec.tighten
    ping_steps(op, [111.0 + k * dt for k in range(4)])    # origin 110.0 was lost on some link
    assert rec.ping_gaps == 1 and rec.tighten
    assert rec.ping_since == 112.0                      # T_k counts again from the first ping after the hole
    assert any(e.kind == "task_chain_flaky" for e in op.log.drain())


def test_after_the_re_plan_a_lost_packet_is_tolerated():
    op, rec = standing_chain()
    rec.link_margin = TIGHT_LINK_MARGIN
    dt = op.config.dt_s
    ping_steps(op, [100.0 + k * dt for k in range(20)] + [111.0 + k * dt for k in range(4)])
    assert rec.ping_gaps == 1 and not rec.tighten
    assert rec.ping_since == 101.0                      # a single lost ping does not restart T_k


def test_a_silent_chain_breaks_and_is_re_planned_on_the_spot_when_the_walk_is_short():
    op, rec = standing_chain()
    dt = op.config.dt_s
    ping_steps(op, [100.0 + k * dt for k in range(4)])
    op.now += 2.0                                       # no ping for 2 s > PING_TIMEOUT_S
    op.knowledge.data[:, :] = 0                         # all known free: every short link has line of sight
    op.desk.tick()
    assert rec.ping_since is None and rec.status == "assigned"
    events = [e for e in op.log.drain() if e.kind == "task_chain_tightened"]
    assert len(events) == 1 and rec.link_margin == TIGHT_LINK_MARGIN and not rec.tighten
    anchors = [tuple(a) for a in events[0].get("anchors")]
    for a, b in zip(anchors, anchors[1:]):
        assert math.dist(a, b) <= TIGHT_LINK_MARGIN * op.config.link_range_m + 1e-9
    # The same robots serve, on new anchors, stamped now, sent down the chain.
    assert rec.chain == ("robot_2", "robot_3")
    assert rec.roles["robot_3"].stamp_s == op.now and rec.roles["robot_3"].anchor == anchors[1]
    # Links of 3.5 m need two relays for 8 m: the operator walks one link
    # toward the task (still in link of where it stood), so one relay suffices.
    assert len(anchors) == 3 and events[0].get("operator_moves")
    assert math.dist(op.target, (1.0, 1.0)) <= op.config.link_range_m and op.target[0] > 1.0
    assert op.target == anchors[-1]
    notices = op.desk.pending_notices()
    assert notices and notices[0][0] == "robot_3" and notices[0][1].status == "replan"
    assert {ra.robot for ra in notices[0][1].relays} == {"robot_2", "robot_3"}


def other_chain(op: FlyKitesOperator, top: "tuple[float, float]") -> TaskRecord:
    """A second chain, assigned, whose last relay stands at ``top``."""
    op.desk.on_news(TaskNews(8, (0.5, 4.5), "robot_1", 1.0, "discovered", stamp_s=0.0))
    other = op.desk.tasks[8]
    other.status, other.chain, other.anchors = "assigned", ("robot_1",), [top]
    return other


def test_a_walk_to_tighten_a_chain_keeps_another_chain_linked():
    for top, walks in (((2.0, 2.5), True), ((8.0, 4.5), False)):
        op, rec = standing_chain()
        other_chain(op, top)
        dt = op.config.dt_s
        ping_steps(op, [100.0 + k * dt for k in range(4)])
        op.now += 2.0
        op.knowledge.data[:, :] = 0
        op.desk.tick()
        tightened = [e for e in op.log.drain() if e.kind == "task_chain_tightened"]
        # (2.0, 2.5) stays in link of the new place (about (2.3, 1.0)); (8.0, 4.5) would not
        assert bool(tightened) == walks, top
        assert rec.tighten != walks


def test_direct_transition_walks_the_operator_when_the_released_robots_are_too_few():
    # robot_2: the next task's robot is released from the old chain too;
    # robot_1: it is out in the ring (it holds at p_k, the chain comes to it).
    for task_robot, released in (("robot_2", {"robot_2", "robot_3"}), ("robot_1", {"robot_3"})):
        op, rec = standing_chain()
        op.knowledge.data[:, :] = 0
        op.desk.busy.update({"robot_2": 7, "robot_3": 7})
        if task_robot == "robot_1":
            op.desk.busy["robot_2"] = 9         # robot_2 went on to another role: robot_3 alone is released
        rec.status = "active"
        # The next task, 11 m away: two relays from here, one released robot
        # besides its task robot.
        op.desk.on_news(TaskNews(8, (11.5, 4.0), task_robot, 1.0, "discovered", stamp_s=0.0))
        nxt = op.desk.tasks[8]
        nxt.status = "confirmed"
        op.desk._finish(rec, "done")
        assert nxt.status == "assigned" and nxt.chain == (task_robot, "robot_3")
        # It walks once the notice with the new roles has gone down the old chain.
        assert op.target == (1.0, 1.0) and nxt.walk_due_s == op.now + NOTICE_S
        op.now += NOTICE_S
        op.desk.tick()
        assert op.target != (1.0, 1.0) and nxt.op_target == op.target and nxt.op_from == (1.0, 1.0)
        assert math.dist(op.target, nxt.anchors[-1]) <= op.config.link_range_m
        # The notice carries the roles of the released robots down the old chain.
        assert {ra.robot for ra in rec.notice.relays} == released
        assert any(e.kind == "direct_transition" for e in op.log.drain())


def test_direct_transition_does_not_walk_away_from_another_standing_chain():
    op, rec = standing_chain()
    op.knowledge.data[:, :] = 0
    op.desk.busy.update({"robot_2": 7, "robot_3": 7})
    rec.status = "active"
    # Task 9's chain (its robot beside the operator) stands too.
    op.desk.on_news(TaskNews(9, (2.0, 2.0), "robot_1", 1.0, "discovered", stamp_s=0.0))
    other = op.desk.tasks[9]
    other.status, other.chain = "active", ("robot_1",)
    op.desk.busy["robot_1"] = 9
    op.desk.on_news(TaskNews(8, (11.5, 4.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    nxt = op.desk.tasks[8]
    nxt.status = "confirmed"
    op.desk._finish(rec, "done")
    # The released robots are too few from here and walking would break task 9's chain.
    assert nxt.status == "confirmed" and op.target == (1.0, 1.0) and not rec.notice.relays


def test_a_tightening_walk_needs_no_messenger_when_no_ring_robot_can_come():
    """A walk out of link of the operator's place waits for a ring messenger
    to take the new place along; a ring whose only robot holds at its own
    task sends none (a soak run stalled 600 s waiting for one)."""
    for holds in (True, False):
        op, rec = standing_chain()
        op.knowledge.data[:, :] = 0
        # No relay, the task 10.5 m away: the operator walks until it links
        # the task robot, out of link of where it stands.
        rec.point, rec.chain = (11.5, 1.0), ("robot_2",)
        rec.roles = {"robot_2": rec.roles["robot_2"]}
        rec.status, rec.tighten = "active", True
        op.desk.ring = ["robot_1"]
        if holds:
            op.desk.on_news(TaskNews(8, (0.5, 4.5), "robot_1", 1.0, "discovered", stamp_s=0.0))
            op.desk.tasks[8].status = "confirmed"
        op.desk.tighten_chains(None)
        walked = [e for e in op.log.drain() if e.kind == "task_chain_tightened"]
        assert bool(walked) == holds and rec.tighten != holds
        assert (op.target != (1.0, 1.0)) == holds
        if holds:
            assert math.dist(op.target, (1.0, 1.0)) > op.config.link_range_m


def test_a_chain_planned_while_the_operator_walks_ends_where_it_will_stand():
    op, rec = standing_chain()
    op.knowledge.data[:, :] = 0
    op.target = (4.0, 1.0)                 # walking toward the fleet (the fleet was told)
    topo = op.desk._topology(rec, fresh_map=True, origin=op.target)
    assert math.dist(topo.operator, op.target) < 0.2
    assert math.dist(topo.anchors[-1] if topo.anchors else rec.point, op.target) <= op.config.link_range_m


def test_t_k_starts_only_once_the_operator_stands_where_the_chain_was_planned_for():
    """On its way there its link to the top relay comes and goes at the range
    limit: a soak run counted from such a ping and ended the task 3 s before
    the true chain had stood for T_k."""
    op, rec = standing_chain()
    dt = op.config.dt_s
    op.target = (2.0, 1.0)                              # still walking there
    ping_steps(op, [100.0 + k * dt for k in range(6)])
    assert rec.status == "assigned" and rec.ping_since is None
    op.here = op.target                                  # arrived
    ping_steps(op, [103.0 + k * dt for k in range(4)])
    assert rec.status == "active" and rec.ping_since == 104.0

"""When the operator's task desk presumes a robot lost, and when it takes it back."""

from types import SimpleNamespace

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
    assert op.desk.confirm_task(7, 30.0)
    horizon = 4.0 * op.config.return_latency_s
    op.now = 0.5 * horizon
    assert op.desk.lost_robots() == []
    op.now = 10.0 * horizon      # nobody heard of for 10 x 4 T_h
    lost = op.desk.lost_robots()
    assert "robot_1" in lost and "robot_3" in lost
    assert "robot_2" not in lost  # it asked for help and waits at p_k: silence is expected


def task_of_a_silent_robot():
    """Task 7 of robot_2 reaches the operator at 3 x 4 T_h; robot_2 was last
    heard of at 0 s, the others just now.  Returns the operator and 4 T_h."""
    op = operator_at(0.0)
    for k, name in enumerate(ROBOTS):
        heard(op, name, 0.0, ROBOTS[k - 1], ROBOTS[(k + 1) % 4])
    horizon = 4.0 * op.config.return_latency_s
    op.now = 3.0 * horizon
    for name in ("robot_1", "robot_3", "robot_4"):
        heard(op, name, op.now, "", "")
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=5.0))
    return op, horizon


def test_a_task_robot_already_silent_when_its_task_was_confirmed_is_lost():
    """A live i_k explores until the confirmation reaches it, so its silence
    before the confirmation is no wait at p_k (soak, cave_fingers 12: the
    chain of a robot dead for 1900 s held two relays for 16 T_h)."""
    op, horizon = task_of_a_silent_robot()
    assert "robot_2" in op.desk.lost_robots()        # received, not yet confirmed, silent for 3 x 4 T_h
    assert op.desk.confirm_task(7, 30.0)
    assert "robot_2" in op.desk.lost_robots()        # and so it was when confirmed
    op.desk._replan_broken()
    assert op.desk.tasks[7].status == "unservable" and "lost" in op.desk.tasks[7].reason
    heard(op, "robot_2", op.now + 1.0, "", "", mode="spread")   # it was only out of reach
    op.now += 2.0
    op.desk._replan_broken()
    assert op.desk.tasks[7].status == "confirmed"    # reopened, confirmed as before
    assert "robot_2" not in op.desk.lost_robots()    # heard since: it may wait at p_k from now on
    op.now += 10.0 * horizon
    assert "robot_2" not in op.desk.lost_robots()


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


def test_a_task_given_up_for_its_lost_robot_reopens_when_the_robot_is_heard_of():
    from flykites.agents.packets import RelayAssignment
    from flykites.sim.task_monitor import TaskMonitor
    from flykites.world.tasks import TaskSpec
    op = operator_at(0.0)
    for k, name in enumerate(ROBOTS):
        heard(op, name, 0.0, ROBOTS[k - 1], ROBOTS[(k + 1) % 4])
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    assert op.desk.confirm_task(7, 30.0)
    rec = op.desk.tasks[7]
    rec.status, rec.chain = "assigned", ("robot_2", "robot_3")
    rec.roles = {"robot_2": RelayAssignment(7, "robot_2", (3.0, 3.0), 0, rec.chain, 0.0)}
    op.desk.busy.update({"robot_2": 7, "robot_3": 7})
    op.now = 15.0 * op.config.return_latency_s
    op.desk._replan_broken()
    assert rec.status == "assigned"                    # a transition may take long
    op.now = 20.0 * op.config.return_latency_s        # silent past the chain's limit (16 T_h)
    op.desk._replan_broken()
    assert rec.status == "unservable" and op.desk.unservable_reason(7).startswith("the task robot robot_2")
    assert not op.desk.busy                            # its chain is free for other tasks
    engine = SimpleNamespace(agents={"operator": op})
    monitor = TaskMonitor([TaskSpec(7, (3.0, 3.0), 1.0, 30.0)], None, op.config)
    assert monitor.all_finished(engine)                # the mission could end without it ...
    op.now += 30.0
    heard(op, "robot_2", op.now, "robot_1", "robot_3")   # ... but robot_2 was only out of reach
    op.desk._replan_broken()
    assert rec.status == "confirmed" and op.desk.unservable_reason(7) is None
    assert any(e.kind == "task_reopened" for e in op.log.drain())
    assert not monitor.all_finished(engine) and 7 not in monitor.unservable


def assigned_by_commit(op: FlyKitesOperator, relay: str) -> None:
    """Task 7 (i_k robot_2) assigned now with ``relay`` as its one relay, through the desk's own commit."""
    from flykites.agents.packets import RelayAssignment
    rec = op.desk.tasks[7]
    roles = {relay: RelayAssignment(7, relay, (2.5, 2.5), 1)}
    op.desk._commit(rec, roles, SimpleNamespace(anchors=[(2.5, 2.5)], n_relays=1, operator=(1.0, 1.0)), None)


def chain_assigned_at_10s():
    """Four robots heard of at t = 0; task 7 of robot_2 assigned at t = 10 s with robot_3 as its relay."""
    op = operator_at(0.0)
    for k, name in enumerate(ROBOTS):
        heard(op, name, 0.0, ROBOTS[k - 1], ROBOTS[(k + 1) % 4])
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    assert op.desk.confirm_task(7, 30.0)      # a chain is assigned only to a confirmed task
    op.now = 10.0
    assigned_by_commit(op, "robot_3")
    return op, op.desk.tasks[7]


def test_a_dead_task_robot_is_presumed_lost_although_its_chain_is_planned_again_and_again():
    """Relays that give up at their anchors get the task re-planned (new role
    stamps); the wait for the silent i_k still runs from the first chain."""
    op, rec = chain_assigned_at_10s()
    t_h = op.config.return_latency_s
    heard(op, "robot_2", 20.0, "robot_1", "robot_3", mode="task")   # alive at p_k, then it died
    for k, relay in enumerate(("robot_4", "robot_1")):
        op.now = 10.0 + (k + 1) * 7.0 * t_h               # a relay came home, the chain is planned again
        heard(op, relay, op.now, "", "")
        assigned_by_commit(op, relay)
        assert rec.robot_wait_s == 10.0
        op.desk._replan_broken()
        assert rec.status == "assigned"
    op.now = 20.0 + 16.0 * t_h - 1.0                  # 16 T_h since it was last heard of: not yet
    op.desk._replan_broken()
    assert rec.status == "assigned"
    op.now = 20.0 + 16.0 * t_h + 1.0
    op.desk._replan_broken()
    assert rec.status == "unservable" and "robot_2" in rec.reason
    # Heard of again (it was only out of reach): the next chain starts a new wait.
    heard(op, "robot_2", op.now + 1.0, "robot_1", "robot_3")
    op.now += 2.0
    op.desk._replan_broken()
    assert rec.status == "confirmed"
    assigned_by_commit(op, "robot_3")
    assert rec.robot_wait_s == op.now


def test_a_relay_lost_in_an_assigned_chain_restarts_the_wait_of_the_task_robot():
    """i_k holds at p_k behind a dead relay, so nobody hears of it.  A soak run
    once re-planned the chain for the lost relay and gave the task up as
    "task robot lost" nine seconds later, while i_k was alive at p_k."""
    op, rec = chain_assigned_at_10s()              # i_k robot_2, relay robot_3 (it dies)
    t_h = op.config.return_latency_s
    heard(op, "robot_2", 20.0, "robot_1", "robot_3", mode="task")   # at p_k, then out of reach
    for name in ("robot_1", "robot_4"):
        heard(op, name, 10.0 + 16.0 * t_h, "", "")
    op.now = 10.0 + 16.0 * t_h + 1.0               # robot_3 silent since its role: lost
    op.desk._replan_broken()
    assert rec.status == "confirmed" and "robot_3" in op.desk.lost_robots()
    assigned_by_commit(op, "robot_4")
    assert rec.robot_wait_s == op.now
    assert rec.roles["robot_2"].wait_since_s == op.now     # the robot gets the operator's clock
    op.now += 60.0                                  # past i_k's first limit: it still waits
    op.desk._replan_broken()
    assert rec.status == "assigned" and "robot_2" not in op.desk.lost_robots()
    op.now = rec.robot_wait_s + 16.0 * t_h + 1.0  # and a dead one is still found in the end
    heard(op, "robot_4", op.now, "", "", mode="relay")
    op.desk._replan_broken()
    assert rec.status == "unservable" and "robot_2" in rec.reason


def test_a_task_robot_back_after_its_wait_gets_its_task_planned_again():
    from flykites.agents.relay_role import TASK_ROBOT_GIVE_UP_T_H
    op, rec = chain_assigned_at_10s()
    t_h = op.config.return_latency_s
    op.now = 10.0 + 0.5 * TASK_ROBOT_GIVE_UP_T_H * t_h
    heard(op, "robot_2", op.now, "robot_1", "robot_3")   # at the operator before it took its role
    op.desk.member_back("robot_2")
    assert rec.status == "assigned"
    op.now = 10.0 + TASK_ROBOT_GIVE_UP_T_H * t_h + 30.0
    heard(op, "robot_2", op.now, "robot_1", "robot_3")   # it waited at p_k in vain and came home
    op.desk.member_back("robot_2")
    assert rec.status == "confirmed" and not op.desk.busy
    assert any(e.kind == "task_replanned" and e.get("gave_up") == ["robot_2"] for e in op.log.drain())


def walked_for_chain(status: str = "assigned"):
    """An operator that walked at t = 100 s from (1, 1) toward (4, 2) for task 7's chain."""
    op = operator_at(0.0)
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    rec = op.desk.tasks[7]
    rec.status, rec.assigned_s = status, 100.0
    rec.op_from, rec.op_target, rec.walk_s = (1.0, 1.0), (4.0, 2.0), 100.0
    op.target = (4.0, 2.0)
    if status == "assigned":
        rec.chain = ("robot_2", "robot_3")
        op.desk.busy.update({"robot_2": 7, "robot_3": 7})
    return op, rec


def test_an_operator_nobody_reaches_after_walking_for_a_chain_walks_back():
    from flykites.agents.lost_robots import WALK_BACK_T_H
    op, rec = walked_for_chain()
    op.returns["robot_4"] = 90.0                       # the last robot that reached the operator
    op.now = 100.0 + 0.5 * WALK_BACK_T_H * op.config.return_latency_s
    op.desk._walk_back_if_unheard()
    assert rec.status == "assigned"                    # a transition may take a while
    op.now = 100.0 + 1.01 * WALK_BACK_T_H * op.config.return_latency_s
    op.desk._walk_back_if_unheard()
    assert rec.status == "confirmed" and op.target == (1.0, 1.0) and not op.desk.busy
    assert any(e.kind == "operator_walk_back" for e in op.log.drain())


def test_an_operator_left_alone_after_its_chain_was_planned_again_walks_back():
    # The chain it walked for was given up ("confirmed" again) and nobody
    # knows where the operator stands now: it still walks back.
    from flykites.agents.lost_robots import WALK_BACK_T_H
    op, rec = walked_for_chain("confirmed")
    op.returns["robot_4"] = 110.0                      # the messenger that took the decision
    op.now = 110.0 + 0.9 * WALK_BACK_T_H * op.config.return_latency_s
    op.desk._walk_back_if_unheard()
    assert rec.op_from == (1.0, 1.0)
    op.now = 110.0 + 1.01 * WALK_BACK_T_H * op.config.return_latency_s
    op.desk._walk_back_if_unheard()
    assert op.target == (1.0, 1.0) and rec.op_from is None and rec.status == "confirmed"


def test_an_operator_a_robot_reached_after_its_walk_stays_however_long_the_next_one_takes():
    from flykites.agents.lost_robots import WALK_BACK_T_H
    op, rec = walked_for_chain()
    op.returns["robot_4"] = 300.0                      # it knows the new place and spreads it
    op.now = 300.0 + 2.0 * WALK_BACK_T_H * op.config.return_latency_s
    op.desk._walk_back_if_unheard()
    assert rec.status == "assigned" and op.target == (4.0, 2.0) and rec.op_from is None


def test_the_walk_origin_clears_when_the_chain_is_up():
    op = operator_at(0.0)
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    rec = op.desk.tasks[7]
    rec.op_from = (1.0, 1.0)                # walked once already
    rec.status = "assigned"
    op.desk.on_ping(7, 0.0)
    assert rec.status == "active" and rec.op_from is None


def test_a_waiting_robot_the_ring_still_lists_is_not_inserted_twice():
    """Its news crossed a ring change: the desk still lists robot_3 on the
    ring while it waits at the operator with no meeting.  Inserting it after
    the messenger moves it there (a ring is one simple cycle)."""
    from flykites.agents.packets import PlanEvent
    op = operator_at(100.0)
    meet = (PlanEvent("meet", "robot_2", (2.0, 2.0), 200.0),)
    op.states["robot_1"] = RobotState("robot_1", (1.0, 1.0), 100.0, "messenger", meet, "robot_4", "robot_2")
    op.desk.ring = ["robot_1", "robot_2", "robot_3", "robot_4"]
    op.desk.waiting = ["robot_3"]
    op.desk.insert_waiting("robot_1")
    assert sorted(op.desk.ring) == sorted(ROBOTS) and len(op.desk.ring) == 4
    assert op.desk.ring[:2] == ["robot_1", "robot_3"] and op.desk.waiting == []


def holds_anchor(op: FlyKitesOperator, member: str, point, from_s: float, to_s: float, news=()) -> None:
    """``member`` reports itself in relay mode at ``point`` (its anchor, or
    not) every 30 s from ``from_s`` to ``to_s``; its data also carry each
    ``(name, point, age_s, mode)`` of ``news``: a state of ``name`` that much
    older (linked robots exchange data)."""
    t = from_s
    while t <= to_s:
        op.now = t
        op.states[member] = RobotState(member, point, t, "relay", (), "", "")
        for name, point, age_s, mode in news:
            op.states[name] = RobotState(name, point, t - age_s, mode, (), "", "")
        op.desk.tick()                  # t is a multiple of 10 s: the desk re-plans broken chains
        t += 30.0


def first_relay_holds(op: FlyKitesOperator, rec, from_s: float, to_s: float, task_robot_news_s=None) -> None:
    """robot_3 (the first relay, anchor (2.5, 2.5)) holds its anchor; with
    ``task_robot_news_s`` its data carry news of i_k that old."""
    news = () if task_robot_news_s is None else (("robot_2", (3.0, 3.0), task_robot_news_s, "task"),)
    holds_anchor(op, "robot_3", (2.5, 2.5), from_s, to_s, news)


def test_a_task_robot_gone_from_p_k_while_its_first_relay_holds_the_anchor_is_presumed_lost():
    """cave_fingers soak run 9: i_k died while its chain formed, and the
    relays held their anchors for 16 T_h."""
    from flykites.agents.lost_robots import TASK_ROBOT_ABSENT_T_H
    op, rec = chain_assigned_at_10s()
    absent_s = TASK_ROBOT_ABSENT_T_H * op.config.return_latency_s
    op.states["robot_2"] = RobotState("robot_2", (3.0, 3.0), 20.0, "task", (), "", "")   # at p_k, then it died
    first_relay_holds(op, rec, 40.0, 40.0 + absent_s - 30.0)
    assert rec.status == "assigned"
    first_relay_holds(op, rec, 40.0 + absent_s, 40.0 + absent_s)
    assert rec.status == "unservable" and "robot_2" in rec.reason
    assert not op.desk.busy


def test_the_anchor_hold_counts_from_the_first_state_at_the_anchor_the_desk_stepped_over():
    """The held-since clock starts at the step that first sees the relay at
    its anchor, not when a re-plan first asks (soak cave 25 changed with how
    often the desk asked)."""
    from flykites.agents.lost_robots import TASK_ROBOT_ABSENT_T_H
    op, rec = chain_assigned_at_10s()
    absent_s = TASK_ROBOT_ABSENT_T_H * op.config.return_latency_s
    op.states["robot_2"] = RobotState("robot_2", (3.0, 3.0), 20.0, "task", (), "", "")   # at p_k, then it died
    op.now = 41.0                   # a step with no re-plan (those run every 10 s)
    op.states["robot_3"] = RobotState("robot_3", (2.5, 2.5), 41.0, "relay", (), "", "")
    op.desk.tick()
    assert rec.held_from_s == {"robot_3": 41.0} and rec.status == "assigned"
    op.now = 41.0 + absent_s
    op.states["robot_3"] = RobotState("robot_3", (2.5, 2.5), op.now, "relay", (), "", "")
    op.desk._replan_broken()        # read before any step notes the newest state
    assert rec.status == "unservable" and "robot_2" in rec.reason


def test_the_anchor_hold_restarts_when_the_relay_leaves_its_anchor_between_reads():
    op, rec = chain_assigned_at_10s()
    for t, point in ((41.0, (2.5, 2.5)), (71.0, (6.0, 6.0)), (101.0, (2.5, 2.5))):
        op.now = t
        op.states["robot_3"] = RobotState("robot_3", point, t, "relay", (), "", "")
        op.desk._note_anchor_holds()
    assert rec.held_from_s == {"robot_3": 101.0}
    assert op.desk._anchor_held_s(rec, "robot_3") == 0.0


def test_a_task_robot_the_first_relay_hears_of_is_not_presumed_lost():
    op, rec = chain_assigned_at_10s()
    first_relay_holds(op, rec, 40.0, 40.0 + 20.0 * op.config.return_latency_s, task_robot_news_s=30.0)
    assert rec.status == "assigned"


def test_a_task_robot_last_heard_of_away_from_p_k_is_not_presumed_lost_by_its_first_relay():
    """Exploring, or on its way with its role (a soak run's i_k wandered for
    a way to p_k): it may still come, so it is waited for as before."""
    for mode in ("spread", "transition"):
        op, rec = chain_assigned_at_10s()
        op.states["robot_2"] = RobotState("robot_2", (3.0, 12.0), 20.0, mode, (), "robot_1", "robot_3")
        first_relay_holds(op, rec, 40.0, 40.0 + 10.0 * op.config.return_latency_s)
        assert rec.status == "assigned"


def test_a_robot_just_inserted_is_not_taken_off_the_ring_by_its_older_state():
    """Cave, seed 0, t = 247 s: the state robot_3 sent before our ring change
    reached it shows no meeting; taking it for a robot off the ring inserted
    it a second time behind the messenger, and the two split off the fleet
    as a two-robot ring."""
    from flykites.agents.packets import PlanEvent
    op = operator_at(100.0)
    for k, name in enumerate(("robot_1", "robot_2", "robot_4")):
        ring = ("robot_1", "robot_2", "robot_4")
        meet = (PlanEvent("meet", ring[(k + 1) % 3], (2.0, 2.0), 200.0),
                PlanEvent("meet", ring[k - 1], (2.0, 2.0), 260.0))
        op.states[name] = RobotState(name, (1.0, 1.0), 100.0, "spread", meet, ring[k - 1], ring[(k + 1) % 3])
    op.desk.ring = ["robot_1", "robot_2", "robot_4"]
    op.desk.waiting = ["robot_3"]
    op.states["robot_3"] = RobotState("robot_3", (1.0, 1.0), 99.5, "idle", (), "", "")
    op.desk.insert_waiting("robot_1")
    assert op.desk.ring == ["robot_1", "robot_3", "robot_2", "robot_4"]
    op.log.drain()
    op.now = 101.0
    op.states["robot_3"] = RobotState("robot_3", (1.0, 1.0), 100.5, "idle", (), "", "")   # sent before it heard us
    op._after_update("robot_3")
    assert op.desk.ring == ["robot_1", "robot_3", "robot_2", "robot_4"] and op.desk.waiting == []
    assert not any(e.kind in ("reinsertion", "ring_restart") for e in op.log.drain())
    # A state made well after the change is believed: the robot applied it
    # and lost those meetings since, so it waits to be inserted again (cave
    # soak run 31: blocking it until the meetings' time kept robots idle).
    op.now = 110.0
    op.states["robot_3"] = RobotState("robot_3", (1.0, 1.0), 109.5, "idle", (), "", "")
    op._after_update("robot_3")
    assert "robot_3" not in op.desk.ring and "robot_3" in op.desk.waiting


def test_a_task_given_up_before_its_confirmation_reopens_for_the_operator_to_confirm():
    """A task given up while only received used to come back "confirmed"
    without a confirmation time: the operator's confirmation was skipped,
    and the lost rule counted from now, so its robot, waiting at p_k, was
    presumed lost again."""
    op, horizon = task_of_a_silent_robot()
    op.desk._replan_broken()
    rec = op.desk.tasks[7]
    assert rec.status == "unservable" and rec.confirmed_s < 0.0     # given up while only received
    heard(op, "robot_2", op.now + 1.0, "", "", mode="spread")
    op.now += 2.0
    op.desk._replan_broken()
    assert rec.status == "received" and rec.confirm_due_s > op.now  # back on the operator's desk (T2)
    op.now = rec.confirm_due_s
    op.desk.tick()
    assert rec.status in ("confirmed", "assigned") and rec.confirmed_s == op.now
    op.now += 2.0 * horizon                                         # it waits at p_k, silent
    assert "robot_2" not in op.desk.lost_robots()


def test_a_task_given_up_on_late_news_reopens_on_later_late_news_but_not_on_stale_news():
    """op-dm, cave_fingers seed 1: the news of task 2 reached the operator
    400 s after its discovery, so robot_6 was presumed lost at once; news
    stamped after that but carried in late (by others) shows it was alive
    then, and reopens the task without waiting for robot_6 itself."""
    op, horizon = task_of_a_silent_robot()
    t_h = op.config.return_latency_s
    op.desk._replan_broken()
    rec = op.desk.tasks[7]
    lost_s = op.now
    assert rec.status == "unservable" and rec.robot_lost_s == lost_s
    heard(op, "robot_2", lost_s - 3.5 * t_h, "", "")        # newer, but older than any lost limit allows
    op.now += 5.0
    op.desk._replan_broken()
    assert rec.status == "unservable"                        # stale: a dead robot's news can be this old
    heard(op, "robot_2", lost_s - 2.0 * t_h, "", "")        # carried in late, but alive within 3 T_h of the loss
    op.now += 5.0
    op.desk._replan_broken()
    assert rec.status == "received"                          # reopened for the operator to confirm
    assert "robot_2" not in op.desk.lost_robots()


def test_news_newer_than_the_give_up_reopens_a_confirmed_task_however_late_it_arrives():
    """The window for late news adds to the old rule and takes nothing from
    it: a confirmed task reopens on news stamped after its give-up even if
    that news is older than 4 T_h when it arrives (a reopened confirmed task
    is not lost again: its rule counts from the confirmation)."""
    op, horizon = task_of_a_silent_robot()
    t_h = op.config.return_latency_s
    assert op.desk.confirm_task(7, 30.0)
    op.desk._replan_broken()
    rec = op.desk.tasks[7]
    lost_s = rec.robot_lost_s
    assert rec.status == "unservable" and lost_s is not None
    op.now = lost_s + 6.0 * t_h
    heard(op, "robot_2", lost_s + 10.0, "", "")        # stamped after the give-up, 5.8 T_h old now
    op.desk._replan_broken()
    assert rec.status == "confirmed" and "robot_2" not in op.desk.lost_robots()


def test_late_news_older_than_the_lost_limit_now_does_not_reopen_a_task_just_to_lose_it_again():
    op, horizon = task_of_a_silent_robot()
    t_h = op.config.return_latency_s
    op.desk._replan_broken()
    rec = op.desk.tasks[7]
    lost_s = rec.robot_lost_s
    op.now = lost_s + 2.0 * t_h
    heard(op, "robot_2", lost_s - 2.5 * t_h, "", "")    # within the window, but 4.5 T_h old now
    op.desk._replan_broken()
    assert rec.status == "unservable"
    assert not any(e.kind == "task_reopened" for e in op.log.drain())


def two_relay_chain_at_10s():
    """Task 7 of robot_2 assigned at t = 10 s with robot_3 (anchor (2.5, 2.5),
    index 1) and robot_4 (anchor (1.8, 1.8), index 2, next to the operator)."""
    from flykites.agents.packets import RelayAssignment
    op = operator_at(0.0)
    for k, name in enumerate(ROBOTS):
        heard(op, name, 0.0, ROBOTS[k - 1], ROBOTS[(k + 1) % 4])
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    assert op.desk.confirm_task(7, 30.0)
    op.now = 10.0
    rec = op.desk.tasks[7]
    roles = {"robot_3": RelayAssignment(7, "robot_3", (2.5, 2.5), 1),
             "robot_4": RelayAssignment(7, "robot_4", (1.8, 1.8), 2)}
    op.desk._commit(rec, roles, SimpleNamespace(anchors=[(2.5, 2.5), (1.8, 1.8)], n_relays=2,
                                                operator=(1.0, 1.0)), None)
    assert rec.chain == ("robot_2", "robot_3", "robot_4")
    return op, rec


def down_neighbour_holds(op: FlyKitesOperator, from_s: float, to_s: float, relay_news_s=None) -> None:
    """robot_4 holds its anchor (1.8, 1.8); with ``relay_news_s`` its data
    carry news of robot_3 that old, and of i_k (robot_2, at p_k) through
    robot_3, 30 s older still."""
    news = () if relay_news_s is None else (("robot_3", (2.5, 2.5), relay_news_s, "relay"),
                                            ("robot_2", (3.0, 3.0), relay_news_s + 30.0, "task"))
    holds_anchor(op, "robot_4", (1.8, 1.8), from_s, to_s, news)


def test_a_dead_relay_whose_down_neighbour_holds_its_anchor_is_presumed_lost_before_16_t_h():
    """Soak cave_fingers 48: a relay died while its chain formed, and the
    operator planned the task again only 16 T_h after its role."""
    from flykites.agents.lost_robots import RELAY_ABSENT_T_H
    op, rec = two_relay_chain_at_10s()
    t_h = op.config.return_latency_s
    absent_s = RELAY_ABSENT_T_H * t_h
    op.states["robot_3"] = RobotState("robot_3", (8.0, 8.0), 20.0, "transition", (), "", "")   # then it died
    op.states["robot_2"] = RobotState("robot_2", (3.0, 3.0), 20.0, "task", (), "", "")         # waits at p_k
    down_neighbour_holds(op, 40.0, 40.0 + absent_s - 30.0)
    assert rec.status == "assigned"                 # it may still be on its way
    down_neighbour_holds(op, 40.0 + absent_s, 40.0 + absent_s)
    assert rec.status == "confirmed" and "robot_3" in op.desk.lost_robots()
    assert "robot_3" not in op.desk.ring and op.now < 10.0 + 16.0 * t_h
    assert "robot_2" not in op.desk.lost_robots()   # i_k behind the dead relay is not lost with it


def test_a_relay_its_down_neighbour_hears_of_is_not_presumed_lost():
    op, rec = two_relay_chain_at_10s()
    down_neighbour_holds(op, 40.0, 40.0 + 12.0 * op.config.return_latency_s, relay_news_s=30.0)
    assert rec.status == "assigned"


def test_a_relay_whose_down_neighbour_is_not_at_its_anchor_waits_for_the_16_t_h_limit():
    op, rec = two_relay_chain_at_10s()
    t_h = op.config.return_latency_s
    # robot_4 heard of every 30 s until just before the 16 T_h limit, but away from its anchor
    holds_anchor(op, "robot_4", (5.0, 1.0), 40.0, 10.0 + 16.0 * t_h - 60.0)
    assert rec.status == "assigned" and "robot_3" not in op.desk.lost_robots()


def test_the_desk_looks_for_broken_chains_every_10_s_of_mission_time_whatever_the_step(monkeypatch):
    """ROS timers do not land on multiples of 0.5 s; a 0.75 s step hit the
    old every-10-s test (``int(now * 2) % 20 == 0``) in only 40 of 60 windows."""
    for step_s, offset_s in ((0.5, 0.0), (0.75, 0.0), (1.0, 0.3), (0.5, 0.13)):
        op = operator_at(0.0)
        calls = []
        monkeypatch.setattr(op.desk, "_replan_broken", lambda: calls.append(op.now))
        k = 0
        while offset_s + k * step_s < 600.0:
            op.now = offset_s + k * step_s
            op.desk.tick()
            k += 1
        windows = {int(t // 10.0) for t in calls}
        assert len(calls) == len(windows) == 60, (step_s, offset_s, len(calls))


def test_the_operator_refuses_a_task_duration_that_is_not_a_positive_finite_number():
    op = operator_at(0.0)
    op.desk.on_news(TaskNews(7, (3.0, 3.0), "robot_2", 1.0, "discovered", stamp_s=0.0))
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        assert not op.desk.confirm_task(7, bad), bad
        assert op.desk.tasks[7].status == "received"
    assert op.desk.confirm_task(7, 45.0) and op.desk.tasks[7].duration_s == 45.0
    for bad in (0.0, float("nan"), float("inf")):
        assert not op.desk.set_task_duration(7, bad), bad
    assert op.desk.tasks[7].duration_s == 45.0


def test_the_operator_refuses_a_walk_to_a_point_that_is_not_finite():
    op = operator_at(0.0)
    before = op.target
    assert not op.set_target((float("nan"), 1.0)) and not op.set_target((1.0, float("inf")))
    assert op.target == before
    assert op.set_target((2.0, 2.0)) and op.target == (2.0, 2.0)

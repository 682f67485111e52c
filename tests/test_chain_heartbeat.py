"""The chain's heartbeat: the task robot pings every step, each relay passes
a new ping up at once and repeats the newest it holds in a step that brought
none; the operator counts T_k from new pings only (Def. 2)."""

import random
from typing import Dict, List, Optional, Tuple

from flykites.agents.base import link_runs
from flykites.agents.interface import OPERATOR, MissionSetup, Packet, Send
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.packets import ChainPing, RelayAssignment, TaskNews
from flykites.agents.robot import FlyKitesRobot
from flykites.agents.task_desk import TIGHT_LINK_MARGIN
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2", "robot_3", "robot_4", "robot_5")
CHAIN = ROBOTS                      # robot_1 is i_k; four relays, five links to the operator
TASK = 7
SETUP = MissionSetup(grid_shape=(20, 20), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS, start=(1.0, 1.0))


def relay(index: int) -> FlyKitesRobot:
    r = FlyKitesRobot(CHAIN[index], SETUP, Config())
    r.role = RelayAssignment(TASK, CHAIN[index], (1.0, 1.0), index, CHAIN, 0.0)
    r.mode = "relay"
    return r


def pings_sent(actions: List) -> List[Tuple[str, float]]:
    return [(a.packet.dst, a.packet.body.origin_s) for a in actions
            if isinstance(a, Send) and isinstance(a.packet.body, ChainPing)]


def test_a_relay_passes_a_new_ping_on_once_and_repeats_the_newest_in_a_step_without_one():
    r = relay(2)                                        # below: robot_2; above: robot_4
    r.now = 10.0
    actions: List = []
    r._forward_ping("robot_2", ChainPing(TASK, 9.0), actions)
    r._repeat_ping(actions)
    assert pings_sent(actions) == [("robot_4", 9.0)]    # passed on at once, not twice in the step
    r.now = 10.5                                        # nothing came from below
    actions = []
    r._repeat_ping(actions)
    assert pings_sent(actions) == [("robot_4", 9.0)]
    r.now = 11.0
    actions = []
    r._forward_ping("robot_2", ChainPing(TASK, 9.0), actions)     # a repeat from below is nothing new
    assert pings_sent(actions) == [] and r.ping_heard_s == 10.0
    r._forward_ping("robot_4", ChainPing(TASK, 10.5), actions)    # not from below
    r._forward_ping("robot_2", ChainPing(TASK + 1, 10.5), actions)  # not our task
    r._repeat_ping(actions)
    assert pings_sent(actions) == [("robot_4", 9.0)]
    r.role = RelayAssignment(TASK + 1, "robot_3", (1.0, 1.0), 2, CHAIN, 11.0)   # our next task
    r.now = 11.5
    actions = []
    r._repeat_ping(actions)
    assert actions == []                                # the last task's ping is not repeated


def active_task(op: FlyKitesOperator):
    op.desk.on_news(TaskNews(TASK, (1.0, 1.0), "robot_1", 1.0, "discovered", stamp_s=0.0))
    assert op.desk.confirm_task(TASK, 10_000.0)
    rec = op.desk.tasks[TASK]
    rec.status, rec.chain, rec.link_margin = "assigned", CHAIN, TIGHT_LINK_MARGIN   # a tightened chain
    rec.roles = {n: RelayAssignment(TASK, n, (1.0, 1.0), k, CHAIN, 0.0) for k, n in enumerate(CHAIN) if k}
    return rec


def test_a_repeated_ping_neither_starts_nor_keeps_t_k():
    op = FlyKitesOperator(SETUP, Config(), script={})
    rec = active_task(op)
    op.now = 5.0
    op.desk.on_ping(TASK, 3.0)
    assert rec.status == "active" and rec.ping_since == 5.0
    for k in range(1, 6):                       # the top relay repeats origin 3.0; nothing new below
        op.now = 5.0 + 0.5 * k
        op.desk.on_ping(TASK, 3.0)
        op.desk.tick()
    assert rec.status == "assigned" and rec.ping_since is None      # the heartbeat stopped: a break
    op.now += 0.5
    op.desk.on_ping(TASK, 3.0)
    assert rec.status == "assigned"             # the old ping once more does not bring the chain back
    op.desk.on_ping(TASK, 7.5)
    assert rec.status == "active" and rec.ping_since == op.now


def chain_breaks(loss_p: float, seconds: float, cut: Optional[Tuple[float, float]] = None, seed: int = 0,
                 restarts: Optional[List[float]] = None) -> int:
    """Run a standing five-link chain's heartbeat for ``seconds`` [s] of
    0.5 s steps, each packet lost with probability ``loss_p`` (seeded), and
    the link between robot_2 and robot_3 down from ``cut[0]`` to ``cut[1]``
    [s]; return how many breaks the operator counted (and append to
    ``restarts`` each time from which it counted T_k again after one)."""
    rng = random.Random(seed)
    op = FlyKitesOperator(SETUP, Config(), script={})
    rec = active_task(op)
    relays = [relay(k) for k in range(1, len(CHAIN))]
    members = CHAIN + (OPERATOR,)

    def linked(a: str, b: str, t: float) -> bool:
        return not (cut is not None and cut[0] <= t < cut[1] and {a, b} == {"robot_2", "robot_3"})

    in_flight: List[Packet] = []
    breaks, t = 0, 0.0
    while t < seconds:
        inbox: Dict[str, List[Packet]] = {}
        for p in in_flight:
            if linked(p.src, p.dst, t) and rng.random() >= loss_p:
                inbox.setdefault(p.dst, []).append(p)
        actions: List = [Send(Packet("robot_1", "robot_2", ChainPing(TASK, t)))]     # i_k pings every step
        for k, r in enumerate(relays, start=1):
            r.now = t
            r.link_since = link_runs(r.link_since, [n for n in (members[k - 1], members[k + 1]) if linked(r.name, n, t)], t)
            for p in inbox.get(r.name, []):
                r._forward_ping(p.src, p.body, actions)
            r._repeat_ping(actions)
        op.now = t
        op.link_since = link_runs(op.link_since, ["robot_5"], t)
        for p in inbox.get(OPERATOR, []):
            op._on_ping(p.src, p.body)
        op.desk.tick()
        for e in op.log.drain():
            if e.kind == "task_chain_break":
                breaks += 1
        if restarts is not None and rec.ping_since is not None and rec.ping_since not in restarts[-1:] and breaks:
            restarts.append(rec.ping_since)
        in_flight = [a.packet for a in actions]
        t += 0.5
    return breaks


def test_message_loss_on_a_standing_chain_seldom_reads_as_a_break():
    """A ping crossed all five links in their own steps (1 - p)^5 of the time
    (59 % at p = 0.1) and the operator read four lost steps in a row as a
    break: about 6 per 200 s here.  With repeats the newest ping moves on as
    soon as each link carries a packet."""
    assert sum(chain_breaks(0.1, 200.0, seed=s) for s in range(5)) <= 5


def test_a_real_break_below_the_top_relay_stops_the_heartbeat_despite_the_repeats():
    assert chain_breaks(0.0, 60.0) == 0
    assert chain_breaks(0.0, 60.0, cut=(20.0, 23.0)) == 1       # 3 s without the link: T_k restarts


def test_a_link_down_for_a_single_step_restarts_t_k_from_its_return_even_when_repeats_fill_the_hole():
    """Def. 2: one step without the link is a break.  The member below it
    says since when its up-link stands, so the operator tells a flicker from
    lost packets (which leave the same holes in the heartbeat)."""
    for cut in ((20.0, 20.5), (20.0, 21.0)):
        restarts: List[float] = []
        assert chain_breaks(0.0, 60.0, cut=cut, restarts=restarts) == 1
        assert restarts == [cut[1]]             # counted from the first step the link stood again
        restarts = []
        assert chain_breaks(0.1, 60.0, cut=cut, restarts=restarts, seed=3) >= 1
        assert cut[1] in restarts

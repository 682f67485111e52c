"""Which robots the operator presumes lost, and what it does when one is
heard of again (not in the paper, which assumes no robot fails).

A robot nobody has heard of for 4 T_h is presumed lost (dead or stuck for
good); members of a forming chain are judged by their neighbours' states at
their anchors, which comes sooner.  A lost robot gets no role: its task is
given up (provisionally: it reopens on news of the robot), a chain that
needs it is planned again, and it leaves the ring until it is heard of.
:class:`LostRobotWatch` is a part of :class:`.task_desk.TaskDesk` and works
on its records (``tasks``, ``busy``, ``ring``, ``dropped``, ``waiting``).
"""

import math
from typing import List, Optional

from .base import LINK_MARGIN
from .relay_role import RELAY_GIVE_UP_T_H, TASK_ROBOT_GIVE_UP_T_H
from .task_record import TaskRecord

WALK_BACK_T_H = 8.0       # an operator nobody reached for this many T_h after walking for a chain walks back
WALK_KNOWN_S = 30.0       # ... unless a robot reached it this long after the walk began (the messenger has left)
# The first relay of a forming chain holds an anchor linked to p_k, where i_k
# waits; linked robots exchange data every spontaneous cooldown (30 s), and
# the chain carries it here.  A relay that stood there this many T_h with no
# news since of an i_k last heard of at p_k means i_k is gone (dead or stuck).
TASK_ROBOT_ABSENT_T_H = 3.0
# News of a task robot presumed lost, stamped less than the shortest lost
# limit (TASK_ROBOT_ABSENT_T_H) before its task was given up, shows it was
# not yet silent that long then: the loss was premature, and the task reopens
# on such news even when others carry it in late (the robot was out of
# everyone's reach).  News of a robot that died at least that long before
# the give-up can never do so; one that died later was still alive then,
# and its reopened task meets the lost limits again.
LOST_NEWS_WINDOW_T_H = TASK_ROBOT_ABSENT_T_H
# A relay of a forming chain whose down-neighbour (the member next toward the
# operator) has held its anchor this many T_h by its own states, with no news
# of the relay since, is not at its anchor, where the two would be linked:
# from then on it is judged like a robot without a role (presumed lost after
# 4 T_h without news).  A live one is still on its way; relays in Table I's
# missions reached their anchors at most 230 s after their down-neighbour.
RELAY_ABSENT_T_H = 6.0
PRESUMED_LOST_PREFIX = "the task robot "   # the start of the reason a task is given up for its robot presumed lost


def presumed_lost_reason(robot: str) -> str:
    """The unservable reason of a task given up because its robot was
    presumed lost: provisional, the task reopens when the robot is heard of."""
    return f"{PRESUMED_LOST_PREFIX}{robot} was lost"


def is_provisional(reason: str) -> bool:
    """Whether an unservable ``reason`` is :func:`presumed_lost_reason`'s:
    the task reopens when its robot is heard of, so it does not end a mission."""
    return reason.startswith(PRESUMED_LOST_PREFIX)




class LostRobotWatch:
    """Lost-robot detection and recovery of the task desk (a mixin of
    :class:`.task_desk.TaskDesk`)."""

    def _last_heard(self, name: str) -> float:
        """Newest mission time [s] the operator has news of robot ``name``: its state or its return."""
        st = self.op.states.get(name)
        return max(st.stamp_s if st is not None else 0.0, self.op.returns.get(name, 0.0))

    def _heard_alive_after(self, name: str, lost_s: float) -> bool:
        """Whether the operator's news of robot ``name``, presumed lost at
        mission time ``lost_s`` [s], undoes the loss: news newer than the
        loss, or news within LOST_NEWS_WINDOW_T_H before it that is not
        past the 4 T_h lost limit now (older news would only lose the
        robot again at once).  A task reopened before its confirmation
        whose news passes that limit during T2 is given up again: once per
        piece of news, so it cannot flip back and forth."""
        t_h = self.op.config.return_latency_s
        heard = self._last_heard(name)
        return heard > lost_s or (heard > lost_s - LOST_NEWS_WINDOW_T_H * t_h and self.op.now - heard <= 4.0 * t_h)

    def _asked(self, name: str) -> List[TaskRecord]:
        """Robot ``name``'s own tasks the operator knows that wait for their chain."""
        return [r for r in self.tasks.values() if r.robot == name and r.status in ("received", "confirmed")]

    def _asks(self, name: str) -> bool:
        """Robot ``name`` has a task of its own the operator knows that waits for its chain."""
        return bool(self._asked(name))

    def lost_robots(self) -> List[str]:
        """Robots nobody has heard of for 4 T_h: presumed lost (dead or stuck
        for good); they get no role, and a task that needs one is re-planned."""
        op = self.op
        horizon = 4.0 * op.config.return_latency_s
        lost = []
        for name in op.setup.robots:
            heard = self._last_heard(name)
            task = self.tasks.get(self.busy[name]) if name in self.busy else None
            if task is not None and name == task.robot:
                if task.status == "assigned" and self._task_robot_absent(task):
                    lost.append(name)
                    continue
                # i_k waits at p_k from the first chain it was given: re-plans
                # (relays that gave up) must not keep a dead i_k alive forever.
                heard = max(heard, task.robot_wait_s)
            elif task is not None and task.roles:
                # A new chain starts a new wait for its relays: count from its assignment.
                heard = max([heard] + [ra.stamp_s for ra in task.roles.values()])
            asked = self._asked(name) if task is None else []
            if asked:
                if all(heard < (r.confirmed_s if r.confirmed_s >= 0.0 else op.now) - horizon for r in asked):
                    # Its newest news was past the lost limit already when
                    # its task was confirmed (or now, for a task not yet
                    # confirmed): a live i_k explores until it
                    # learns of the confirmation, so its silence then was not
                    # the wait at p_k (not in the paper; without this a dead
                    # i_k held its chain's relays for 16 T_h: soak,
                    # cave_fingers 12).  If it was only out of reach, its
                    # task reopens when it is heard of (_reopen_heard).
                    lost.append(name)
                    continue
                # It waits at p_k for its chain, out of everyone's way and
                # reach: silence is expected.  A dead one is found when its
                # chain is assigned (the "assigned" limit below).
                continue
            elif task is None:
                limit = horizon
            elif task.status == "assigned":
                # It may wait at its anchor (or at p_k) for the others, out of
                # everyone's reach until the chain is up: a transition can take
                # many T_h, and a false loss would cost the task.  A relay whose
                # down-neighbour stands without it is not waiting there.
                limit = horizon if self._relay_absent(task, name) else 4.0 * horizon
            else:
                continue                  # a standing chain talks through its heartbeat
            if op.now - heard > limit:
                lost.append(name)
        return lost

    def _holds_anchor(self, rec: TaskRecord, member: str) -> bool:
        """The operator's newest state of chain member ``member`` shows it in
        relay mode at its anchor for ``rec``'s current roles."""
        role = rec.roles.get(member)
        st = self.op.states.get(member)
        return role is not None and st is not None and st.mode == "relay" and st.stamp_s >= role.stamp_s \
            and math.hypot(st.point[0] - role.anchor[0], st.point[1] - role.anchor[1]) <= 0.5

    def _note_anchor_holds(self) -> None:
        """Start or stop each chain member's held-since clock from the states
        the operator has now (every step, so the clock does not depend on
        when it is read)."""
        for rec in self.tasks.values():
            for member in [m for m in rec.held_from_s if not self._holds_anchor(rec, m)]:
                del rec.held_from_s[member]
            for member in rec.roles:
                if member not in rec.held_from_s and self._holds_anchor(rec, member):
                    rec.held_from_s[member] = self.op.states[member].stamp_s

    def _anchor_held_s(self, rec: TaskRecord, member: str) -> Optional[float]:
        """How long [s] chain member ``member`` has held its anchor for
        ``rec``'s current roles by its own states the operator has (from the
        first such state seen at a step to the newest), or None while it is
        not there."""
        if not self._holds_anchor(rec, member):
            return None
        stamp_s = self.op.states[member].stamp_s
        return stamp_s - rec.held_from_s.get(member, stamp_s)

    def _silent_beside(self, rec: TaskRecord, name: str, neighbour: str, absent_s: float) -> bool:
        """``neighbour`` has held its anchor ``absent_s`` [s] by its own states
        and the operator has had no news of ``name`` for that long before the
        newest of them."""
        held = self._anchor_held_s(rec, neighbour)
        return held is not None and held >= absent_s and \
            self._last_heard(name) < self.op.states[neighbour].stamp_s - absent_s

    def _task_robot_absent(self, rec: TaskRecord) -> bool:
        """i_k is gone (dead, or stuck elsewhere): it was last heard of at
        p_k, the chain's first relay has held its anchor, linked to p_k (it
        would exchange data with i_k every spontaneous cooldown), for
        TASK_ROBOT_ABSENT_T_H x T_h by its own states, and the operator has
        had no news of i_k for that long (not in the paper: without this the
        relays of a dead i_k hold their anchors for RELAY_GIVE_UP_T_H x T_h).
        An i_k last heard of elsewhere may still be on its way (a soak run
        gave up a live one that wandered for a way to p_k, and the mission
        ended without its task), so it is waited for as before; a wrong guess
        here is undone when i_k is heard of (:meth:`_reopen_heard`)."""
        if len(rec.chain) < 2 or rec.chain[1] not in rec.roles:
            return False
        op = self.op
        if self._anchor_held_s(rec, rec.chain[1]) is None:
            return False
        task_robot = op.states.get(rec.robot)
        if task_robot is None or math.hypot(task_robot.point[0] - rec.point[0],
                                            task_robot.point[1] - rec.point[1]) > op.config.link_range_m:
            return False
        return self._silent_beside(rec, rec.robot, rec.chain[1], TASK_ROBOT_ABSENT_T_H * op.config.return_latency_s)

    def _relay_absent(self, rec: TaskRecord, name: str) -> bool:
        """Relay ``name`` of ``rec``'s forming chain is not at its anchor: its
        down-neighbour (the next member toward the operator) has held its own
        anchor, linked to ``name``'s, for RELAY_ABSENT_T_H x T_h by its own
        states, and the operator has had no news of ``name`` for that long
        (not in the paper: without this a dead relay held the others for
        16 T_h; soak, cave_fingers 48).  The last relay, linked to the
        operator itself, is left to the 16 T_h limit."""
        k = rec.chain.index(name) if name in rec.chain else 0
        if k == 0 or k + 1 >= len(rec.chain):
            return False
        return self._silent_beside(rec, name, rec.chain[k + 1], RELAY_ABSENT_T_H * self.op.config.return_latency_s)

    def _replan_broken(self) -> None:
        """An assigned chain with a lost member never comes up: plan it again.
        A robot taken off the ring as lost that is heard of again (it was only
        out of reach) goes back in after its reported predecessor."""
        self._restore_heard()
        self._reopen_heard()
        self._walk_back_if_unheard()
        lost = set(self.lost_robots())
        if not lost:
            return
        for rec in self.tasks.values():
            if rec.status in ("confirmed", "received") and rec.robot in lost:
                self._unservable(rec, presumed_lost_reason(rec.robot))
                rec.robot_lost_s = self.op.now
            if rec.status == "assigned" and lost & set(rec.chain):
                if rec.robot in lost:
                    # Its chain never came up and nobody heard of i_k: give
                    # the task up now (freeing the chain for other tasks).  An
                    # i_k that was only waiting at p_k for a chain whose
                    # decision never reached the others gives up too and
                    # comes home: then the task reopens (_reopen_heard).
                    self._unservable(rec, presumed_lost_reason(rec.robot))
                    rec.robot_lost_s = self.op.now
                else:
                    rec.status = "confirmed"
                    # A lost relay explains why i_k, holding at p_k behind it,
                    # was not heard of: its wait restarts with the new chain
                    # (each such re-plan costs a robot, so they are few).
                    rec.robot_wait_s = -1.0
                    self.op.log.add(self.op.now, "task_replanned", task_id=rec.task_id,
                                    lost=sorted(lost & set(rec.chain)))
                self._free_chain(rec)
        for name in lost:
            if name in self.ring:
                self.dropped[name] = self.op.now
        self.ring = [n for n in self.ring if n not in lost]

    def member_back(self, name: str) -> None:
        """Robot ``name``, of a chain that never came up, reached the operator
        in spread mode later than it waits for its chain (a relay
        ``RELAY_GIVE_UP_T_H`` after the assignment, the task robot
        ``TASK_ROBOT_GIVE_UP_T_H`` after its first one): it gave up its role,
        so the task is planned again without waiting for the others."""
        op = self.op
        st = op.states.get(name)
        rec = self.tasks.get(self.busy.get(name, -1))
        if st is None or rec is None or rec.status != "assigned" or st.mode not in ("spread", "messenger"):
            return
        if name == rec.robot:
            waited = st.stamp_s - rec.robot_wait_s > TASK_ROBOT_GIVE_UP_T_H * op.config.return_latency_s
        else:
            waited = st.stamp_s > rec.assigned_s + RELAY_GIVE_UP_T_H * op.config.return_latency_s
        if not waited:
            return
        if name == rec.robot:
            rec.robot_wait_s = -1.0      # home: its next chain starts a new wait
        rec.status = "confirmed"
        self._free_chain(rec)
        op.log.add(op.now, "task_replanned", task_id=rec.task_id, gave_up=[name])

    def _walk_back_if_unheard(self) -> None:
        """The operator walked for a chain that never came up and no robot
        has reached it since, for WALK_BACK_T_H x T_h: the decision (and the
        operator's new place) did not get through to the fleet (not in the
        paper).  It walks back to where the fleet last knew it and plans the
        task again.  A robot that reached it after the walk began knows (and
        spreads) the new place: then it stays, however long the next
        messenger takes."""
        op = self.op
        heard = max(list(op.returns.values()) + [r.last_ping for r in self.tasks.values()] + [-math.inf])
        for rec in self._by_priority():
            # A chain planned again after the walk ("confirmed") keeps the
            # walk's origin: with nobody coming, no new chain forms there.
            if rec.status not in ("assigned", "confirmed") or rec.op_from is None:
                continue
            if heard > rec.walk_s + WALK_KNOWN_S:
                rec.op_from = None
                continue
            if op.now - max(heard, rec.assigned_s) <= WALK_BACK_T_H * op.config.return_latency_s:
                continue
            back = rec.op_from
            rec.op_from = rec.op_target = None
            if rec.status == "assigned":
                rec.status = "confirmed"
                self._free_chain(rec)
            op.set_target(back)
            op.log.add(op.now, "operator_walk_back", task_id=rec.task_id, target=back)
            return

    def _reopen_heard(self) -> None:
        """A task given up because its robot was presumed lost is opened
        again when news shows that robot alive (:meth:`_heard_alive_after`:
        it was only out of reach): it still needs help."""
        for rec in self._by_priority():
            if rec.status == "unservable" and rec.robot_lost_s is not None and \
                    self._heard_alive_after(rec.robot, rec.robot_lost_s):
                if rec.confirmed_s < 0.0:
                    # Given up before the operator confirmed it: back to the
                    # operator's desk (T2 again).  Reopened as "confirmed",
                    # its confirmation was skipped and the lost rule counted
                    # from now, so its robot, waiting at p_k, could be
                    # presumed lost again and again.  A confirmation the
                    # operator put off (postponed) to a later time stays put.
                    rec.status = "received"
                    rec.confirm_due_s = max(rec.confirm_due_s,
                                            self.op.now + self.op.config.operator_interaction_s)
                else:
                    rec.status = "confirmed"
                rec.reason = ""
                rec.robot_lost_s = None
                rec.robot_wait_s = -1.0
                rec.link_margin = LINK_MARGIN
                self.op.log.add(self.op.now, "task_reopened", task_id=rec.task_id, robot=rec.robot)

    def _restore_heard(self) -> None:
        op = self.op
        for name, dropped_s in sorted(self.dropped.items()):
            st = op.states.get(name)
            if self._last_heard(name) <= dropped_s or name in self.ring or name in self.busy or name in self.waiting:
                continue
            if st is None or st.mode not in ("spread", "messenger"):
                continue      # a robot in a role or on its way home is re-inserted by the transitions
            del self.dropped[name]
            k = self.ring.index(st.pred) + 1 if st.pred in self.ring else len(self.ring)
            self.ring.insert(k, name)
            op.log.add(op.now, "ring_restored", robot=name, after=st.pred)


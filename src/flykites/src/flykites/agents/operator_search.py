"""Where a robot looks for an operator that was not where it was last heard
of (not in the paper: the paper's operator is always found at its last
known place; ours walks, III-B3, and news of the walk may be lost).

:class:`OperatorSearch` is a mixin of
:class:`flykites.agents.robot.FlyKitesRobot`, which owns the state it uses
(``operator``, ``operator_heard``, ``missed_at``, ``searched``, ``relays``,
``states``, ``tasks``, ``finished_tasks``) and calls
:meth:`OperatorSearch._search_operator` when a return finds nobody.  The
search only moves the robot's guess of the operator (``self.operator``);
the robot's return then goes there.
"""

from typing import Optional, Tuple

import numpy as np

from .base import distance
from .packets import OperatorState

Point = Tuple[float, float]


class OperatorSearch:
    """The lost-operator search of a FlyKites robot (a mixin; see the module docstring)."""

    def _search_operator(self) -> None:
        """The operator was not where we last heard it is (it walked while
        no news of it reached us; not in the paper).  The first time at a
        place the robot waits there as before; the second time it looks for
        the operator where the fleet was last heard of: after a short walk
        we heard of (at most two operator steps: an announcement whose echo
        may have been lost) first where it stood when it announced it; then
        the end of the newest relay chain we know (the operator stands next
        to its last relay), else the place of a task it may walk to (one it
        confirmed before one it may not have heard of), else
        where it stood, else the place of any open task, else the newest
        robot position, skipping places already searched.
        The guess keeps the old stamp, so any real news of the operator
        replaces it."""
        far = self.config.link_range_m
        place = self._operator_point()
        news = self.operator_heard
        told_from = tuple(news.point)
        if self.operator is news and distance(place, tuple(news.target)) <= far and \
                far < distance(told_from, place) <= 2.0 * self.config.operator_step_m and \
                not any(distance(told_from, q) <= far for q in self.searched):
            # We missed it at the target of a short walk of its own (an
            # announcement, III-B3 (II)): the walk may never have begun (it
            # starts on an echo from a robot, and the robots that heard of
            # it come here, not to it), so the operator may still stand
            # where it told the walk: look there at once.  Waiting here
            # first left an operator unvisited from 791.5 to 1635.0 s
            # (cave, seed 15, speed_spread 0.02).  Not in the paper.
            self.missed_at.append(place)
            self.searched.append(place)
            self.operator = OperatorState(told_from, told_from, news.stamp_s)
            self.log.add(self.now, "operator_search", point=told_from, announced=True)
            return
        if not any(distance(place, q) <= far for q in self.missed_at):
            self.missed_at.append(place)
            return        # the first miss here: the operator may come back (it follows the fleet)
        self.searched.append(place)

        def fresh(p: Point) -> bool:
            return all(distance(p, q) > far for q in self.searched)
        # Each place as (stamp, point, rank); within a group the higher rank
        # comes first, then the newer stamp.  Only open tasks rank above 0.
        ends = [(ra.stamp_s, ra.anchor, 0) for ra in self.relays.values()
                if ra.index >= 1 and ra.index == len(ra.chain) - 1 and ra.task_id not in self.finished_tasks]
        seen = [(st.stamp_s, st.point, 0) for st in self.states.values() if st.name != self.name]
        # The operator walks toward p_k along the relay topology (III-B3): on
        # the way to an open task we pass it, or the relays of its chain
        # (a task we found ourselves may be one it walks for without our
        # knowing: its decision may not have reached us).
        # A task the operator confirmed is one it serves; one only discovered
        # it may not have heard of: confirmed first, then received, then
        # discovered, each newest first (newest first alone sent the fleet to
        # a task just found, which the operator had not heard of, while it
        # stood at the end of a confirmed task's chain: willow_full seed 4).
        rank = {"confirmed": 2, "received": 1, "discovered": 0}
        asked = [(n.stamp_s, n.point, rank[n.status]) for n in self.tasks.values()
                 if n.status in rank and n.task_id not in self.finished_tasks]
        # News younger than our news of the operator first: it tells where
        # the operator may have gone.
        newer = [[sp for sp in group if sp[0] > self.operator_heard.stamp_s] for group in (ends, asked, seen)]
        heard = [(self.operator_heard.stamp_s, self.operator_heard.target, 0)]
        # Where it stood when it told the fleet that target: it may never
        # have left (a walk for a chain that never came up ends there too).
        stood = [(self.operator_heard.stamp_s, self.operator_heard.point, 0)]
        # A short walk we heard of (an announcement, III-B3 (II)) may
        # never have begun: its echo was lost, and the operator still
        # stands where it told it.  Look there before crossing the map to
        # the open tasks (soak, cave_fingers 12: every robot searched the
        # three far task places first, and the operator, which never
        # left, heard of nobody from 60 s to 2300 s).
        short = distance(self.operator_heard.point, self.operator_heard.target) <= \
            2.0 * self.config.operator_step_m
        order = [stood] + newer[:2] + [asked] if short else newer[:2] + [stood, asked]
        for _ in range(2):
            # Where it stood before the newer robot positions: those are
            # plentiful, and an operator that never heard its walk echoed
            # (the echo was lost) never left; searching robot after robot
            # kept the fleet away from it for 2600 s (cave soak run 41).
            # Then the open tasks we heard of before our news of the operator:
            # it serves them next, so it walks toward them (cave soak run 12:
            # the operator left on a direct transition just after our
            # return, and robots that searched only robot positions did not
            # find it for 300 s).
            for group in order + newer[2:] + [seen, heard]:
                for _, point, _ in sorted(group, key=lambda sp: (-sp[2], -sp[0])):
                    if fresh(tuple(point)):
                        self.operator = OperatorState(tuple(point), tuple(point), self.operator.stamp_s)
                        self.log.add(self.now, "operator_search", point=tuple(point))
                        return
            # Every place our news points to searched: one place where we
            # have not been, then the news again from the newest (but not
            # here).  An orphan robot that only cycled through its stale news
            # never found an operator that had walked after the fleet (cave,
            # seed 3, max_plan_frontiers 5: from 1565 s to the 6000 s limit).
            # Sweeping the whole map before the news again kept a sep robot
            # from the operator 560 s longer than going round its news again
            # (emporium, seed 0).
            place = self._unsearched_place()
            if place is not None:
                self.missed_at.append(place)     # remembered; no first-miss wait at a guess of our own
                self.searched = [self.here]
                self.operator = OperatorState(place, place, self.operator.stamp_s)
                self.log.add(self.now, "operator_search", point=place, sweep=True)
                return
            self.searched = [self.here]

    def _unsearched_place(self) -> Optional[Point]:
        """The node of our map, reachable from here, farthest (straight line)
        from every place searched or missed, or None if every reachable node
        lies within link range of one (not in the paper).  One such place per
        round of the news sweeps the known map in time: the operator stands
        on it, and the link is checked at every step of the way, not only at
        the places."""
        nav = self.knowledge.nav(self.now)
        field = nav.field(self.here)
        if field is None or not self.searched:
            return None
        reach = np.flatnonzero(np.isfinite(field.distances))
        if reach.size == 0:
            return None
        pts = nav.node_points[reach]
        done = np.array(self.searched + self.missed_at, dtype=float)
        gap = np.full(len(pts), np.inf)
        for q in done:                          # a few dozen places at most
            gap = np.minimum(gap, np.hypot(pts[:, 0] - q[0], pts[:, 1] - q[1]))
        k = int(np.argmax(gap))
        if gap[k] <= self.config.link_range_m:
            return None
        return (float(pts[k, 0]), float(pts[k, 1]))

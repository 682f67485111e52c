"""The limited radio as a ROS node: packets pass only between linked agents (Def. 1).

Topics, for every agent name ``<n>`` in the private parameter ``~agents``
(robots and ``"operator"``):

* subscribes ``/<n>/radio/tx`` (flykites_msgs/RadioPacket): what ``<n>`` sends;
* subscribes ``/<n>/ground_truth`` (nav_msgs/Odometry): where ``<n>`` truly is;
* publishes ``/<n>/radio/rx`` (flykites_msgs/RadioPacket): what ``<n>`` receives;
* publishes ``/<n>/radio/neighbours`` (flykites_msgs/Neighbours) at ``~neighbours_rate_hz``.

The link model is built from the latched true map on ``~map_topic`` (default
``/world/map``) by ``~link_model`` (``"module:callable"``, default
``flykites.comm:LineOfSightModel``) called as ``factory(truth_grid, range_m)``
(``~range_m``, default the mission config's ``link_range_m``);
it must offer ``linked(a_xy, b_xy) -> bool``.  Until the map arrives nothing
is delivered and no neighbours are published.  A packet is routed when it is
received, with the positions known at that moment; there is no
acknowledgement and no retransmission (interface contract).

Only agents on the air take part: an agent whose node has left (it listened
on ``/<n>/radio/rx`` and no longer does: the node was killed, crashed or shut
down) is nobody's neighbour and gets no packet, although its body, and so its
ground truth, may still be there (flykites_sim or Stage keep it).  It is on
the air again as soon as a node listens on its ``radio/rx`` again.  An agent
that never listened yet keeps its place (nodes start in any order; the clock
waits for them).  The rule rests on the radio's own connections, so it holds
on the stand-in and on the Stage stack alike; a ``rostopic echo`` of a
``radio/rx`` counts as a listener (:class:`AirWatch`).
"""

import importlib
import threading
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple, TypeVar

Point = Tuple[float, float]
LinkedFn = Callable[[Point, Point], bool]
P = TypeVar("P")


# --------------------------------------------------------------------------- pure routing

def deliver(packets: Sequence[P], positions: Mapping[str, Point],
            linked: LinkedFn) -> List[Tuple[str, P]]:
    """Route packets over the radio at one moment.

    Args:
        packets: objects with ``src`` and ``dst`` (agent names; ``dst`` None or
            "" means every agent in range), in sending order.
        positions: true (x, y) in metres of every agent the radio knows.
        linked: the link model, ``linked(sender_xy, receiver_xy)``.

    Returns:
        (receiver, packet) pairs in sending order, broadcast receivers sorted by
        name.  Packets from or to an agent without a known position, and packets
        to the sender itself, are lost.
    """
    out: List[Tuple[str, P]] = []
    for packet in packets:
        src = packet.src  # type: ignore[attr-defined]
        dst = packet.dst or None  # type: ignore[attr-defined]
        if src not in positions:
            continue
        receivers = sorted(positions) if dst is None else [dst]
        for name in receivers:
            if name != src and name in positions and linked(positions[src], positions[name]):
                out.append((name, packet))
    return out


def neighbours_of(positions: Mapping[str, Point], linked: LinkedFn) -> Dict[str, List[str]]:
    """The sorted names every agent hears; the link model is taken as symmetric
    (Def. 1), so each unordered pair is evaluated once."""
    names = sorted(positions)
    out: Dict[str, List[str]] = {name: [] for name in names}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if linked(positions[a], positions[b]):
                out[a].append(b)
                out[b].append(a)
    return out


class AirWatch:
    """Which agents are on the air, from whether a node listens on their
    ``radio/rx`` (see the module docstring).  No ROS here: :meth:`update` takes
    the listener counts."""

    def __init__(self, agents: Sequence[str]) -> None:
        self.listened = {n: False for n in agents}   # a node listened at some time
        self.gone: Dict[str, bool] = {n: False for n in agents}

    def update(self, listeners: Mapping[str, int]) -> Tuple[List[str], List[str]]:
        """New listener counts; returns (agents that left, agents that came back)."""
        left, back = [], []
        for name, count in listeners.items():
            if name not in self.listened:
                continue
            if count > 0:
                self.listened[name] = True
                if self.gone[name]:
                    self.gone[name] = False
                    back.append(name)
            elif self.listened[name] and not self.gone[name]:
                self.gone[name] = True
                left.append(name)
        return left, back

    def on_air(self, positions: Mapping[str, Point]) -> Dict[str, Point]:
        """``positions`` without the agents whose node left."""
        return {n: xy for n, xy in positions.items() if not self.gone.get(n, False)}


def agent_topic(name: str, suffix: str) -> str:
    """``/<name>/<suffix>``, e.g. ``agent_topic("robot_1", "radio/tx")``."""
    return "/%s/%s" % (name, suffix)


def load_factory(spec: str) -> Callable:
    """The callable named by ``"package.module:attribute"``."""
    module, _, attr = spec.partition(":")
    if not module or not attr:
        raise ValueError("link model must be 'module:callable', got %r" % spec)
    return getattr(importlib.import_module(module), attr)


# --------------------------------------------------------------------------- ROS plumbing

class RadioNode:
    """Thin rospy wrapper around :func:`deliver` and :func:`neighbours_of`."""

    def __init__(self, agents: Sequence[str], range_m: float, model_factory: Callable,
                 neighbours_rate_hz: float = 2.0, map_topic: str = "/world/map") -> None:
        import rospy
        from nav_msgs.msg import OccupancyGrid, Odometry

        from flykites_msgs.msg import Neighbours, RadioPacket

        self._rospy = rospy
        self._Neighbours = Neighbours
        self._agents = list(agents)
        self._range_m = float(range_m)
        self._factory = model_factory
        self._lock = threading.Lock()
        self._positions: Dict[str, Point] = {}
        self._model = None  # built when the true map arrives
        self._air = AirWatch(self._agents)
        self._rx = {n: rospy.Publisher(agent_topic(n, "radio/rx"), RadioPacket, queue_size=50)
                    for n in self._agents}
        self._nbr = {n: rospy.Publisher(agent_topic(n, "radio/neighbours"), Neighbours, queue_size=5)
                     for n in self._agents}
        self._subs = [rospy.Subscriber(map_topic, OccupancyGrid, self._on_map, queue_size=1)]
        for n in self._agents:
            self._subs.append(rospy.Subscriber(agent_topic(n, "ground_truth"), Odometry,
                                               self._on_pose, callback_args=n, queue_size=5))
            self._subs.append(rospy.Subscriber(agent_topic(n, "radio/tx"), RadioPacket,
                                               self._on_tx, callback_args=n, queue_size=50))
        self._timer = rospy.Timer(rospy.Duration(1.0 / float(neighbours_rate_hz)), self._on_timer)

    def _on_map(self, msg) -> None:
        from .convert import grid_from_msg
        model = self._factory(grid_from_msg(msg), self._range_m)
        with self._lock:
            self._model = model
        self._rospy.loginfo("radio: link model ready (%dx%d map, range %.1f m)",
                            msg.info.width, msg.info.height, self._range_m)

    def _on_pose(self, msg, name: str) -> None:
        p = msg.pose.pose.position
        with self._lock:
            self._positions[name] = (float(p.x), float(p.y))

    def _snapshot(self):
        with self._lock:
            return self._model, self._air.on_air(self._positions)

    def _check_air(self) -> None:
        """Who is on the air, from the listeners of every agent's ``radio/rx``."""
        listeners = {n: pub.get_num_connections() for n, pub in self._rx.items()}
        with self._lock:
            left, back = self._air.update(listeners)
        for n in left:
            self._rospy.logwarn("radio: %s no longer listens on %s: off the air (nobody's neighbour)",
                                n, agent_topic(n, "radio/rx"))
        for n in back:
            self._rospy.loginfo("radio: %s listens again: back on the air", n)

    def _on_tx(self, msg, owner: str) -> None:
        # The sender is the topic's owner: a packet cannot borrow another agent's position.
        if not msg.src:
            msg.src = owner
        elif msg.src != owner:
            self._rospy.logwarn_throttle(5.0, "radio: dropped a packet from %s claiming src %s"
                                         % (owner, msg.src))
            return
        model, positions = self._snapshot()
        if model is None:
            return
        for receiver, packet in deliver([msg], positions, model.linked):
            self._publish(self._rx[receiver], packet)

    def _on_timer(self, _event) -> None:
        self._check_air()
        model, positions = self._snapshot()
        if model is None:
            return
        now = self._rospy.Time.now()
        for name, heard in neighbours_of(positions, model.linked).items():
            if name in self._nbr:
                msg = self._Neighbours(names=heard)
                msg.header.stamp = now
                self._publish(self._nbr[name], msg)

    def _publish(self, publisher, msg) -> None:
        """Publish, but not once the node shuts down: a timer or a callback
        still running then found its topic closed and printed a traceback at
        the end of every launch (``ROSException: topic was closed``)."""
        if self._rospy.is_shutdown():
            return
        try:
            publisher.publish(msg)
        except self._rospy.ROSException:
            if not self._rospy.is_shutdown():
                raise


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of the ``flykites_radio`` node."""
    import sys

    import rospy

    from .common import config_param

    rospy.init_node("radio", argv=list(sys.argv if argv is None else argv))
    agents = rospy.get_param("~agents")
    if isinstance(agents, str):
        agents = [a.strip() for a in agents.split(",") if a.strip()]
    factory = load_factory(rospy.get_param("~link_model", "flykites.comm:LineOfSightModel"))
    # The mission's link range unless overridden: the agents plan with it and
    # the monitor checks Def. 2 with it, so the radio must not differ.
    range_m = float(rospy.get_param("~range_m", config_param(rospy).link_range_m))
    RadioNode(agents, range_m, factory,
              rospy.get_param("~neighbours_rate_hz", 2.0), rospy.get_param("~map_topic", "/world/map"))
    rospy.spin()


__all__ = ["deliver", "neighbours_of", "AirWatch", "agent_topic", "load_factory", "RadioNode", "main"]

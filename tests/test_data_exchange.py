"""Maps crossing the radio: a lost packet must not leave the receiver without the sender's map."""

import numpy as np

from flykites.agents.interface import OPERATOR, MissionSetup, Packet
from flykites.agents.operator import FlyKitesOperator
from flykites.agents.robot import FlyKitesRobot
from flykites.config import Config

ROBOTS = ("robot_1", "robot_2")


def _setup() -> MissionSetup:
    return MissionSetup(grid_shape=(40, 40), resolution=0.1, origin=(0.0, 0.0), robots=ROBOTS, start=(1.0, 1.0))


def _robot_with_a_map(name: str, now_s: float) -> FlyKitesRobot:
    rob = FlyKitesRobot(name, _setup(), Config())
    rob.now = now_s
    seen = np.full((40, 40), -1, dtype=np.int8)
    seen[5:15, 5:15] = 0                      # 1 m^2 it explored
    assert rob.knowledge.merge(seen) > 0
    return rob


def test_a_map_whose_packet_was_lost_goes_again_until_the_receiver_confirms_it():
    rob = _robot_with_a_map("robot_1", 100.0)
    first = rob.data_packet(to="robot_2")
    assert first.map is not None               # lost on the way
    rob.now = 102.0
    again = rob.data_packet(to="robot_2")
    assert again.map is not None               # robot_2 has confirmed nothing: the map goes again
    partner = FlyKitesRobot("robot_2", _setup(), Config())
    partner.now = 102.5
    partner._absorb(again)
    partner.heard["robot_1"] = again.stamp_s
    reply = partner.data_packet(to="robot_1")
    assert reply.heard_s == 102.0 and partner.knowledge.data[10, 10] == 0
    rob.partner_heard["robot_2"] = reply.heard_s
    rob.now = 104.0
    assert rob.data_packet(to="robot_2").map is None   # confirmed, unchanged: no map


def test_a_robot_resends_its_map_to_an_operator_that_has_not_confirmed_it():
    from types import SimpleNamespace

    from flykites.agents.interface import NavStatus
    setup = _setup()
    op = FlyKitesOperator(setup, Config(), script={})
    rob = _robot_with_a_map("robot_1", 100.0)
    assert rob.data_packet(to=OPERATOR).map is not None        # lost
    rob.now = 102.0
    delivered = rob.data_packet(to=OPERATOR)
    assert delivered.map is not None
    op.now = 102.5
    op._absorb("robot_1", delivered)
    reply = op.data_packet("robot_1")
    assert reply.heard_s == 102.0 and op.known_map()[10, 10] == 0
    obs = SimpleNamespace(nav=NavStatus.IDLE, neighbours=frozenset({OPERATOR}))
    rob._on_packet(Packet(OPERATOR, "robot_1", reply), obs, [])
    rob.now = 104.0
    assert rob.data_packet(to=OPERATOR).map is None

"""The embedded engine: movement, the radio, determinism."""

import numpy as np

from flykites.agents.interface import (OPERATOR, NavigateTo, NavStatus, Observation, Packet, Send)
from flykites.comm import LineOfSightModel
from flykites.config import Config
from flykites.grid import Grid
from flykites.sim.engine import Engine
from flykites.sim.radio import Radio


def walled_grid() -> Grid:
    data = np.zeros((60, 120), dtype=np.int8)
    data[:, 0] = data[:, -1] = data[0, :] = data[-1, :] = 100
    data[:, 60] = 100          # a wall splitting the world at x = 6 m
    return Grid(data, 0.1, (0.0, 0.0))


class Scripted:
    """A test agent: drives one path and sends one packet per step."""

    def __init__(self, name, path=None, send_to=None):
        self.name = name
        self.path = path
        self.send_to = send_to
        self.inbox = []
        self.observations = []

    def step(self, obs: Observation):
        self.observations.append(obs)
        self.inbox.extend(obs.inbox)
        actions = []
        if self.path is not None:
            actions.append(NavigateTo(self.path[-1], tuple(self.path)))
            self.path = None
        if self.send_to:
            actions.append(Send(Packet(self.name, self.send_to, ("hello", obs.time_s))))
        return actions


def run(agents, starts, steps=10, config=None):
    config = config or Config()
    truth = walled_grid()
    engine = Engine(truth, agents, starts, config, LineOfSightModel(truth, config.link_range_m))
    for _ in range(steps):
        engine.step()
    return engine


def test_bodies_move_at_their_speed_and_report_success():
    a = Scripted("robot_1", path=[(1.0, 3.0), (4.0, 3.0)])
    engine = run({"robot_1": a, OPERATOR: Scripted(OPERATOR)}, {"robot_1": (1.0, 3.0), OPERATOR: (1.0, 1.0)}, steps=6)
    # 5 moving steps of 0.5 s at 0.6 m/s = 1.5 m
    assert abs(engine.bodies["robot_1"].x - 2.5) < 1e-6
    engine = run({"robot_1": Scripted("robot_1", path=[(1.0, 3.0), (2.0, 3.0)]), OPERATOR: Scripted(OPERATOR)},
                 {"robot_1": (1.0, 3.0), OPERATOR: (1.0, 1.0)}, steps=8)
    assert engine.bodies["robot_1"].nav == NavStatus.SUCCEEDED
    assert engine.bodies["robot_1"].xy == (2.0, 3.0)


def test_packets_cross_only_linked_pairs_one_step_later():
    same_side = Scripted("robot_2")
    across = Scripted("robot_3")
    sender = Scripted("robot_1", send_to=None)
    agents = {"robot_1": sender, "robot_2": same_side, "robot_3": across, OPERATOR: Scripted(OPERATOR)}
    starts = {"robot_1": (3.0, 3.0), "robot_2": (5.0, 3.0), "robot_3": (7.0, 3.0), OPERATOR: (1.0, 1.0)}
    sender.send_to = "robot_2"
    run(agents, starts, steps=3)
    assert [p.body[0] for p in same_side.inbox] == ["hello", "hello"]
    assert same_side.inbox[0].body[1] == 0.0 and same_side.observations[1].time_s == 0.5
    sender2 = Scripted("robot_1", send_to="robot_3")
    across2 = Scripted("robot_3")
    run({"robot_1": sender2, "robot_2": Scripted("robot_2"), "robot_3": across2, OPERATOR: Scripted(OPERATOR)},
        starts, steps=3)
    assert across2.inbox == []   # 4 m apart but a wall between them


def test_radio_drops_messages_with_seeded_loss():
    truth = walled_grid()
    model = LineOfSightModel(truth, 5.0)
    links = model.linked_pairs({"a": (1.0, 1.0), "b": (2.0, 1.0)})
    outcomes = []
    for seed in (1, 1, 2):
        radio = Radio(model, np.random.default_rng(seed), loss_p=0.5)
        inbox = radio.deliver({"a": [Packet("a", "b", k) for k in range(40)]}, set(links))
        outcomes.append([p.body for p in inbox.get("b", [])])
    assert outcomes[0] == outcomes[1]          # same seed, same losses
    assert 5 < len(outcomes[0]) < 35           # some lost, some delivered
    assert outcomes[0] != outcomes[2]


def test_scans_only_for_robots_that_moved():
    a = Scripted("robot_1", path=[(1.0, 3.0), (3.0, 3.0)])
    engine = run({"robot_1": a, OPERATOR: Scripted(OPERATOR)}, {"robot_1": (1.0, 3.0), OPERATOR: (1.0, 1.0)}, steps=4)
    scans = [o.scan is not None for o in a.observations]
    assert scans[0] is True               # first step always scans
    assert sum(scans) < len(scans)        # not every step: 1 m of travel between scans
    assert (engine.union_map[:, 61:] == -1).all()   # nothing seen behind the wall

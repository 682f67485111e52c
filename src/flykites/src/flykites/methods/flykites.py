"""``flykites``: the paper's method (spread mode, relay mode, transitions).

Options select the baselines of section V-C, which share the same agents
wherever the paper's definition allows (see :mod:`flykites.methods`).
"""

from typing import Any, Dict

from ..agents.interface import MissionSetup
from ..agents.operator import FlyKitesOperator
from ..agents.robot import FlyKitesRobot
from ..config import Config


def build_flykites(setup: MissionSetup, config: Config, operator_name: str, **options: Any) -> Dict[str, Any]:
    agents: Dict[str, Any] = {name: FlyKitesRobot(name, setup, config) for name in setup.robots}
    agents[operator_name] = FlyKitesOperator(setup, config, move=options.get("operator_moves", True))
    return agents

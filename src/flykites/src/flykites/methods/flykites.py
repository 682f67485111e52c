"""``flykites``: the paper's method (spread mode, relay mode, transitions).

Options select the baselines of section V-C, which share the same agents
wherever the paper's definition allows (see :mod:`flykites.methods`).
"""

from typing import Any, Dict, Optional, Tuple

from ..agents.interface import MissionSetup
from ..agents.operator import FlyKitesOperator
from ..agents.robot import FlyKitesRobot
from ..agents.task_desk import DeskOptions
from ..config import Config
from ..nav import GraphPool

# The paper's baselines (V-C) as switches of the same agents.
VARIANTS: Dict[str, DeskOptions] = {
    "flykites": DeskOptions(),
    "sep": DeskOptions(serve_after_exploration=True),        # serve requests only after exploration
    "op-dm": DeskOptions(chains=False),                        # the operator walks to the robot, no chain
    "op-sta": DeskOptions(operator_moves=False),               # the operator never moves
    "no-dt": DeskOptions(direct_transition=False),             # no relay-to-relay transition
}


def build_flykites(setup: MissionSetup, config: Config, operator_name: str, variant: str = "flykites",
                   script: Optional[Dict[int, Tuple[float, float]]] = None, **options: Any) -> Dict[str, Any]:
    """Agents of FlyKites or of one of its baselines.

    ``script`` is the scripted human: task id -> (priority rho_k, duration T_k).
    """
    desk = VARIANTS[variant]
    graphs = GraphPool()      # agents whose maps are identical share one navigation graph
    agents: Dict[str, Any] = {name: FlyKitesRobot(name, setup, config, graphs=graphs) for name in setup.robots}
    operator = FlyKitesOperator(setup, config, move=desk.operator_moves, script=script, desk_options=desk,
                                graphs=graphs)
    # The scripted human's decisions from a fault schedule: reject or postpone a task.
    for task_id, decision in (options.get("operator_decisions") or {}).items():
        if decision == "reject":
            operator.desk.rejected[int(task_id)] = "rejected by the operator"
        else:
            operator.desk.postponed[int(task_id)] = float(decision[1])
    agents[operator_name] = operator
    return agents

"""Methods: FlyKites and the baselines, as configurations of the agents.

``build_method(name, setup, config, operator_name, seed=...)`` returns the
agents (name -> agent) for a mission; ``link_model_for`` the communication
model the method runs under.
"""

from typing import Any, Callable, Dict

from ..agents.interface import MissionSetup
from ..comm import LineOfSightModel, LinkModel, UnlimitedModel
from ..config import Config
from ..grid import Grid


def _full_comm(setup: MissionSetup, config: Config, operator_name: str, **_: Any):
    from .full_comm import build_full_comm
    return build_full_comm(setup, config, operator_name)


def _variant(name: str) -> Callable[..., Dict[str, Any]]:
    def build(setup: MissionSetup, config: Config, operator_name: str, **options: Any):
        from .flykites import build_flykites
        return build_flykites(setup, config, operator_name, variant=name, **options)
    return build


BUILDERS: Dict[str, Callable[..., Dict[str, Any]]] = {
    "full-comm": _full_comm,
    "flykites": _variant("flykites"),
    "sep": _variant("sep"),
    "op-dm": _variant("op-dm"),
    "op-sta": _variant("op-sta"),
    "no-dt": _variant("no-dt"),
}


def available_methods():
    return sorted(BUILDERS)


def build_method(name: str, setup: MissionSetup, config: Config, operator_name: str,
                 **options: Any) -> Dict[str, Any]:
    if name not in BUILDERS:
        raise ValueError(f"unknown method {name!r} (expected one of: {', '.join(available_methods())})")
    return BUILDERS[name](setup, config, operator_name, **options)


def link_model_for(name: str, truth: Grid, config: Config) -> LinkModel:
    """``full-comm`` ignores the limit; every other method runs under Def. 1
    with the line-of-sight model of the paper (V-A)."""
    if name == "full-comm":
        return UnlimitedModel()
    return LineOfSightModel(truth, config.link_range_m)

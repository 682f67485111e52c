"""Every algorithm parameter with its unit, loaded from ``config/flykites.yaml``.

The embedded simulator and the ROS nodes load the same file the same way.
Defaults are the paper's (section V-A) where it gives a value; where it is
silent the choice is explained next to the field.
"""

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, Dict, Optional

from .errors import InputError, did_you_mean
from .yamlio import line_of, load_yaml

MIN_RESOLUTION_M = 0.01        # grid cell bounds [m]
MAX_RESOLUTION_M = 1.0
MAX_PLAN_STRIDE_CELLS = 50     # path lattice spacing bound [cells]
MAX_DT_S = 1.0                 # engine step bound [s]: the protocol's timers need finer steps


@dataclass(frozen=True)
class Config:
    """Mission parameters. Units are in the field names (``_m``, ``_s``, ``_mps``)."""

    # --- world and robots (paper V-A) ---
    resolution_m: float = 0.1            # occupancy grid cell size
    robot_radius_m: float = 0.15         # 0.3 m wide ground robot; obstacles are inflated by this
    robot_speed_mps: float = 0.6         # max linear velocity of move_base in the paper
    operator_speed_mps: float = 0.3      # walking operator
    sensor_range_m: float = 10.0         # 360 degree range sensor
    link_range_m: float = 5.0            # line-of-sight radio range (Def. 1 with the LOS model)
    return_latency_s: float = 60.0       # T_h: someone must reach the operator every T_h seconds (eq. 6)

    # --- simulation ---
    dt_s: float = 0.5                    # fixed engine step; robots move 0.3 m per step at 0.6 m/s
    scan_interval_m: float = 1.0         # re-scan after this much travel (a scan at 10 m range
                                         # changes little over 1 m; saves most of the sensing cost)
    sample_interval_s: float = 5.0       # how often coverage is recorded
    coverage_goal: float = 0.99          # mission ends when the operator holds this share of the map
    time_limit_s: float = 6000.0         # safety stop of a run
    speed_spread: float = 0.0            # each robot's true speed is the nominal one times a factor drawn
                                         # by the seed from [1 - this, 1 + this]; the agents still plan
                                         # with the nominal speed (0: off; see docs/design-choices.md,
                                         # "Start positions and seeds": without it some seeds repeat another's mission)

    # --- planning ---
    plan_stride_cells: int = 3           # path lattice spacing (0.3 m): planning graphs are 9x smaller
    frontier_min_cells: int = 4          # frontier clusters smaller than this are noise
    frontier_cluster_m: float = 3.0      # long frontiers are split into pieces of about this length
    max_plan_frontiers: int = 8          # frontiers considered by one meeting plan (the best by gain/cost)
    meeting_solver: str = "tsptw"        # "tsptw" (two TSPTW in sequence, default) or "mip" (exact CP-SAT)
    planner_time_cap_s: float = 2.0      # safety cap of one meeting-planner call; calls stop by
                                         # themselves in ~15 ms, and a cap that is never hit keeps
                                         # runs reproducible bit for bit (a hit cap depends on load)
    min_meeting_gap_s: float = 20.0      # shortest useful time between two meetings of a pair
    relax_for_far_frontiers: bool = True  # stretch a meeting's deadline to the nearest frontier when
                                         # none fits before t + T^_h (not in the paper, see coordination)
    messenger_slack_s: float = math.inf  # the messenger's return (eq. 6) is due this long after t + T^_h
                                         # at the latest (at once if it cannot make that): 0 is the strict
                                         # bound; inf lets the route put it anywhere (see docs/design-choices.md)
    spare_visits: bool = False           # a robot with nothing to explore before its meeting visits the
                                         # operator if that fits (not in the paper; off: see docs/design-choices.md)
    home_when_explored: bool = True      # a robot whose own map has no frontier left drops its ring
                                         # meetings and goes home (not in the paper; see docs/design-choices.md)
    near_frontier_m: float = 0.0         # between meetings, a frontier this near (by way) comes before the
                                         # allotted ones while no task is open and the next event still
                                         # fits (not in the paper; 0: off; 20 helps spread mode only,
                                         # see docs/design-choices.md)
    task_news_goes_home: bool = True     # a pair holding news of a task the operator has not heard of
                                         # sends its messenger at once (not in the paper; see docs/design-choices.md)
    meeting_wait_s: float = 40.0         # wait limit for a partner that does not show up
    nav_slack: float = 1.15              # travel-time estimates are multiplied by this for safety
    nav_cache_fleet_mb: float = 256.0    # cached distance fields of the whole fleet (MiB); each agent
                                         # keeps at most min(8, this / N) (memory of large fleets)

    # --- operator and tasks ---
    operator_interaction_s: float = 10.0  # T2: scripted operator's time to confirm a task
    max_relay_fraction: float = 0.5      # III-B3 (I): the operator walks along the chain when a task
                                         # would take more than this share of the free robots, so
                                         # more robots keep exploring (the paper moves it when L_k > N-1)
    walk_when_sooner: bool = False       # the operator walks to a task robot itself (no chain) when that
                                         # links it sooner than the chain would stand (not in the paper;
                                         # off by default; see docs/design-choices.md)
    walk_margin_s: float = 0.0           # with walk_when_sooner: walk also when that links the task robot
                                         # at most this much later than the chain [s] (not in the paper)
    operator_step_m: float = 12.0        # III-B3 (II): how far the operator walks toward the fleet per update
    task_visibility_m: float = 10.0      # a task is discovered when seen within sensor range

    def validate(self, source: str = "<config>",
                 lines: Optional[Dict[Any, int]] = None) -> "Config":
        """Check ranges; raise :class:`InputError` naming the field (and line)."""
        def where(name: str) -> Optional[int]:
            return line_of(lines, (name,)) if lines else None

        positive = [f.name for f in fields(self)
                    if f.name not in ("coverage_goal", "meeting_solver", "nav_slack", "max_relay_fraction",
                                      "messenger_slack_s", "near_frontier_m", "speed_spread", "walk_margin_s")
                    and f.type not in ("bool", bool)]
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and (math.isnan(value) or
                                             math.isinf(value) and f.name != "messenger_slack_s"):
                raise InputError(source, f"must be a finite number, got {value!r}", line=where(f.name),
                                 field=f.name)
        for name in positive:
            value = getattr(self, name)
            if not value > 0:
                raise InputError(source, f"must be > 0, got {value!r}", line=where(name), field=name)
        if not 0.0 < self.coverage_goal <= 1.0:
            raise InputError(source, "must be in (0, 1]", field="coverage_goal",
                             line=where("coverage_goal"))
        if not 0.0 < self.max_relay_fraction <= 1.0:
            raise InputError(source, "must be in (0, 1]", field="max_relay_fraction",
                             line=where("max_relay_fraction"))
        if not self.messenger_slack_s >= 0.0:
            raise InputError(source, "must be >= 0", field="messenger_slack_s",
                             line=where("messenger_slack_s"))
        if not self.near_frontier_m >= 0.0:
            raise InputError(source, "must be >= 0 (0: off)", field="near_frontier_m",
                             line=where("near_frontier_m"))
        if not self.walk_margin_s >= 0.0:
            raise InputError(source, "must be >= 0", field="walk_margin_s",
                             line=where("walk_margin_s"))
        if not 0.0 <= self.speed_spread < 0.5:
            raise InputError(source, "must be in [0, 0.5) (0: off)", field="speed_spread",
                             line=where("speed_spread"))
        if self.nav_slack < 1.0:
            raise InputError(source, "must be >= 1", field="nav_slack",
                             line=where("nav_slack"))
        if not MIN_RESOLUTION_M <= self.resolution_m <= MAX_RESOLUTION_M:
            # finer grids cost memory and time as 1 / cell^2; coarser ones cannot hold a corridor
            raise InputError(source, f"must be in [{MIN_RESOLUTION_M:g}, {MAX_RESOLUTION_M:g}] m (one grid cell), "
                                     f"got {self.resolution_m!r}", field="resolution_m", line=where("resolution_m"))
        if self.dt_s > MAX_DT_S:
            # The protocol's timers count in steps of this size: the chain's
            # heartbeat breaks after 1.6 s without a ping (agents/task_desk.py).
            raise InputError(source, f"must be at most {MAX_DT_S:g} s (one engine step), got {self.dt_s!r}",
                             field="dt_s", line=where("dt_s"))
        if self.plan_stride_cells > MAX_PLAN_STRIDE_CELLS:
            raise InputError(source, f"must be at most {MAX_PLAN_STRIDE_CELLS} cells, got {self.plan_stride_cells}",
                             field="plan_stride_cells", line=where("plan_stride_cells"))
        if self.meeting_solver not in ("tsptw", "mip"):
            raise InputError(source, "expected 'tsptw' or 'mip'", field="meeting_solver",
                             line=where("meeting_solver"))
        return self

    def replace(self, **changes: Any) -> "Config":
        return dataclasses.replace(self, **changes).validate()

    @property
    def plan_stride_m(self) -> float:
        return self.plan_stride_cells * self.resolution_m


def load_config(path: Optional[str] = None, **overrides: Any) -> Config:
    """Load a YAML config (flat mapping of field names; or nested under ``flykites:``).

    Unknown keys and wrong types are errors that name the line.
    """
    values: Dict[str, Any] = {}
    lines: Dict[Any, int] = {}
    source = path or "<defaults>"
    if path is not None:
        data, raw_lines = load_yaml(path)
        prefix: tuple = ()
        if isinstance(data, dict) and set(data) == {"flykites"}:
            data = data["flykites"]
            prefix = ("flykites",)
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise InputError(path, "expected a mapping of parameter names to values", line=1)
        lines = {k[len(prefix):]: v for k, v in raw_lines.items() if k[:len(prefix)] == prefix}
        known = {f.name: f for f in fields(Config)}
        for key, value in data.items():
            if key not in known:
                raise InputError(path, f"unknown parameter{did_you_mean(key, known)} "
                                       f"(expected one of: {', '.join(sorted(known))})",
                                 line=line_of(lines, (key,)), field=str(key))
            values[key] = _coerce(path, lines, key, value, known[key].type)
    values.update(overrides)
    try:
        config = Config(**values)
    except TypeError as exc:
        raise InputError(source, str(exc)) from None
    return config.validate(source, lines)


def _coerce(path: str, lines: Dict[Any, int], key: str, value: Any, type_name: Any) -> Any:
    expected = type_name if isinstance(type_name, str) else getattr(type_name, "__name__", str(type_name))
    line = line_of(lines, (key,))
    if expected == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(path, f"expected a number, got {value!r}", line=line, field=key)
        return float(value)
    if expected == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(path, f"expected a whole number, got {value!r}", line=line, field=key)
        return value
    if expected == "bool":
        if not isinstance(value, bool):
            raise InputError(path, f"expected true or false, got {value!r}", line=line, field=key)
        return value
    if expected == "str":
        if not isinstance(value, str):
            raise InputError(path, f"expected a string, got {value!r}", line=line, field=key)
        return value
    return value


def config_to_dict(config: Config) -> Dict[str, Any]:
    return dataclasses.asdict(config)


__all__ = ["Config", "load_config", "config_to_dict"]

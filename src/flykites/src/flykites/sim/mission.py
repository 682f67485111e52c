"""Set up and run one mission in the embedded simulator; compute its metrics."""

import dataclasses
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from ..agents.interface import OPERATOR, MissionSetup, robot_name
from ..config import Config
from ..mapping import reachable_mask
from ..methods import build_method, link_model_for
from ..world.model import World
from ..world.tasks import TaskSpec
from .engine import Engine
from .metrics import compute_metrics
from .recorder import Recorder, Trace
from .task_monitor import TaskMonitor


@dataclass
class MissionResult:
    metrics: Dict[str, Any]
    trace: Trace
    engine: Engine
    world: World
    reachable: np.ndarray
    tasks: List[TaskSpec]


def make_setup(world: World, robots: int, config: Config) -> MissionSetup:
    return MissionSetup(grid_shape=world.truth.data.shape, resolution=world.truth.resolution,
                        origin=world.truth.origin,
                        robots=tuple(robot_name(i) for i in range(1, robots + 1)),
                        start=world.operator_start)


def run_mission(world: World, method: str = "flykites", robots: int = 8, seed: int = 0,
                config: Optional[Config] = None, tasks: Sequence[TaskSpec] = (),
                time_limit_s: Optional[float] = None, progress: bool = False,
                method_options: Optional[Dict[str, Any]] = None,
                on_step: Optional[Callable[[Engine], None]] = None,
                faults: Optional[Any] = None) -> MissionResult:
    """Run ``method`` on ``world`` until the operator holds the map and every
    task is finished (done or reported unservable), or the time limit.

    Deterministic for a given (world, method, robots, seed, config, tasks).
    A KeyboardInterrupt during the mission raises :class:`MissionInterrupted`,
    which carries the mission up to then.
    """
    config = config or Config()
    limit = time_limit_s if time_limit_s is not None else config.time_limit_s
    from .faults import BlockedPath, OperatorPostpone, OperatorReject, as_injector
    injector = as_injector(faults)
    if injector is not None and injector.schedule.of_type(BlockedPath):
        world = dataclasses.replace(world, truth=world.truth.copy())   # blocked paths edit the truth
    setup = make_setup(world, robots, config)
    options = dict(method_options or {})
    options.setdefault("script", {t.id: (t.priority, t.duration_s) for t in tasks})
    if injector is not None:
        options.setdefault("operator_decisions", {
            f.task: ("reject" if isinstance(f, OperatorReject) else ("postpone", f.delay_s))
            for f in injector.schedule.faults if isinstance(f, (OperatorReject, OperatorPostpone))})
    agents = build_method(method, setup, config, OPERATOR, seed=seed, **options)
    # The seed moves and shuffles the start spots (seed 0 keeps the file's) besides the radio's random choices.
    starts = dict(zip(setup.robots, world.start_positions(robots, config.robot_radius_m, seed=seed)))
    starts[OPERATOR] = world.operator_start
    reachable = reachable_mask(world.truth, world.operator_start, config.robot_radius_m)
    engine = Engine(world.truth, agents, starts, config, link_model_for(method, world.truth, config),
                    tasks=[(t.id, t.location) for t in tasks], rng_seed=seed)
    recorder = Recorder(engine.order, reachable, config.sample_interval_s,
                        coverage_goal=config.coverage_goal)
    monitor = TaskMonitor(list(tasks), engine.radio.model, config)
    engine.observers.append(recorder)
    engine.observers.append(monitor)
    if on_step is not None:
        engine.observers.append(on_step)
    wall0 = time.perf_counter()
    bar = _Progress(limit, enabled=progress, label=f"{world.name}/{method}/seed{seed}")
    interrupt: Optional[KeyboardInterrupt] = None
    try:
        while engine.time_s < limit:
            if injector is not None:
                injector.before_step(engine)
            engine.step()
            if recorder.operator_map_time_s is not None and monitor.all_finished(engine):
                break
            bar.update(engine.time_s, recorder.fleet_cov, recorder.operator_cov)
    except KeyboardInterrupt as exc:     # Ctrl-C (or SIGTERM made one by the caller): keep what there is
        interrupt = exc
    try:
        if interrupt is not None:
            recorder(engine)             # the events of the last (perhaps partial) step
        recorder.sample(engine)
        wall = time.perf_counter() - wall0
        bar.close(engine.time_s, recorder.fleet_cov, recorder.operator_cov)
        metrics = compute_metrics(world=world, method=method, robots=robots, seed=seed, config=config,
                                  engine=engine, recorder=recorder, monitor=monitor,
                                  reachable=reachable, wall_s=wall)
        metrics["faults"] = mission_faults(injector, recorder.trace.events)
    except Exception:
        if interrupt is None:
            raise
        raise interrupt from None        # the stopped mission cannot be summed up: a plain interrupt
    result = MissionResult(metrics, recorder.trace, engine, world, reachable, list(tasks))
    if interrupt is not None:
        metrics["interrupted"] = True
        metrics["interrupted_at_s"] = round(engine.time_s, 2)
        raise MissionInterrupted(result, interrupt) from interrupt
    return result


def mission_faults(injector: Any, events: Sequence[Any]) -> List[Dict[str, Any]]:
    """``metrics.json``'s ``faults``: what the injector did (timed and radio
    faults) and the operator's scripted decisions (``operator_reject``,
    ``operator_postpone``, with their ``task``; a postponement also its
    ``delay_s``), in time order.  A decision acts when the operator receives
    the task: its ``time_s`` is then (for a rejection, when the operator
    rejected it); null when the task never reached the operator."""
    if injector is None:
        return []
    from .faults import OperatorPostpone, OperatorReject
    received: Dict[int, float] = {}
    rejected: Dict[int, float] = {}
    for ev in events:
        if ev.agent != OPERATOR or ev.get("task_id") is None:
            continue
        table = received if ev.kind == "task_received" else rejected if ev.kind == "task_rejected" else None
        if table is not None:
            table.setdefault(int(ev.get("task_id")), ev.time_s)
    out = injector.event_dicts()
    for f in injector.schedule.faults:
        if isinstance(f, OperatorReject):
            out.append({"time_s": rejected.get(f.task), "type": f.type, "robot": None, "task": f.task})
        elif isinstance(f, OperatorPostpone):
            out.append({"time_s": received.get(f.task), "type": f.type, "robot": None, "task": f.task,
                        "delay_s": f.delay_s})
    out.sort(key=lambda e: (e["time_s"] is None, e["time_s"] or 0.0))   # stable: injection order kept
    return out


class MissionInterrupted(KeyboardInterrupt):
    """A mission stopped by Ctrl-C (or a signal turned into one): ``result``
    holds the mission up to then, its metrics marked ``interrupted`` with the
    simulated time reached (``interrupted_at_s``); ``cause`` is the original
    exception.  A KeyboardInterrupt, so callers that do not look at the
    result stop as before."""

    def __init__(self, result: MissionResult, cause: BaseException) -> None:
        super().__init__(f"mission interrupted at {result.engine.time_s:.1f} s")
        self.result = result
        self.cause = cause

    def __reduce__(self):
        # sent between processes (a compare worker) as a plain interrupt, without the mission
        return (KeyboardInterrupt, self.args)


class _Progress:
    """A one-line progress bar on stderr (simulated time, coverage)."""

    def __init__(self, total_s: float, enabled: bool, label: str) -> None:
        self.total = total_s
        self.enabled = enabled and sys.stderr is not None
        self.label = label
        self.next_wall = 0.0

    def update(self, now_s: float, fleet: float, operator: float) -> None:
        if not self.enabled:
            return
        wall = time.perf_counter()
        if wall < self.next_wall:
            return
        self.next_wall = wall + 0.25
        self._draw(now_s, fleet, operator, "\r")

    def _draw(self, now_s: float, fleet: float, operator: float, end: str) -> None:
        width = 24
        frac = min(1.0, operator)
        filled = int(round(frac * width))
        bar = "#" * filled + "-" * (width - filled)
        sys.stderr.write(f"{end}{self.label} [{bar}] t={now_s:7.1f}s fleet {fleet * 100:5.1f}% "
                         f"operator {operator * 100:5.1f}%")
        sys.stderr.flush()

    def close(self, now_s: float, fleet: float, operator: float) -> None:
        if self.enabled:
            self._draw(now_s, fleet, operator, "\r")
            sys.stderr.write("\n")
            sys.stderr.flush()

"""Soak testing: many seeded missions with injected faults, watched for failures.

Each run is one ``flykites`` mission on one world with one seed, under a fault
schedule (a file, or :func:`flykites.sim.faults.random_faults` seeded by the
run's seed), in a worker process of its own pool.  A :class:`SoakWatch`
observer looks at the true state after every engine step and reports:

* ``deadlock``: for ``deadlock_s`` (300 s) of mission time before the mission
  ended, neither the fleet's union map gained a known cell nor did any live
  robot get more than 0.5 m from where it stood at the start of that stretch.
* ``raised``: the run raised an exception (or its worker process died).
* ``lost_map_data``: the operator's known area shrank between two samples; or,
  at the end, the operator lacks more than ``lost_tolerance_m2`` of free cells
  that a robot still alive at the end held at a meeting at least ``grace_s``
  before the end.  This approximates "data that reached a meeting never
  reached the operator": data of a meeting is allowed ``grace_s`` (default
  300 s = 5 T_h) to travel to the operator, and only cells that are free in
  the final truth and in the final reachable area count.
* ``unserved_task``: a task without ``completed_s`` whose robot is alive at
  the end and whose reason is the default "not served before the mission
  ended" (nobody declared it unservable) or "the task robot ... was lost"
  (the operator gave it up, wrongly since the robot lives), counted only
  when the method's operator serves tasks (``serves_tasks``); otherwise such
  tasks are listed as ``tasks_not_served``.  The task of a robot that died
  is not servable (nobody needs help there); it is listed in the details.

Not a failure by itself, each run also counts its ``early_ends``: tasks the
operator declared done while the true chain (Def. 2, the task monitor) had
not yet held them for T_k.  Such a task is served only if its chain happens
to stand long enough after the operator's word; otherwise it ends as an
``unserved_task`` or a ``deadlock``.

The injector is handed to ``run_mission(faults=...)`` and also runs as an
engine observer next to the watch; it applies each fault once, so whichever
comes first acts.  While the mission runner ignores ``faults``, a fault acts
right after the motion of its step instead of before it, a shift of one step
(0.5 s) that does not matter here.
"""

import json
import math
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..agents.interface import OPERATOR
from ..agents.lost_robots import is_provisional
from ..errors import InputError
from ..outputs import write_json, write_text
from .task_monitor import DEAD_TASK_ROBOT

FAILURE_KINDS = ("deadlock", "raised", "lost_map_data", "unserved_task")
DEFAULT_UNSERVED = "not served before the mission ended"   # metrics' reason when nobody gave one
FAULT_WINDOW_S = 1500.0          # random faults strike within this much of the start
MOVE_M = 0.5                  # a robot that got this far from its mark made progress
CHECK_S = 5.0                 # the watch samples every 5 s of mission time


@dataclass(frozen=True)
class RunSpec:
    """One soak run (picklable: it crosses to a worker process)."""

    world: str
    seed: int
    faults: str = "random"            # "random" or a fault file
    robots: int = 8
    time_limit_s: float = 6000.0
    deadlock_s: float = 300.0
    grace_s: float = 300.0
    lost_tolerance_m2: float = 1.0
    random_tasks: int = 3              # tasks placed when the world has no task file
    config_path: Optional[str] = None  # YAML parameter file (None: the defaults)
    trace_dir: Optional[str] = None    # where a failed run (or one with early ends) keeps its trace


@dataclass
class RunResult:
    """What one run showed; ``failures`` holds kinds of :data:`FAILURE_KINDS`."""

    world: str
    seed: int
    failures: List[str] = field(default_factory=list)
    details: Dict[str, str] = field(default_factory=dict)
    completed: bool = False
    sim_s: float = 0.0
    wall_s: float = 0.0
    operator_coverage: float = 0.0
    longest_stall_s: float = 0.0
    missing_m2: float = 0.0
    tasks: int = 0
    tasks_not_served: int = 0
    early_ends: int = 0                # tasks the operator declared done before the true chain held T_k
    injected: List[Dict[str, Any]] = field(default_factory=list)
    trace: Optional[str] = None        # folder of the kept trace (failed runs and early ends; see keep_trace)


@dataclass
class SoakReport:
    runs: List[RunResult]
    wall_s: float
    settings: Dict[str, Any]

    @property
    def counts(self) -> Dict[str, int]:
        """Runs showing each failure kind (a run may show several)."""
        return {kind: sum(1 for r in self.runs if kind in r.failures) for kind in FAILURE_KINDS}

    @property
    def failed_runs(self) -> int:
        return sum(1 for r in self.runs if r.failures)

    def to_dict(self) -> Dict[str, Any]:
        return {"settings": self.settings, "wall_s": round(self.wall_s, 2), "runs_total": len(self.runs),
                "runs_failed": self.failed_runs, "counts": self.counts,
                "runs": [asdict(r) for r in self.runs]}


# ----------------------------------------------------------------------------- the watch

class SoakWatch:
    """Engine observer that detects deadlocks and lost map data (module docstring).

    Args:
        deadlock_s: a stall this long (s) is a deadlock.
        grace_s: time (s) a meeting's data may take to reach the operator.
        lost_tolerance_m2: missing area (m^2) that still counts as delivered.
    """

    def __init__(self, deadlock_s: float = 300.0, grace_s: float = 300.0,
                 lost_tolerance_m2: float = 1.0) -> None:
        self.deadlock_s = deadlock_s
        self.grace_s = grace_s
        self.lost_tolerance_m2 = lost_tolerance_m2
        self.next_check_s = 0.0
        self.mark_s = 0.0                      # start of the current stretch without progress
        self.marks: Dict[str, Tuple[float, float]] = {}
        self.union_known = -1
        self.longest_stall_s = 0.0
        self.deadlock_at_s: Optional[float] = None
        self.operator_known = -1
        self.shrank: List[Tuple[float, int, int]] = []    # (time, before, after) known cells
        self._recorder: Any = None
        self._monitor: Any = None
        self._seen_events = 0
        self.early_ends: List[Tuple[float, int]] = []   # (time, task id) declared done before Def. 2 held
        # robot -> [(time, packed free mask)] of its map at its meetings (pruned, see _snapshot)
        self.snapshots: Dict[str, List[Tuple[float, np.ndarray]]] = {}

    def __call__(self, engine: Any) -> None:
        now = engine.time_s
        self._read_events(engine, now)
        if now + 1e-9 < self.next_check_s:
            return
        self.next_check_s = now + CHECK_S
        self._progress(engine, now)
        operator = engine.agents.get(OPERATOR)
        if operator is not None and hasattr(operator, "known_map"):
            known = int(np.count_nonzero(operator.known_map() != -1))
            if known < self.operator_known:
                self.shrank.append((now, self.operator_known, known))
            self.operator_known = known

    def _progress(self, engine: Any, now: float) -> None:
        union = int(np.count_nonzero(engine.union_map != -1))
        robots = {n: b.xy for n, b in engine.bodies.items() if b.is_robot and b.alive}
        moved = any(n not in self.marks or math.hypot(xy[0] - self.marks[n][0], xy[1] - self.marks[n][1]) > MOVE_M
                    for n, xy in robots.items())
        if union > self.union_known or moved:
            self.union_known = union
            self.marks = robots
            self.mark_s = now
            return
        stall = now - self.mark_s
        self.longest_stall_s = max(self.longest_stall_s, stall)
        if stall >= self.deadlock_s and self.deadlock_at_s is None:
            self.deadlock_at_s = self.mark_s

    def _read_events(self, engine: Any, now: float) -> None:
        """The agents' new trace events: snapshot maps at meetings (lost map
        data) and note tasks the operator ends before Def. 2 held (early ends)."""
        if self._recorder is None:
            from .recorder import Recorder
            found = [o for o in engine.observers if isinstance(o, Recorder)]
            if not found:
                return
            self._recorder = found[0]
            from .task_monitor import TaskMonitor
            self._monitor = next((o for o in engine.observers if isinstance(o, TaskMonitor)), None)
        events = self._recorder.trace.events
        for ev in events[self._seen_events:]:
            if ev.kind in ("meeting", "spontaneous_meeting") and ev.agent in engine.agents:
                self._snapshot(ev.agent, now, engine.agents[ev.agent].known_map())
            elif ev.kind == "task_done" and ev.agent == OPERATOR and self._monitor is not None:
                tid = dict(ev.data).get("task_id")
                truth = self._monitor.tasks.get(tid)
                if truth is not None and truth.completed_s is None:
                    self.early_ends.append((now, tid))
        self._seen_events = len(events)

    def _snapshot(self, name: str, now: float, grid: np.ndarray) -> None:
        """Keep every snapshot younger than ``grace_s`` and the newest older one:
        whatever the end time, the newest snapshot at least ``grace_s`` before
        it is kept."""
        shots = self.snapshots.setdefault(name, [])
        shots.append((now, np.packbits(grid == 0, axis=None)))
        old = [k for k, (t, _) in enumerate(shots) if t <= now - self.grace_s]
        if len(old) > 1:
            del shots[:old[-1]]

    def missing_cells(self, engine: Any, reachable: np.ndarray) -> np.ndarray:
        """Free cells (bool, grid shape) that live robots held at a meeting at
        least ``grace_s`` before now and that the operator does not know free."""
        shape = engine.truth.data.shape
        union = np.zeros(shape, dtype=bool)
        end = engine.time_s
        for name, shots in self.snapshots.items():
            body = engine.bodies.get(name)
            if body is None or not body.alive:
                continue
            ready = [bits for t, bits in shots if t <= end - self.grace_s]
            if ready:
                union |= np.unpackbits(ready[-1], count=union.size).reshape(shape).astype(bool)
        operator = engine.agents.get(OPERATOR)
        op_free = operator.known_map() == 0 if operator is not None else np.zeros(shape, dtype=bool)
        return union & reachable & (engine.truth.data == 0) & ~op_free


# ----------------------------------------------------------------------------- one run

def _tasks_for(world_path: str, world: Any, count: int, seed: int) -> List[Any]:
    from ..world.tasks import load_tasks, random_tasks, tasks_file_beside
    beside = tasks_file_beside(world_path)
    if beside is not None:
        return load_tasks(beside, world)
    for k in range(count, 0, -1):
        try:
            return random_tasks(world, k, seed=seed)
        except InputError:
            continue
    return []


def schedule_for(spec: RunSpec) -> Any:
    """The run's fault schedule: the file, or random faults seeded by the run's
    seed within the first FAULT_WINDOW_S of the mission (while it explores)."""
    from .faults import load_faults, random_faults
    if spec.faults == "random":
        return random_faults(spec.seed, spec.robots, min(FAULT_WINDOW_S, spec.time_limit_s / 2.0))
    return load_faults(spec.faults)


def run_one(spec: RunSpec) -> RunResult:
    """Run and judge one soak run; never raises (an exception is a ``raised`` failure)."""
    from ..config import load_config
    from ..world.model import load_world
    from .faults import FaultInjector, check_schedule, combine_observers
    from .mission import run_mission
    out = RunResult(world=spec.world, seed=spec.seed)
    wall0 = time.perf_counter()
    watch = SoakWatch(spec.deadlock_s, spec.grace_s, spec.lost_tolerance_m2)
    try:
        world = load_world(spec.world)
        tasks = _tasks_for(spec.world, world, spec.random_tasks, spec.seed)
        schedule = schedule_for(spec)
        check_schedule(schedule, spec.robots, world, [t.id for t in tasks])
        injector = FaultInjector(schedule)
        result = run_mission(world, method="flykites", robots=spec.robots, seed=spec.seed, tasks=tasks,
                             config=load_config(spec.config_path), time_limit_s=spec.time_limit_s, faults=injector,
                             on_step=combine_observers(injector, watch))
        out.injected = injector.event_dicts()
        judge(out, result, watch)
        if spec.trace_dir and (out.failures or out.early_ends):
            try:
                out.trace = keep_trace(spec, result, out)
            except (OSError, TypeError, ValueError) as exc:   # the verdict stands; only the trace is missing
                out.details["trace"] = f"not kept: {exc}"
    except Exception as exc:  # the soak's job is to catch any failure
        out.failures.append("raised")
        out.details["raised"] = f"{type(exc).__name__}: {exc}"
        out.details["traceback"] = "".join(traceback.format_exc().splitlines(True)[-6:])
    out.wall_s = round(time.perf_counter() - wall0, 2)
    return out


def keep_trace(spec: RunSpec, result: Any, out: RunResult) -> str:
    """Write a run's trace where a researcher looks first when it failed:
    ``<trace_dir>/<world file name>-<seed>/`` with ``metrics.json``, ``faults.json``
    (the faults as injected), ``events.jsonl`` and ``trajectories.npz``
    (:mod:`flykites.sim.trace_files`; ``flykites diverge`` compares two such
    folders, e.g. the same run before and after a fix).  Returns the folder."""
    from .trace_files import write_trace_files
    folder = os.path.join(spec.trace_dir, f"{os.path.basename(spec.world)}-{spec.seed}")
    os.makedirs(folder, exist_ok=True)
    for name, data in (("metrics.json", result.metrics), ("faults.json", out.injected)):
        write_json(os.path.join(folder, name), data)
    write_trace_files(folder, result.trace)
    return folder


def judge(out: RunResult, result: Any, watch: SoakWatch) -> None:
    """Fill ``out`` from a finished mission and its watch."""
    m = result.metrics
    engine = result.engine
    out.completed = m["operator_map_time_s"] is not None
    out.sim_s = float(m["sim_s"])
    out.operator_coverage = float(m["operator_coverage"])
    out.longest_stall_s = round(watch.longest_stall_s, 1)
    if watch.deadlock_at_s is not None:
        out.failures.append("deadlock")
        out.details["deadlock"] = (f"no progress from t={watch.deadlock_at_s:.0f} s for "
                                   f"{watch.longest_stall_s:.0f} s")
    res = engine.truth.resolution
    missing = watch.missing_cells(engine, result.reachable)
    out.missing_m2 = round(float(missing.sum()) * res * res, 2)
    lost = []
    if watch.shrank:
        t, before, after = watch.shrank[0]
        lost.append(f"operator map shrank at t={t:.0f} s ({before} -> {after} known cells)")
    if out.missing_m2 > watch.lost_tolerance_m2:
        lost.append(f"operator lacks {out.missing_m2:.1f} m^2 held by live robots at meetings "
                    f">= {watch.grace_s:.0f} s before the end")
    if lost:
        out.failures.append("lost_map_data")
        out.details["lost_map_data"] = "; ".join(lost)
    out.tasks = len(m["tasks"])
    out.early_ends = len(watch.early_ends)
    if watch.early_ends:
        out.details["early_ends"] = "operator declared done before the true chain held T_k: " + ", ".join(
            f"task {tid} at t={t:.1f} s" for t, tid in watch.early_ends)
    # A task is servable while its robot lives: one left with the default
    # reason, or given up because its robot was presumed lost although it
    # is alive, is a failure; the task of a robot that died is not.
    alive = {n for n, b in engine.bodies.items() if b.alive}
    left, moot = [], []
    for t in m["tasks"]:
        reason = t.get("unservable_reason", DEFAULT_UNSERVED)
        if t["completed_s"] is None and reason == DEAD_TASK_ROBOT:
            moot.append(t["id"])
            continue
        if t["completed_s"] is not None or not (reason == DEFAULT_UNSERVED or is_provisional(reason)):
            continue
        robot = t.get("robot")
        (moot if robot is not None and robot not in alive else left).append(t["id"])
    if moot:
        out.details["task_robot_dead"] = f"tasks {moot}: their robot died (not servable)"
    out.tasks_not_served = len(left)
    if left and getattr(engine.agents.get(OPERATOR), "serves_tasks", False):
        out.failures.append("unserved_task")
        out.details["unserved_task"] = f"tasks {left} neither done nor declared unservable"


# ----------------------------------------------------------------------------- many runs

def soak(seeds: Union[int, Sequence[int]], worlds: Sequence[str], faults: str = "random",
         out: Optional[str] = None, workers: int = 2, time_limit_s: float = 6000.0,
         robots: int = 8, deadlock_s: float = 300.0, grace_s: float = 300.0,
         random_tasks: int = 3, progress: bool = False, config_path: Optional[str] = None) -> SoakReport:
    """Run every (world, seed) pair under faults and report failures.

    Args:
        seeds: a count N (seeds 0..N-1) or the seeds themselves.
        worlds: world files (.world, .yaml, .png, .pgm; images at 0.1 m/pixel).
        faults: "random" (seeded per run) or a fault file used by every run.
        out: folder for ``soak.json`` and ``soak.md`` (created; files replaced),
            and ``traces/<world file name>-<seed>/`` for each failed run or run with an
            early end (:func:`keep_trace`).
        workers: worker processes; 0 runs everything in this process.
        time_limit_s: mission time limit of each run (s).
        config_path: YAML parameter file for every run (None: the defaults).

    Raises:
        InputError: a world, the fault file or the parameter file cannot be
            used (checked before any run).
    """
    from ..config import load_config
    from ..world.model import load_world
    from .faults import check_schedule, load_faults
    seed_list = list(range(int(seeds))) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not worlds:
        raise InputError("<cli>", "expected at least one world", field="--worlds")
    schedule = load_faults(faults) if faults != "random" else None
    for path in worlds:
        world = load_world(path)
        if schedule is not None:
            # A schedule that does not fit a mission is bad input, not a failed run of the soak.
            tasks = _tasks_for(path, world, random_tasks, seed_list[0] if seed_list else 0)
            check_schedule(schedule, robots, world, [t.id for t in tasks])
    if out:
        from ..run_folder import check_output_folder
        check_output_folder(out)
    if config_path is not None:
        load_config(config_path)
    trace_dir = os.path.join(out, "traces") if out else None
    specs = [RunSpec(world=w, seed=s, faults=faults, robots=robots, time_limit_s=time_limit_s,
                     deadlock_s=deadlock_s, grace_s=grace_s, random_tasks=random_tasks,
                     config_path=config_path, trace_dir=trace_dir)
             for w in worlds for s in seed_list]
    wall0 = time.perf_counter()
    partial = None
    if out:
        # Each finished run is appended here at once: a soak stopped midway keeps its results.
        os.makedirs(out, exist_ok=True)
        partial = os.path.join(out, "soak.partial.jsonl")
        open(partial, "w", encoding="utf-8").close()
    results = _run_all(specs, workers, progress, partial)
    settings = {"seeds": seed_list, "worlds": list(worlds), "faults": faults, "workers": workers,
                "time_limit_s": time_limit_s, "robots": robots, "deadlock_s": deadlock_s,
                "grace_s": grace_s, "method": "flykites", "config_path": config_path}
    report = SoakReport(results, time.perf_counter() - wall0, settings)
    if out:
        write_report(out, report)
    return report


def _finished(result: RunResult, bar: Any, partial: Optional[str]) -> None:
    """Record one finished run: a line on the partial file, a note for a failure."""
    if partial is not None:
        with open(partial, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(asdict(result)) + "\n")
    if result.failures:
        detail = "; ".join(result.details.get(k, "") for k in result.failures)
        bar.note(f"FAILED {os.path.basename(result.world)} seed {result.seed}: "
                 f"{', '.join(result.failures)} ({detail})")
    bar.step(failed=bool(result.failures))


def _run_all(specs: List[RunSpec], workers: int, progress: bool = False,
             partial: Optional[str] = None) -> List[RunResult]:
    from ..progress import ProgressBar
    bar = ProgressBar(len(specs), enabled=progress, label="soak")
    if workers <= 0:
        out = []
        for s in specs:
            out.append(run_one(s))
            _finished(out[-1], bar, partial)
        bar.close()
        return out
    results: Dict[int, RunResult] = {}
    # Runs share nothing: each gets its own world, agents and engine in a worker
    # process, so a crash or a leak stays in that worker.
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_one, s): k for k, s in enumerate(specs)}
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                results[k] = fut.result()
            except (BrokenProcessPool, Exception) as exc:
                dead = RunResult(world=specs[k].world, seed=specs[k].seed, failures=["raised"])
                dead.details["raised"] = f"worker process failed: {type(exc).__name__}: {exc}"
                results[k] = dead
            _finished(results[k], bar, partial)
    bar.close()
    return [results[k] for k in range(len(specs))]


def write_report(out: str, report: SoakReport) -> None:
    """Write ``out/soak.json`` and ``out/soak.md``, each replaced atomically."""
    os.makedirs(out, exist_ok=True)
    write_json(os.path.join(out, "soak.json"), report.to_dict())
    write_text(os.path.join(out, "soak.md"), report_markdown(report))


def report_markdown(report: SoakReport) -> str:
    """A short Markdown summary: settings, counts per failure kind, one row per run."""
    s = report.settings
    lines = ["# Soak report", "",
             f"{len(report.runs)} runs of `{s['method']}` ({s['robots']} robots, time limit "
             f"{s['time_limit_s']:g} s, faults: {s['faults']}) on {len(s['worlds'])} world(s) with "
             f"{len(s['seeds'])} seed(s); {report.failed_runs} run(s) failed; "
             f"{report.wall_s:.0f} s wall with {s['workers']} worker(s); "
             f"{sum(r.early_ends for r in report.runs)} task(s) declared done before the true chain held T_k.", "",
             "| failure | runs |", "|---|---|"]
    lines += [f"| {kind} | {n} |" for kind, n in report.counts.items()]
    lines += ["", "| world | seed | failures | completed | sim (s) | operator cov. | longest stall (s) | "
              "missing (m^2) | tasks not served | faults | wall (s) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in report.runs:
        injected = ", ".join(f"{e['type']}{'@' + e['robot'] if e.get('robot') else ''}"
                             f"{' t=' + format(e['time_s'], '.0f') if e['time_s'] else ''}" for e in r.injected
                             if e["type"] != "path_blocked")
        lines.append(f"| {os.path.basename(r.world)} | {r.seed} | {', '.join(r.failures) or '-'} | "
                     f"{'yes' if r.completed else 'no'} | {r.sim_s:.0f} | {100 * r.operator_coverage:.1f} % | "
                     f"{r.longest_stall_s:.0f} | {r.missing_m2:.1f} | {r.tasks_not_served}/{r.tasks} | "
                     f"{injected or '-'} | {r.wall_s:.1f} |")
    details = [(r, k, v) for r in report.runs for k, v in r.details.items() if k != "traceback"]
    if details:
        lines += ["", "## Details", ""]
        lines += [f"- {os.path.basename(r.world)} seed {r.seed}, {k}: {v}" for r, k, v in details]
    kept = [r for r in report.runs if r.trace]
    if kept:
        lines += ["", "## Traces kept", "",
                  "Failed runs and runs with early ends keep their trace (metrics, faults, events, "
                  "trajectories) for `flykites diverge` and for reading:", ""]
        lines += [f"- {os.path.basename(r.world)} seed {r.seed}: `{r.trace}`" for r in kept]
    return "\n".join(lines) + "\n"


__all__ = ["FAILURE_KINDS", "RunSpec", "RunResult", "SoakReport", "SoakWatch", "soak", "run_one",
           "judge", "keep_trace", "schedule_for", "write_report", "report_markdown"]

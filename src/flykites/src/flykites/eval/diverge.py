"""Where two runs of one world and seed part, and what that did to the tasks open then.

Missions are chaotic (see :mod:`flykites.eval.paired`): a variant that acts
once sends the fleet another way, and from there every figure differs by
chance about as much as by the variant.  Up to the first moment the variant
acts, two runs of the same world, seed and tasks are one mission, step for
step.  This module finds that moment, the *parting*: the first agent event
that differs (fields in milliseconds, ``*_ms``, are wall-clock timings of
planner calls and are left out; simulated times are in seconds) or the first 1 s sample where a true position differs, whichever
comes first.  It then splits the tasks by the base run's own times:

* *before*: completed before the parting (the same in both runs);
* *open*: discovered at or before the parting and not completed by then.
  The variant's first act falls inside their service, so their change is
  the nearest thing to its direct effect, with the least chaos after it;
* *later*: discovered after the parting, where chance dominates.

The split is a reading aid, not an attribution: an open task's latency still
carries the chaos between the parting and its completion.  It answers
"where does my change first act, and did it help the task it acted in?",
which a median over whole missions cannot.

Command: ``flykites diverge BASE OTHER`` with two run folders
(``flykites run --out``) or two compare folders (every world x method x seed
both hold).
"""

import math
import os
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from ..outputs import read_json
from ..sim.trace_files import EVENTS_FILE, TRAJECTORIES_FILE, read_events, read_trajectories
from .compare import load_runs, pipe_table, task_latency
from .paired import sign_test_p

POSITION_TOLERANCE_MM = 1     # positions are stored to the millimetre


@dataclass(frozen=True)
class Parting:
    """Where two runs part.  All times in simulated seconds.

    Attributes:
        time_s: the parting, the earlier of ``event_s`` and ``moved_s``;
            None when the runs are one mission throughout.
        event_s: time of the first differing event (None: the logs agree).
        event_index: its index in both logs.
        base_event, other_event: the two events there (None past a log's end).
        moved_s: first sample time at which some agent's true position
            differs (None: the trajectories agree, or none was recorded).
        moved: the agents whose positions differ at ``moved_s``.
    """

    time_s: Optional[float]
    event_s: Optional[float] = None
    event_index: Optional[int] = None
    base_event: Optional[Dict[str, Any]] = None
    other_event: Optional[Dict[str, Any]] = None
    moved_s: Optional[float] = None
    moved: Tuple[str, ...] = ()


@dataclass(frozen=True)
class TaskEffect:
    """One task of a parted pair: ``phase`` is "before", "open" or "later";
    latencies (discovery to completion [s]) are inf for a task not completed."""

    task_id: int
    phase: str
    base_latency_s: float
    other_latency_s: float

    @property
    def change_s(self) -> float:
        """``other - base``; 0 when both are inf (neither served it)."""
        if math.isinf(self.base_latency_s) and math.isinf(self.other_latency_s):
            return 0.0
        return self.other_latency_s - self.base_latency_s


def _comparable(ev: Dict[str, Any]) -> Tuple[Any, ...]:
    data = {k: v for k, v in (ev.get("data") or {}).items() if not str(k).endswith("_ms")}
    return (ev["time_s"], ev["agent"], ev["kind"], repr(sorted(data.items())))


def first_event_difference(base: Sequence[Dict[str, Any]], other: Sequence[Dict[str, Any]]) -> Optional[int]:
    """Index of the first event that differs in time, agent, kind or data
    (wall-clock ``*_ms`` fields left out), or where one log ends first; None if equal."""
    for i, (a, b) in enumerate(zip(base, other)):
        if _comparable(a) != _comparable(b):
            return i
    if len(base) != len(other):
        return min(len(base), len(other))
    return None


def first_moved(base: Tuple[List[str], np.ndarray, np.ndarray],
                other: Tuple[List[str], np.ndarray, np.ndarray]) -> Tuple[Optional[float], Tuple[str, ...]]:
    """First common sample time at which an agent's true position differs by
    more than a millimetre, and those agents; (None, ()) if none does.

    Args:
        base, other: ``(names, times_s (T,), positions_mm (T, n, 2))`` as
            :func:`~flykites.sim.trace_files.read_trajectories` returns.
    """
    names_a, times_a, pos_a = base
    names_b, times_b, pos_b = other
    if names_a != names_b:
        raise InputError("<trajectories>", f"other agents ({names_b}, against {names_a})")
    n = min(len(times_a), len(times_b))
    same_t = np.asarray(times_a[:n]) == np.asarray(times_b[:n])
    diff = np.abs(pos_a[:n].astype(np.int64) - pos_b[:n].astype(np.int64)).max(axis=2) > POSITION_TOLERANCE_MM
    rows = np.flatnonzero(diff.any(axis=1) | ~same_t)
    if rows.size == 0:
        return None, ()
    k = int(rows[0])
    return float(min(times_a[k], times_b[k])), tuple(names_a[j] for j in np.flatnonzero(diff[k]))


def parting_of(base_dir: str, other_dir: str) -> Parting:
    """The :class:`Parting` of two run folders (each with ``events.jsonl``;
    ``trajectories.npz`` is used when both have it).

    Raises:
        InputError: a folder without an event log.
    """
    logs = []
    for folder in (base_dir, other_dir):
        path = os.path.join(folder, EVENTS_FILE)
        if not os.path.isfile(path):
            raise InputError(folder, f"no {EVENTS_FILE}: runs written before the event log existed have none; "
                                     f"run them again")
        logs.append(read_events(path))
    base, other = logs
    index = first_event_difference(base, other)
    event_s = None
    a = b = None
    if index is not None:
        a = base[index] if index < len(base) else None
        b = other[index] if index < len(other) else None
        event_s = min(float(e["time_s"]) for e in (a, b) if e is not None)
    moved_s, moved = None, ()
    paths = [os.path.join(f, TRAJECTORIES_FILE) for f in (base_dir, other_dir)]
    if all(os.path.isfile(p) for p in paths):
        try:
            moved_s, moved = first_moved(read_trajectories(paths[0]), read_trajectories(paths[1]))
        except InputError as exc:
            if exc.path != "<trajectories>":
                raise
            raise InputError(other_dir, f"{exc.message} than {base_dir}: not two runs of one mission") from None
    times = [t for t in (event_s, moved_s) if t is not None]
    return Parting(min(times) if times else None, event_s, index, a, b, moved_s, moved)


def _latency(task: Dict[str, Any]) -> float:
    """:func:`~flykites.eval.compare.task_latency`, inf for a task not completed."""
    latency = task_latency(task)
    return math.inf if latency is None else latency


def task_effects(base_metrics: Dict[str, Any], other_metrics: Dict[str, Any],
                 parted_s: Optional[float]) -> List[TaskEffect]:
    """Every task of the base run with its phase at ``parted_s`` (by the base
    run's times, which both runs share up to the parting) and both latencies.
    With ``parted_s`` None (one mission) every task is "before"."""
    theirs = {t["id"]: t for t in other_metrics.get("tasks", [])}
    out = []
    for task in base_metrics.get("tasks", []):
        found, done = task.get("discovered_s"), task.get("completed_s")
        if parted_s is None or (done is not None and done <= parted_s):
            phase = "before"
        elif found is not None and found <= parted_s:
            phase = "open"
        else:
            phase = "later"
        out.append(TaskEffect(int(task["id"]), phase, _latency(task), _latency(theirs.get(task["id"], {}))))
    return out


def _fmt_s(value: Optional[float]) -> str:
    """Signed seconds; ∞ for a task one run never completed, ±∞ where a
    sum or median meets both signs of it."""
    if value is None:
        return "—"
    if math.isnan(value):
        return "±∞"
    if math.isinf(value):
        return "+∞" if value > 0 else "-∞"
    return f"{value:+.1f}" if value else "0.0"


def _fmt_event(ev: Optional[Dict[str, Any]]) -> str:
    if ev is None:
        return "(log ends)"
    return f"{ev['agent']} {ev['kind']} at {float(ev['time_s']):.1f} s"


def describe_parting(p: Parting) -> str:
    """One line: when and how the runs part."""
    if p.time_s is None:
        return "one mission throughout (no event or position differs)"
    if p.moved_s is not None and (p.event_s is None or p.moved_s < p.event_s):
        if not p.moved:
            return f"the trajectories' sample times differ from {p.moved_s:.1f} s"
        return f"{', '.join(p.moved)} moved differently at {p.moved_s:.1f} s"
    return f"{_fmt_event(p.base_event)} / {_fmt_event(p.other_event)}"


def _sum(effects: Sequence[TaskEffect], phase: str) -> Optional[float]:
    chosen = [e.change_s for e in effects if e.phase == phase]
    return float(sum(chosen)) if chosen else None


def _phase_summary(effects: Sequence[TaskEffect], phase: str) -> str:
    changes = [e.change_s for e in effects if e.phase == phase]
    if not changes:
        return f"{phase} tasks: none"
    better = sum(1 for c in changes if c < 0)
    worse = sum(1 for c in changes if c > 0)
    with np.errstate(invalid="ignore"):
        median = float(np.median(changes))       # nan between a -inf and a +inf change: "±∞"
    spread = f" ({_fmt_s(min(changes))}..{_fmt_s(max(changes))})" if min(changes) != max(changes) else ""
    return (f"{phase} tasks: {len(changes)}, latency change per task median {_fmt_s(median)} s{spread}, "
            f"better - worse {better}-{worse}, p={sign_test_p(better, worse):.3g}")


def pair_row(seed: Any, p: Parting, effects: Sequence[TaskEffect],
             base_metrics: Dict[str, Any], other_metrics: Dict[str, Any]) -> List[str]:
    """One table row: seed, parting, first difference, open tasks and the changes."""
    finish = [math.inf if m.get("finish_time_s") is None else float(m["finish_time_s"])
              for m in (base_metrics, other_metrics)]
    opened = [str(e.task_id) for e in effects if e.phase == "open"]
    return [str(seed), "—" if p.time_s is None else f"{p.time_s:.1f}", describe_parting(p),
            ", ".join(opened) or "—", _fmt_s(_sum(effects, "open")), _fmt_s(_sum(effects, "later")),
            _fmt_s(0.0 if finish[0] == finish[1] else finish[1] - finish[0])]


TABLE_HEAD = ["seed", "parted at [s]", "first difference (base / other)", "tasks open then",
              "their latency change [s]", "later tasks' latency change [s]", "finish change [s]"]


def diverge_runs(base_dir: str, other_dir: str) -> str:
    """Markdown report of two run folders."""
    metrics = []
    for folder in (base_dir, other_dir):
        m = read_json(os.path.join(folder, "metrics.json"))
        if not isinstance(m, dict):
            raise InputError(folder, "no readable metrics.json: not a run folder (flykites run --out DIR)")
        metrics.append(m)
    p = parting_of(base_dir, other_dir)
    effects = task_effects(metrics[0], metrics[1], p.time_s)
    lines = [f"Where {other_dir} parts from {base_dir}: {describe_parting(p)}.", ""]
    lines.append(pipe_table("", TABLE_HEAD, [pair_row(metrics[0].get("seed", "?"), p, effects, *metrics)]).strip())
    lines += ["", "Per task (latency = discovery to completion; phase at the parting, by the base run):", ""]
    rows = [[str(e.task_id), e.phase, _fmt_s(e.base_latency_s).lstrip("+"), _fmt_s(e.other_latency_s).lstrip("+"),
             _fmt_s(e.change_s)] for e in effects]
    lines.append(pipe_table("", ["task", "phase", "base latency [s]", "other latency [s]", "change [s]"],
                            rows).strip())
    return "\n".join(lines) + "\n"


def _seeds_failed(skipped: Sequence[Tuple[int, str]]) -> str:
    """"seed 3 (OTHER), seed 5 (BASE)": which side's run failed for each seed left out."""
    return ", ".join(f"seed {seed} ({side})" for seed, side in skipped)


def diverge_folders(base: str, other: str) -> str:
    """Markdown report over every world x method x seed two compare folders share."""
    runs_a, worlds, methods = load_runs(base)
    runs_b, _, _ = load_runs(other)
    by_b = {(r.world, r.method, r.seed): r for r in runs_b if r.metrics is not None}
    failed = {(side, r.world, r.method, r.seed) for side, runs in (("BASE", runs_a), ("OTHER", runs_b))
              for r in runs if r.metrics is None}
    shared = {(r.world, r.method, r.seed) for r in runs_a} & {(r.world, r.method, r.seed) for r in runs_b}
    lines = [f"Where {other} parts from {base}, seed by seed. Tasks by their phase at the parting "
             f"(base run's times): open = discovered by then and not yet completed; later = discovered after. "
             f"Latency changes: other - base [s].", ""]
    found = False
    for world in worlds:
        for method in methods:
            pairs = [(r, by_b[(world, method, r.seed)]) for r in runs_a
                     if r.world == world and r.method == method and r.metrics is not None
                     and (world, method, r.seed) in by_b]
            skipped = sorted((seed, side) for side, w, m, seed in failed
                             if w == world and m == method and (w, m, seed) in shared)
            if not pairs:
                if skipped:
                    found = True
                    lines.append(f"### {world} / {method}\n\n- every seed both folders hold failed in one of "
                                 f"them: {_seeds_failed(skipped)}.\n")
                continue
            found = True
            rows, effects_all, parted = [], [], []
            for ra, rb in sorted(pairs, key=lambda pr: pr[0].seed):
                p = parting_of(ra.run_dir, rb.run_dir)
                effects = task_effects(ra.metrics, rb.metrics, p.time_s)
                effects_all += effects
                if p.time_s is not None:
                    parted.append(p.time_s)
                rows.append(pair_row(ra.seed, p, effects, ra.metrics, rb.metrics))
            lines.append(pipe_table(f"### {world} / {method}", TABLE_HEAD, rows).rstrip())
            lines.append("")
            med = f", median parting at {float(np.median(parted)):.1f} s" if parted else ""
            lines.append(f"- {len(parted)} of {len(pairs)} missions part{med}.")
            lines.append(f"- {_phase_summary(effects_all, 'open')}.")
            lines.append(f"- {_phase_summary(effects_all, 'later')}.")
            if skipped:
                lines.append(f"- left out, a failed run: {_seeds_failed(skipped)}.")
            lines.append("")
    if not found:
        raise InputError(other, f"no world x method x seed in common with {base}")
    return "\n".join(lines)


def diverge(base: str, other: str) -> str:
    """:func:`diverge_folders` for two compare folders, :func:`diverge_runs` for two run folders."""
    for folder in (base, other):
        if not os.path.isdir(folder):
            raise InputError(folder, "no such folder (expected a run folder or a compare folder)")
    folders = [os.path.isdir(os.path.join(f, "runs")) for f in (base, other)]
    if all(folders):
        return diverge_folders(base, other)
    if any(folders):
        raise InputError(other if folders[0] else base,
                         "expected two run folders or two compare folders, got one of each")
    return diverge_runs(base, other)

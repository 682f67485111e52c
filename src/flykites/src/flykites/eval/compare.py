"""Parallel comparison of methods over worlds and seeds (the paper's Table I, V-C).

``compare`` runs every world x method x seed in a process pool, each run in
isolation (an exception fails that run only), caches results by a hash of
their inputs, and writes into ``out``::

    runs/<world>/<method>/<seed>/metrics.json   the run's metrics (sim/metrics.py)
    runs/<world>/<method>/<seed>/coverage.json  coverage series and task latencies
    runs/<world>/<method>/<seed>/events.jsonl   its agent events, and trajectories.npz its true
                                                positions (sim/trace_files.py; read by flykites diverge)
    runs/<world>/<method>/<seed>/key.txt        the cache key of the inputs
    runs/<world>/<method>/<seed>/error.txt      traceback of a failed run
    compare.json                                 what was compared (for ``flykites report``)
    table.md, table.csv                          one table per world, rows = methods
                                                 (then the paired tables and the stage tables)
    paired.csv                                   each method against flykites (else the first method),
                                                 seed by seed (eval/paired.py)
    stages.csv                                   where each method's task latency goes: mean
                                                 T1-T5 over the served tasks (eval/stages.py)
    plots/<world>_coverage.png, plots/<world>_latency.png
    report.html

Table cells are "median (min-max)" over the seeds that ran successfully (only
the median when all seeds agree).  A time that a run never reached within its
time limit counts as infinite: a run that did not finish all its tasks (or
whose operator never held the map) has finish time "∞", as the OP-STA row of
Table I.  Latencies are averaged over the tasks that were completed; a cell
with no value at all (no tasks, no completed task, every run failed) is "—"
in table.md and empty in table.csv.
"""

import csv
import functools
import hashlib
import json
import math
import os
import re
import sys
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..progress import ProgressBar
from ..errors import InputError
from ..outputs import read_json, write_json
from ..run_folder import check_output_folder

# (metrics key, table header, csv stem, decimals); order of Table I then the map times.
COLUMNS: Tuple[Tuple[str, str, str, int], ...] = (
    ("task_completion_pct", "Task completion [%]", "task_completion_pct", 0),
    ("finish_time_s", "Finish time [s]", "finish_time_s", 1),
    ("avg_task_latency_s", "Avg. task latency [s]", "avg_task_latency_s", 1),
    ("max_task_latency_s", "Max. task latency [s]", "max_task_latency_s", 1),
    ("exploration_time_s", "Exploration time [s]", "exploration_time_s", 1),
    ("operator_map_time_s", "Operator map time [s]", "operator_map_time_s", 1),
)
# Times that are None in metrics.json because they were never reached count as inf.
NOT_REACHED_IS_INF = frozenset({"finish_time_s", "exploration_time_s", "operator_map_time_s"})
MISSING = "—"
INF = "∞"
_SAFE = re.compile(r"[^A-Za-z0-9_.+-]+")


@dataclass
class RunOutcome:
    """One world x method x seed.

    Attributes:
        status: "ok" (ran now), "cached" (reused), or "failed".
        run_dir: the run's folder under ``runs/``.
        metrics: the metrics dict (None when failed).
        error: the last line of the traceback of a failed run.
    """

    world: str
    method: str
    seed: int
    status: str
    run_dir: str
    metrics: Optional[Dict[str, Any]] = None
    error: Optional[str] = None


@dataclass
class CompareResult:
    """What :func:`compare` did and wrote.

    Attributes:
        out: the output folder.
        runs: one outcome per world x method x seed, in world, method, seed order.
        executed: missions run by this call (cached ones excluded).
        cached: runs reused from an earlier call.
        failed: runs that raised.
        files: name -> path of the tables, plots and report.
        repeats: one line per world x method whose seeds repeat another
            seed's mission (see :func:`repeats_lines`).
    """

    out: str
    runs: List[RunOutcome]
    executed: int = 0
    cached: int = 0
    failed: int = 0
    files: Dict[str, str] = field(default_factory=dict)
    repeats: List[str] = field(default_factory=list)


# ----------------------------------------------------------------------------- inputs and keys

def world_label(path: str) -> str:
    """Folder-safe name of a world file (its stem)."""
    return _SAFE.sub("_", os.path.splitext(os.path.basename(path))[0]) or "world"


def _method_label(method: str) -> str:
    return _SAFE.sub("_", method) or "method"


_REF = re.compile(r'\b(?:include|bitmap)\s+"([^"]+)"')
_YAML_IMAGE = re.compile(r"^\s*image\s*:\s*['\"]?([^'\"#\n]+?)['\"]?\s*(?:#.*)?$", re.M)


def world_dependencies(path: str) -> List[str]:
    """The world file and the files it references, transitively: Stage
    ``include``/``bitmap`` names and a map_server ``image``; paths relative to
    the referencing file; missing references are skipped (loading reports them)."""
    seen: List[str] = []
    todo = [os.path.abspath(path)]
    while todo:
        current = todo.pop(0)
        if current in seen or not os.path.isfile(current):
            continue
        seen.append(current)
        ext = os.path.splitext(current)[1].lower()
        if ext in (".png", ".pgm", ".jpg", ".jpeg", ".bmp"):
            continue
        try:
            with open(current, "r", encoding="utf-8", errors="replace") as handle:
                text = handle.read()
        except OSError:
            continue
        pattern = _YAML_IMAGE if ext in (".yaml", ".yml") else _REF
        base = os.path.dirname(current)
        for name in pattern.findall(text):
            name = name.strip()
            todo.append(name if os.path.isabs(name) else os.path.normpath(os.path.join(base, name)))
    return seen


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """sha256 (hex) of the library's own Python sources: a changed algorithm
    is a changed input, so its runs are not taken from the cache."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    h = hashlib.sha256()
    for folder, dirs, files in sorted(os.walk(root)):
        dirs.sort()
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                h.update(os.path.relpath(path, root).encode())
                h.update(_file_digest(path).encode())
    return h.hexdigest()


def run_key(world_path: str, tasks_path: Optional[str], random_k: int, method: str, seed: int,
            robots: int, time_limit_s: Optional[float], config_values: Dict[str, Any]) -> str:
    """sha256 (hex) over everything that determines a run's result: the bytes
    of the world and its referenced files, of the task file, the method, seed,
    robot count, time limit, all config values, the library version and its
    source code (:func:`source_digest`)."""
    from .. import __version__
    h = hashlib.sha256()
    world_deps = world_dependencies(world_path)
    base = os.path.dirname(os.path.abspath(world_path))
    for dep in world_deps:
        h.update(os.path.relpath(dep, base).encode())
        h.update(_file_digest(dep).encode())
    h.update(b"tasks:")
    if tasks_path:
        h.update(_file_digest(tasks_path).encode())
    else:
        h.update(f"random:{int(random_k)}".encode())
    payload = {"method": method, "seed": int(seed), "robots": int(robots),
               "time_limit_s": time_limit_s, "config": config_values, "version": __version__,
               "code": source_digest()}
    h.update(json.dumps(payload, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _check_inputs(world_paths: Iterable[str], resolution_m: float) -> None:
    """Load every world and the task file beside it once before any run (as each
    run does): a malformed one is bad input (one line, exit 2), not a failure of
    each of its runs."""
    from ..world.model import load_world
    from ..world.tasks import load_tasks, tasks_file_beside
    for path in world_paths:
        world = load_world(path, resolution=resolution_m)
        tasks_path = tasks_file_beside(path)
        if tasks_path:
            load_tasks(tasks_path, world)


def _seed_list(seeds: Union[int, Sequence[int]]) -> List[int]:
    if isinstance(seeds, bool):
        raise InputError("<cli>", f"expected a seed count or a list of seeds, got {seeds!r}", field="--seeds")
    if isinstance(seeds, int):
        if seeds <= 0:
            raise InputError("<cli>", f"expected at least one seed, got {seeds}", field="--seeds")
        return list(range(seeds))
    out = [int(s) for s in seeds]
    if not out:
        raise InputError("<cli>", "expected at least one seed", field="--seeds")
    if min(out) < 0:     # numpy's generators take seeds >= 0 only
        raise InputError("<cli>", f"seeds are whole numbers >= 0, got {min(out)}", field="--seeds")
    return sorted(set(out))


# ----------------------------------------------------------------------------- the worker

def run_one(job: Dict[str, Any]) -> Dict[str, Any]:
    """Run one mission described by plain values and write its folder.

    Top-level and argument-picklable so a spawn-started pool can call it.
    Never raises: a failure is written to ``error.txt`` and returned as
    ``{"status": "failed", "error": ...}``.
    """
    run_dir = job["run_dir"]
    os.makedirs(run_dir, exist_ok=True)
    for stale in ("error.txt", "key.txt"):
        if os.path.exists(os.path.join(run_dir, stale)):
            os.remove(os.path.join(run_dir, stale))
    try:
        from ..config import load_config
        from ..sim.mission import run_mission
        from ..sim.trace_files import write_trace_files
        from ..world.model import load_world
        from ..world.tasks import load_tasks, random_tasks
        config = load_config(job["config_path"])
        world = load_world(job["world_path"], resolution=config.resolution_m)
        if job["tasks_path"]:
            tasks = load_tasks(job["tasks_path"], world)
        elif job["random_tasks"] > 0:
            tasks = random_tasks(world, job["random_tasks"], seed=job["seed"])
        else:
            tasks = []
        result = run_mission(world, method=job["method"], robots=job["robots"], seed=job["seed"],
                             config=config, tasks=tasks, time_limit_s=job["time_limit_s"],
                             progress=False)
        metrics = dict(result.metrics)
        write_json(os.path.join(run_dir, "metrics.json"), metrics)
        write_json(os.path.join(run_dir, "coverage.json"), coverage_summary(result))
        write_trace_files(run_dir, result.trace)     # for flykites diverge
        # The key goes last: a folder without key.txt is never taken as cached.
        with open(os.path.join(run_dir, "key.txt"), "w", encoding="utf-8") as handle:
            handle.write(job["key"] + "\n")
        return {"status": "ok", "metrics": metrics, "error": None}
    except BaseException as exc:  # noqa: B902 - isolate every failure of one run
        if isinstance(exc, KeyboardInterrupt):
            raise
        text = traceback.format_exc()
        with open(os.path.join(run_dir, "error.txt"), "w", encoding="utf-8") as handle:
            handle.write(text)
        metrics_path = os.path.join(run_dir, "metrics.json")
        if os.path.exists(metrics_path):
            os.remove(metrics_path)
        last = (text.strip().splitlines() or [repr(exc)])[-1]
        return {"status": "failed", "metrics": None, "error": last}


def coverage_summary(result, max_points: int = 400) -> Dict[str, Any]:
    """Small plot data of one run: coverage series (at most ``max_points``
    samples, first and last kept) and per-task latency in seconds (None when
    the task was not completed)."""
    trace = result.trace
    t = np.asarray(trace.coverage_t, dtype=float)
    idx = np.arange(t.size)
    if t.size > max_points:
        idx = np.unique(np.linspace(0, t.size - 1, max_points).round().astype(int))
    tasks = []
    for task in result.metrics.get("tasks", []):
        tasks.append({"id": task["id"], "latency_s": task_latency(task)})
    return {
        "t": [round(float(t[i]), 2) for i in idx],
        "fleet": [round(float(trace.fleet_cov[i]), 4) for i in idx],
        "operator": [round(float(trace.operator_cov[i]), 4) for i in idx],
        "tasks": tasks,
    }


def task_latency(task: Dict[str, Any]) -> Optional[float]:
    """Latency of one metrics task entry (completed_s - discovered_s) in s, or None."""
    done, seen = task.get("completed_s"), task.get("discovered_s")
    if done is None or seen is None:
        return None
    return round(float(done) - float(seen), 3)


def _write_csv(path: str, rows: Sequence[Sequence[str]]) -> None:
    with open(path, "w", encoding="utf-8", newline="") as handle:
        csv.writer(handle).writerows(rows)


# ----------------------------------------------------------------------------- compare

def compare(worlds: List[str], methods: List[str], seeds: Union[int, List[int]], workers: int,
            out: str, robots: int = 8, random_tasks: int = 0, time_limit_s: Optional[float] = None,
            config_path: Optional[str] = None, progress: bool = True) -> CompareResult:
    """Run every world x method x seed and write tables, plots and a report.

    Args:
        worlds: world files (.world, map_server .yaml, .png/.pgm).  Tasks come
            from ``X.tasks.yaml`` beside ``X.world``; a world without one gets
            ``random_tasks`` tasks seeded by the run's seed (none if 0).
        methods: method names; an unknown name makes its runs fail, not the call.
        seeds: a count N (seeds 0..N-1) or explicit seeds.
        workers: processes; 0 runs everything in this process (for debugging).
        out: output folder (created).
        time_limit_s: simulated-time limit of each run (default: the config's).

    Returns:
        A :class:`CompareResult`.

    Raises:
        InputError: a missing world, task or config file, a bad count, or two
            worlds with the same file stem.
    """
    from ..world.tasks import tasks_file_beside
    from ..config import config_to_dict, load_config
    if not worlds:
        raise InputError("<cli>", "expected at least one world", field="--worlds")
    if not methods:
        raise InputError("<cli>", "expected at least one method", field="--methods")
    if workers < 0:
        raise InputError("<cli>", f"expected workers >= 0, got {workers}", field="--workers")
    if robots <= 0:
        raise InputError("<cli>", f"expected robots > 0, got {robots}", field="--robots")
    if random_tasks < 0:
        raise InputError("<cli>", f"expected K >= 0, got {random_tasks}", field="--random-tasks")
    seed_list = _seed_list(seeds)
    config = load_config(config_path)
    config_values = config_to_dict(config)
    labels: Dict[str, str] = {}
    for path in worlds:
        if not os.path.isfile(path):
            raise InputError(path, "world file not found", field="--worlds")
        label = world_label(path)
        if label in labels and os.path.abspath(labels[label]) != os.path.abspath(path):
            raise InputError(path, f"two worlds named {label!r} ({labels[label]} and {path})",
                             field="--worlds")
        labels[label] = path
    method_list = list(dict.fromkeys(methods))
    _check_inputs(labels.values(), config.resolution_m)
    check_output_folder(out)
    os.makedirs(out, exist_ok=True)

    jobs: List[Tuple[RunOutcome, Dict[str, Any]]] = []
    runs: List[RunOutcome] = []
    for label, path in labels.items():
        tasks_path = tasks_file_beside(path)
        for method in method_list:
            for seed in seed_list:
                run_dir = os.path.join(out, "runs", label, _method_label(method), str(seed))
                key = run_key(path, tasks_path, random_tasks, method, seed, robots, time_limit_s,
                              config_values)
                outcome = RunOutcome(label, method, seed, "pending", run_dir)
                runs.append(outcome)
                cached = _cached_metrics(run_dir, key)
                if cached is not None:
                    outcome.status, outcome.metrics = "cached", cached
                    continue
                jobs.append((outcome, {
                    "run_dir": run_dir, "key": key, "world_path": os.path.abspath(path),
                    "tasks_path": os.path.abspath(tasks_path) if tasks_path else None,
                    "random_tasks": int(random_tasks), "method": method, "seed": int(seed),
                    "robots": int(robots), "time_limit_s": time_limit_s,
                    "config_path": os.path.abspath(config_path) if config_path else None,
                }))

    bar = ProgressBar(len(runs), enabled=progress)
    for outcome in runs:
        if outcome.status == "cached":
            bar.step()
    try:
        for outcome, reply in _execute(jobs, workers):
            outcome.status = reply["status"]
            outcome.metrics = reply["metrics"]
            outcome.error = reply["error"]
            bar.step(failed=outcome.status == "failed")
    finally:
        bar.close()

    manifest = {"worlds": list(labels), "world_paths": dict(labels), "methods": method_list,
                "seeds": seed_list, "robots": robots, "random_tasks": random_tasks,
                "time_limit_s": time_limit_s, "config_path": config_path}
    write_json(os.path.join(out, "compare.json"), manifest)
    result = CompareResult(out=out, runs=runs,
                           executed=sum(1 for _, job in jobs),
                           cached=sum(1 for r in runs if r.status == "cached"),
                           failed=sum(1 for r in runs if r.status == "failed"))
    result.files = summarize(out, runs, list(labels), method_list)
    result.repeats = repeats_lines(runs, list(labels), method_list)
    return result


def _cached_metrics(run_dir: str, key: str) -> Optional[Dict[str, Any]]:
    key_path = os.path.join(run_dir, "key.txt")
    metrics_path = os.path.join(run_dir, "metrics.json")
    if not (os.path.isfile(key_path) and os.path.isfile(metrics_path)):
        return None
    with open(key_path, "r", encoding="utf-8") as handle:
        if handle.read().strip() != key:
            return None
    metrics = read_json(metrics_path)
    return metrics if isinstance(metrics, dict) else None


def _execute(jobs: List[Tuple[RunOutcome, Dict[str, Any]]], workers: int):
    """Yield (outcome, reply) as runs finish.  An exception inside a run is
    caught by :func:`run_one`; a worker process that dies (e.g. killed for
    memory) breaks the pool, which fails the runs not yet finished."""
    if not jobs:
        return
    if workers == 0:
        for outcome, job in jobs:
            yield outcome, run_one(job)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_one, job): (outcome, job) for outcome, job in jobs}
        for future in as_completed(futures):
            outcome, job = futures[future]
            try:
                reply = future.result()
            except Exception as exc:  # the worker process itself broke
                text = f"worker process failed: {exc!r}"
                os.makedirs(job["run_dir"], exist_ok=True)
                with open(os.path.join(job["run_dir"], "error.txt"), "w", encoding="utf-8") as handle:
                    handle.write(text + "\n")
                reply = {"status": "failed", "metrics": None, "error": text}
            yield outcome, reply


# ----------------------------------------------------------------------------- tables

def cell_stats(values: Iterable[Optional[float]], key: str) -> Optional[Tuple[float, float, float]]:
    """(median, min, max) of one column over seeds; None values are dropped,
    or taken as inf for times that count as "not reached"."""
    vals: List[float] = []
    for v in values:
        if v is None:
            if key in NOT_REACHED_IS_INF:
                vals.append(math.inf)
            continue
        vals.append(float(v))
    if not vals:
        return None
    arr = np.asarray(vals, dtype=float)
    return float(np.median(arr)), float(arr.min()), float(arr.max())


def _fmt(value: float, decimals: int) -> str:
    if math.isinf(value):
        return INF
    return f"{value:.{decimals}f}"


def format_cell(stats: Optional[Tuple[float, float, float]], decimals: int) -> str:
    """"median (min-max)", only the median when min == max, "—" when missing."""
    if stats is None:
        return MISSING
    med, lo, hi = stats
    if lo == hi:
        return _fmt(med, decimals)
    return f"{_fmt(med, decimals)} ({_fmt(lo, decimals)}-{_fmt(hi, decimals)})"


def table_rows(runs: Sequence[RunOutcome], world: str, methods: Sequence[str]) -> List[Dict[str, Any]]:
    """One row per method of ``world``: stats per column and run counts."""
    rows = []
    for method in methods:
        mine = [r for r in runs if r.world == world and r.method == method]
        good = [r.metrics for r in mine if r.metrics is not None]
        # None is dropped (no tasks, none completed) or inf (a time never reached).
        cells = {key: cell_stats([m.get(key) for m in good], key) for key, _, _, _ in COLUMNS}
        rows.append({"method": method, "cells": cells, "ok": len(good), "total": len(mine),
                     "failed": [r for r in mine if r.status == "failed"]})
    return rows


def mission_key(metrics: Dict[str, Any]) -> Optional[Tuple[Any, ...]]:
    """What makes two runs one mission in the tables: the same
    ``mission_digest`` (the second half of the trajectories) and the same
    value in every column.  None for a run without a digest (an older
    metrics.json), which is never taken for a repeat."""
    digest = metrics.get("mission_digest")
    if not digest:
        return None
    return (digest,) + tuple(metrics.get(key) for key, _, _, _ in COLUMNS)


def repeated_seeds(runs: Sequence[RunOutcome], world: str, method: str) -> Dict[int, int]:
    """{seed: the lowest seed whose mission it repeats} of one world x method.

    Without ``speed_spread`` a seed moves only the start spots (and seeds
    random faults or tasks), so two seeds can give the same mission (cave:
    seeds 4, 16 and 17 gather at the first meeting point with the same
    merged map); the table's medians and the paired sign tests then hold
    fewer different missions than seeds."""
    first: Dict[Tuple[Any, ...], int] = {}
    repeats: Dict[int, int] = {}
    for run in sorted((r for r in runs if r.world == world and r.method == method and r.metrics is not None),
                      key=lambda r: r.seed):
        key = mission_key(run.metrics)
        if key is None:
            continue
        if key in first:
            repeats[run.seed] = first[key]
        else:
            first[key] = run.seed
    return repeats


def repeats_lines(runs: Sequence[RunOutcome], worlds: Sequence[str], methods: Sequence[str]) -> List[str]:
    """One line per world x method with seeds that repeat another seed's
    mission ("cave / flykites: 17 missions from 20 seeds; 16, 17 repeat 4"),
    none when every seed gave its own."""
    lines = []
    for world in worlds:
        for method in methods:
            repeats = repeated_seeds(runs, world, method)
            if not repeats:
                continue
            total = sum(1 for r in runs if r.world == world and r.method == method and r.metrics is not None)
            groups: Dict[int, List[int]] = {}
            for seed, original in sorted(repeats.items()):
                groups.setdefault(original, []).append(seed)
            said = "; ".join(f"{', '.join(map(str, seeds))} repeat{'s' if len(seeds) == 1 else ''} {original}"
                             for original, seeds in sorted(groups.items()))
            lines.append(f"{world} / {method}: {total - len(repeats)} missions from {total} seeds; {said}")
    return lines


def pipe_table(heading: str, head: Sequence[str], rows: Sequence[Sequence[str]],
               numbers_right: bool = False) -> str:
    """A markdown section: ``heading``, a blank line and a pipe table of
    ``head`` and ``rows`` (cells as strings); with ``numbers_right`` every
    column but the first is right-aligned."""
    rule = ["---"] + (["---:"] if numbers_right else ["---"]) * (len(head) - 1)
    lines = [heading, "", "| " + " | ".join(head) + " |", "|" + "|".join(rule) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def markdown_table(world: str, rows: List[Dict[str, Any]]) -> str:
    head = ["Method"] + [title for _, title, _, _ in COLUMNS] + ["Runs"]
    cells = [[row["method"]] + [format_cell(row["cells"][key], dec) for key, _, _, dec in COLUMNS]
             + [f"{row['ok']}/{row['total']}"] for row in rows]
    return pipe_table(f"### {world}", head, cells, numbers_right=True)


def csv_header() -> List[str]:
    head = ["world", "method", "runs_ok", "runs_total"]
    for _, _, stem, _ in COLUMNS:
        head += [f"{stem}_median", f"{stem}_min", f"{stem}_max"]
    return head


def _csv_value(value: float) -> str:
    return "inf" if math.isinf(value) else repr(round(value, 3))


def csv_rows(world: str, rows: List[Dict[str, Any]]) -> List[List[str]]:
    out = []
    for row in rows:
        line = [world, row["method"], str(row["ok"]), str(row["total"])]
        for key, _, _, _ in COLUMNS:
            stats = row["cells"][key]
            line += [_csv_value(v) for v in stats] if stats is not None else ["", "", ""]
        out.append(line)
    return out


# ----------------------------------------------------------------------------- summary

def summarize(out: str, runs: Sequence[RunOutcome], worlds: Sequence[str],
              methods: Sequence[str]) -> Dict[str, str]:
    """Write table.md, table.csv, the plots and report.html of a compare folder."""
    from .paired import (PAIRED_NOTE, paired_csv_header, paired_csv_rows, paired_html_table, paired_markdown,
                         paired_rows, reference_method)
    from .report import write_compare_report
    from .stages import NOTE as STAGES_NOTE, HEADER as STAGES_HEADER, stage_rows, stages_csv_header, \
        stages_csv_rows, stages_markdown, table_cells
    files: Dict[str, str] = {}
    md = ["# Comparison of methods", "",
          "Cells: median (min-max) over seeds; ∞ = not reached within the time limit "
          "(finish time: not all tasks done or operator map incomplete); — = no value.", ""]
    csv_lines = [csv_header()]
    paired_lines = [paired_csv_header()]
    html_tables: Dict[str, Tuple[List[str], List[List[str]]]] = {}
    html_paired: Dict[str, Tuple[List[str], List[List[str]]]] = {}
    paired_md: List[str] = []
    stages_md: List[str] = []
    stages_lines = [stages_csv_header()]
    html_stages: Dict[str, Tuple[List[str], List[List[str]]]] = {}
    for world in worlds:
        rows = table_rows(runs, world, methods)
        md.append(markdown_table(world, rows))
        csv_lines += csv_rows(world, rows)
        head = ["Method"] + [title for _, title, _, _ in COLUMNS] + ["Runs"]
        html_tables[world] = (head, [[r["method"]] + [format_cell(r["cells"][k], d) for k, _, _, d in COLUMNS]
                                     + [f"{r['ok']}/{r['total']}"] for r in rows])
        pairs = paired_rows(runs, world, methods)
        if pairs:
            paired_md.append(paired_markdown(world, pairs))
            paired_lines += paired_csv_rows(world, pairs)
            html_paired[world] = paired_html_table(pairs)
        stages = stage_rows(runs, world, methods)
        if stages:
            stages_md.append(stages_markdown(world, stages))
            stages_lines += stages_csv_rows(world, stages)
            html_stages[world] = (list(STAGES_HEADER), [table_cells(r) for r in stages])
    repeats = repeats_lines(runs, worlds, methods)
    if repeats:
        md += ["## Seeds that repeat another seed's mission", "",
               "The same trajectories over the second half of the mission and the same value in every "
               "column. Seeds are independent draws (of the start spots, and of random tasks or faults), "
               "so the medians and sign tests still count every seed; these lines say how many different "
               "missions lie behind them (config speed_spread keeps seeds apart).",
               ""] + [f"- {line}" for line in repeats] + [""]
    paired_note = PAIRED_NOTE.format(ref=reference_method(methods)) if methods else ""
    if paired_md:
        md += ["## Paired by seed", "", paired_note, ""] + paired_md
    if stages_md:
        md += ["## Where the task latency goes", "", STAGES_NOTE, ""] + stages_md
    files["table.md"] = os.path.join(out, "table.md")
    with open(files["table.md"], "w", encoding="utf-8") as handle:
        handle.write("\n".join(md))
    files["table.csv"] = os.path.join(out, "table.csv")
    _write_csv(files["table.csv"], csv_lines)
    if paired_md:
        files["paired.csv"] = os.path.join(out, "paired.csv")
        _write_csv(files["paired.csv"], paired_lines)
    if stages_md:
        files["stages.csv"] = os.path.join(out, "stages.csv")
        _write_csv(files["stages.csv"], stages_lines)
    plot_dir = os.path.join(out, "plots")
    os.makedirs(plot_dir, exist_ok=True)
    for world in worlds:
        mine = [r for r in runs if r.world == world]
        cov = os.path.join(plot_dir, f"{world}_coverage.png")
        plot_compare_coverage(cov, mine, methods, title=f"{world}: operator coverage")
        files[f"{world}_coverage"] = cov
        lat = os.path.join(plot_dir, f"{world}_latency.png")
        plot_compare_latency(lat, mine, methods, title=f"{world}: task latency")
        files[f"{world}_latency"] = lat
    failures = [{"world": r.world, "method": r.method, "seed": r.seed, "error": r.error or "",
                 "error_file": os.path.relpath(os.path.join(r.run_dir, "error.txt"), out)}
                for r in runs if r.status == "failed"]
    files["report.html"] = write_compare_report(out, html_tables, failures,
                                                notes=[f"Same mission: {line}" for line in repeats],
                                                paired=html_paired,
                                                paired_note=paired_note, stages=html_stages,
                                                stages_note=STAGES_NOTE if html_stages else "")
    return files


def _table_values_ok(metrics: Dict[str, Any]) -> bool:
    """Every column of the tables holds a number or nothing (None: not reached)."""
    return all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
               for v in (metrics.get(col[0]) for col in COLUMNS))


def _check_manifest(path: str, manifest: Any) -> None:
    """``compare.json`` as :func:`compare` writes it: an object whose worlds and
    methods are lists of names and whose seeds a list of whole numbers."""
    if not isinstance(manifest, dict):
        raise InputError(path, "expected a JSON object (the compare manifest)")
    for key, kind in (("worlds", str), ("methods", str), ("seeds", int)):
        value = manifest.get(key)
        if value is not None and not (isinstance(value, list) and
                                      all(isinstance(v, kind) and not isinstance(v, bool) for v in value)):
            raise InputError(path, f"expected a list of {'names' if kind is str else 'whole numbers'}",
                             field=key)


def load_runs(out: str) -> Tuple[List[RunOutcome], List[str], List[str]]:
    """Runs found under ``out/runs`` (worlds and methods in ``compare.json``
    order when present, else sorted).  A run folder with ``error.txt`` and no
    metrics counts as failed."""
    manifest_path = os.path.join(out, "compare.json")
    manifest = read_json(manifest_path) or {}
    _check_manifest(manifest_path, manifest)
    root = os.path.join(out, "runs")
    found: List[RunOutcome] = []
    worlds_seen: List[str] = []
    methods_seen: List[str] = []
    method_names = {_method_label(m): m for m in manifest.get("methods", [])}
    seeds_wanted = manifest.get("seeds")
    for world in sorted(os.listdir(root)) if os.path.isdir(root) else []:
        wdir = os.path.join(root, world)
        if not os.path.isdir(wdir):
            continue
        for mdir_name in sorted(os.listdir(wdir)):
            mdir = os.path.join(wdir, mdir_name)
            if not os.path.isdir(mdir):
                continue
            seeds = sorted((s for s in os.listdir(mdir) if s.lstrip("-").isdigit()), key=int)
            for seed in seeds:
                if seeds_wanted is not None and int(seed) not in seeds_wanted:
                    continue
                run_dir = os.path.join(mdir, seed)
                metrics = read_json(os.path.join(run_dir, "metrics.json"))
                method = (metrics or {}).get("method") or method_names.get(mdir_name, mdir_name)
                if isinstance(metrics, dict) and _table_values_ok(metrics):
                    outcome = RunOutcome(world, method, int(seed), "cached", run_dir, metrics)
                elif os.path.exists(os.path.join(run_dir, "metrics.json")):
                    # Counted, not dropped: a table of 1/1 runs would hide the broken one.
                    sys.stderr.write(f"flykites: warning: {run_dir}/metrics.json is not a JSON object "
                                     "of numeric metrics; the run counts as failed\n")
                    outcome = RunOutcome(world, method, int(seed), "failed", run_dir,
                                         error="unreadable metrics.json")
                elif os.path.exists(os.path.join(run_dir, "error.txt")):
                    with open(os.path.join(run_dir, "error.txt"), "r", encoding="utf-8") as handle:
                        lines = handle.read().strip().splitlines()
                    outcome = RunOutcome(world, method, int(seed), "failed", run_dir,
                                         error=lines[-1] if lines else "failed")
                else:
                    continue
                found.append(outcome)
                if world not in worlds_seen:
                    worlds_seen.append(world)
                if method not in methods_seen:
                    methods_seen.append(method)
    worlds = [w for w in manifest.get("worlds", []) if w in worlds_seen] or worlds_seen
    methods = [m for m in manifest.get("methods", []) if m in methods_seen] or methods_seen
    found = [r for r in found if r.world in worlds and r.method in methods]
    return found, worlds, methods


def rebuild(out: str) -> Dict[str, str]:
    """Rebuild table.md/csv, plots and report.html of a compare folder from its runs/."""
    runs, worlds, methods = load_runs(out)
    if not runs:
        raise InputError(out, "no runs found under runs/ (expected runs/<world>/<method>/<seed>/metrics.json)")
    return summarize(out, runs, worlds, methods)


# ----------------------------------------------------------------------------- plots

def _coverage_of(run: RunOutcome) -> Optional[Dict[str, Any]]:
    data = read_json(os.path.join(run.run_dir, "coverage.json"))
    return data if isinstance(data, dict) and data.get("t") else None


def _median_run(runs: Sequence[RunOutcome]) -> Optional[RunOutcome]:
    """The run whose operator map time is the median (lower median; never-reached = inf)."""
    good = [r for r in runs if r.metrics is not None]
    if not good:
        return None
    key = [(r.metrics.get("operator_map_time_s") if r.metrics.get("operator_map_time_s") is not None
            else math.inf, r.seed) for r in good]
    order = sorted(range(len(good)), key=lambda i: key[i])
    return good[order[(len(order) - 1) // 2]]


def plot_compare_coverage(path: str, runs: Sequence[RunOutcome], methods: Sequence[str],
                          title: str = "") -> None:
    """Operator coverage [%] against time [s]: one colour per method, the
    median seed (by operator map time) thick, the other seeds thin."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    cmap = plt.get_cmap("tab10")
    drawn = 0
    for k, method in enumerate(methods):
        mine = [r for r in runs if r.method == method and r.metrics is not None]
        best = _median_run(mine)
        for run in mine:
            cov = _coverage_of(run)
            if cov is None:
                continue
            median = best is not None and run.seed == best.seed
            ax.plot(cov["t"], 100 * np.asarray(cov["operator"], dtype=float), "-", color=cmap(k % 10),
                    lw=1.8 if median else 0.6, alpha=1.0 if median else 0.45,
                    label=f"{method} (seed {run.seed})" if median else None)
            drawn += 1
    if not drawn:
        ax.text(0.5, 0.5, "no coverage data", ha="center", va="center", transform=ax.transAxes)
    ax.axhline(99, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("reachable free area known to the operator [%]")
    ax.set_ylim(0, 101)
    ax.set_title(title)
    if drawn:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def latency_table(runs: Sequence[RunOutcome], methods: Sequence[str]
                  ) -> Tuple[List[int], Dict[str, Dict[int, List[Optional[float]]]]]:
    """Task ids and, per method and task, the latency of each seed in s (None = not completed)."""
    ids: List[int] = []
    per: Dict[str, Dict[int, List[Optional[float]]]] = {m: {} for m in methods}
    for run in runs:
        if run.metrics is None or run.method not in per:
            continue
        for task in run.metrics.get("tasks", []) or []:
            tid = int(task["id"])
            if tid not in ids:
                ids.append(tid)
            per[run.method].setdefault(tid, []).append(task_latency(task))
    return sorted(ids), per


def plot_compare_latency(path: str, runs: Sequence[RunOutcome], methods: Sequence[str],
                         title: str = "") -> None:
    """Grouped bars: median latency [s] per task (groups) and method (bars),
    whiskers from the fastest to the slowest seed; an "x" marks a task that a
    method did not complete in any seed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ids, per = latency_table(runs, methods)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 + 0.9 * len(ids)), 4), dpi=110)
    cmap = plt.get_cmap("tab10")
    if not ids:
        ax.text(0.5, 0.5, "no tasks", ha="center", va="center", transform=ax.transAxes)
    from matplotlib.patches import Patch
    shown = [m for m in methods if per.get(m)]     # methods with at least one successful run
    handles = []
    width = 0.8 / max(1, len(shown))
    x = np.arange(len(ids), dtype=float)
    for k, method in enumerate(shown):
        colour = cmap(methods.index(method) % 10)
        pos, med, lo, hi, missing = [], [], [], [], []
        for j, tid in enumerate(ids):
            p = x[j] - 0.4 + width * (k + 0.5)
            vals = [v for v in per[method].get(tid, []) if v is not None]
            if vals:
                pos.append(p)
                med.append(float(np.median(vals)))
                lo.append(med[-1] - min(vals))
                hi.append(max(vals) - med[-1])
            elif tid in per[method]:
                missing.append(p)
        if pos:
            ax.bar(pos, med, width, yerr=[lo, hi], color=colour, capsize=2, error_kw={"lw": 0.8})
        handles.append(Patch(facecolor=colour, label=method))
        if missing:
            ax.plot(missing, [0.0] * len(missing), "x", color=colour, ms=8, mew=2, clip_on=False)
    ax.set_ylim(bottom=0)
    ax.set_xticks(x)
    ax.set_xticklabels([f"task {i}" for i in ids])
    ax.set_ylabel("latency (completed - discovered) [s]")
    ax.set_title(title + ("  (x = not completed)" if ids else ""))
    if ids and handles:
        ax.legend(handles=handles, fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


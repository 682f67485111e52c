"""``flykites bench``: timing of whole missions and how it scales.

(a) The full missions of the paper (V-B): cave and emporium, method
    flykites, 8 robots, with their task files: wall time, simulated time,
    real-time factor, planner call p50/p95/max, the engine's time split
    (sense, radio, agents, move) and the peak memory of the run.
(b) A scaling sweep over robot count and map size: 4, 8, 16, 32 robots on
    ``worlds/cave.world`` and on a generated cave twice as large in each
    direction (``generate_cave(seed, scale=2.0)``, i.e. four times the
    area -- the "2x per direction" and "4x area" caves are the same map),
    plus 64 and 100 robots on that large cave.  Sweep runs stop at a fixed
    simulated horizon (``sweep_time_limit_s``) so wall times are comparable.
(c) Exponents b of wall time ~ x**b (robots, map area) fitted with
    ``numpy.polyfit`` on logs of wall time per simulated second.

Every mission runs in a fresh spawned process, so its ``ru_maxrss`` is its
own peak memory.  Runs shorter than ``SHORT_RUN_S`` of wall time are repeated
``repeats`` times and their figures are medians.
"""

import os
import platform
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from ..outputs import write_json, write_text

BEGIN = "<!-- bench:begin -->"
END = "<!-- bench:end -->"
SHORT_RUN_S = 30.0
SWEEP_ROBOTS = (4, 8, 16, 32)
LARGE_ONLY_ROBOTS = (64, 100)
TIMING_KEYS = ("sense_s", "radio_s", "agents_s", "move_s")
FIGURES = ("wall_s", "sim_s", "rtf", "planner_calls", "planner_ms_p50", "planner_ms_p95", "planner_ms_max",
           "topology_ms_p50", "topology_ms_p95", "assignment_ms_p50", "assignment_ms_p95",
           "assignment_solve_ms_p95",
           "operator_map_time_s", "exploration_time_s", "finish_time_s", "task_completion_pct", "peak_rss_mb")


def repo_path(relative: str) -> Optional[str]:
    """``relative`` from the working directory, else from the repository root; None if absent."""
    if os.path.exists(relative):
        return relative
    root = Path(__file__).resolve().parents[5]
    candidate = root / relative
    return str(candidate) if candidate.exists() else None


def _peak_rss_mb(children: bool = False) -> float:
    """Peak resident memory in MB of this process (or of its waited-for children)."""
    import resource
    rss = resource.getrusage(resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0   # bytes on macOS, KiB on Linux


def _cpu_s() -> float:
    """User + system CPU seconds of this process (a shared machine inflates wall time, not this)."""
    import resource
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def bench_mission(spec: Dict[str, Any]) -> Dict[str, Any]:
    """Run one mission from plain values (in a child process) and return its figures.

    ``spec``: world_path or generated=(seed, scale); tasks_path or random_tasks;
    method, robots, seed, time_limit_s.
    """
    from ..config import load_config
    from ..sim.mission import run_mission
    from ..world.model import World, load_world
    from ..world.tasks import load_tasks, random_tasks
    config = load_config(None)
    t0 = time.perf_counter()
    if spec.get("world_path"):
        world = load_world(spec["world_path"], resolution=config.resolution_m)
    else:
        from ..world.generate import generate_cave
        seed, scale = spec["generated"]
        grid, start = generate_cave(seed, scale=scale)
        world = World(name=spec["name"], truth=grid, starts=[start], operator_start=start,
                      source=f"generate_cave(seed={seed}, scale={scale})")
    if spec.get("tasks_path"):
        tasks = load_tasks(spec["tasks_path"], world)
    else:
        tasks = random_tasks(world, int(spec.get("random_tasks", 0)), seed=spec["seed"]) \
            if spec.get("random_tasks") else []
    load_s = time.perf_counter() - t0
    cpu0 = _cpu_s()
    result = run_mission(world, method=spec["method"], robots=spec["robots"], seed=spec["seed"],
                         config=config, tasks=tasks, time_limit_s=spec.get("time_limit_s"))
    m = result.metrics
    out = {k: m.get(k) for k in FIGURES if k in m}
    out.update({"world": world.name, "robots": spec["robots"], "method": spec["method"],
                "reachable_area_m2": m.get("reachable_area_m2"), "tasks": len(tasks),
                "timing_s": {k: (m.get("timing_s") or {}).get(k) for k in TIMING_KEYS},
                "load_s": round(load_s, 3), "cpu_s": round(_cpu_s() - cpu0, 2),
                "peak_rss_mb": round(_peak_rss_mb(), 1)})
    return out


def _in_fresh_process(spec: Dict[str, Any]) -> Dict[str, Any]:
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        return pool.submit(bench_mission, spec).result()


def _median_figures(runs: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Median of every numeric figure over repeats (None stays None if any is None)."""
    out = dict(runs[0])
    def med(values):
        if any(v is None for v in values):
            return None
        return round(float(np.median(values)), 3)
    for key in FIGURES + ("cpu_s",):
        if key in out:
            out[key] = med([r.get(key) for r in runs])
    out["timing_s"] = {k: med([r["timing_s"].get(k) for r in runs]) for k in TIMING_KEYS}
    out["repeats"] = len(runs)
    out["wall_s_all"] = [r.get("wall_s") for r in runs]
    return out


def measure(spec: Dict[str, Any], repeats: int, log=None) -> Dict[str, Any]:
    """One bench point: run once; repeat ``repeats`` times in all if it was short."""
    first = _in_fresh_process(spec)
    runs = [first]
    if first.get("wall_s") is not None and first["wall_s"] < SHORT_RUN_S:
        runs += [_in_fresh_process(spec) for _ in range(max(0, repeats - 1))]
    point = _median_figures(runs)
    if log is not None:
        log(f"{point['world']:>12s} {point['robots']:4d} robots: wall {point['wall_s']:8.2f} s "
            f"(cpu {point.get('cpu_s')} s), "
            f"sim {point['sim_s']:7.1f} s, rtf {point['rtf']}, peak {point['peak_rss_mb']} MB "
            f"({len(runs)} run{'s' if len(runs) > 1 else ''})")
    return point


def fit_exponent(x: Sequence[float], y: Sequence[float]) -> Optional[float]:
    """b of y ~ a * x**b by least squares on logs (numpy.polyfit), None with < 2 distinct x."""
    pts = [(float(a), float(b)) for a, b in zip(x, y) if a and b and a > 0 and b > 0]
    if len({a for a, _ in pts}) < 2:
        return None
    lx, ly = np.log([a for a, _ in pts]), np.log([b for _, b in pts])
    return round(float(np.polyfit(lx, ly, 1)[0]), 3)


def _cost(point: Dict[str, Any]) -> Optional[float]:
    """Wall seconds per simulated second of a sweep point."""
    if not point.get("wall_s") or not point.get("sim_s"):
        return None
    return point["wall_s"] / point["sim_s"]


def bench(out: str, update_benchmarks: Optional[str] = None, quick: bool = False, repeats: int = 3,
          sweep_time_limit_s: float = 600.0, log=None) -> Dict[str, Any]:
    """Run the benchmarks, write ``out/bench.json`` and optionally refresh a
    markdown file between ``<!-- bench:begin -->`` and ``<!-- bench:end -->``.

    Args:
        quick: a tiny subset on small generated caves (seconds, for tests).
        repeats: runs per short point (figures are medians).
        sweep_time_limit_s: simulated horizon of each sweep run.
        log: callable taking one line of progress (default: stderr).

    Returns:
        The dict written to bench.json.
    """
    if log is None:
        def log(line: str) -> None:
            sys.stderr.write(line + "\n")
            sys.stderr.flush()
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    missions: List[Dict[str, Any]] = []
    skipped: List[str] = []
    if quick:
        mission_specs = [{"name": "cave-s0.3", "generated": (0, 0.3), "random_tasks": 1, "method": "flykites",
                          "robots": 2, "seed": 0, "time_limit_s": 60.0}]
        small = {"name": "cave-s0.3", "generated": (0, 0.3)}
        large = {"name": "cave-s0.45", "generated": (0, 0.45)}
        sweep_robots: Tuple[int, ...] = (2, 3)
        large_only: Tuple[int, ...] = ()
        horizon = 60.0
        repeats = 1
    else:
        from ..world.tasks import tasks_file_beside
        mission_specs = []
        for rel in ("worlds/cave.world", "worlds/emporium.world"):
            path = repo_path(rel)
            if path is None:
                skipped.append(f"{rel}: not found")
                continue
            mission_specs.append({"world_path": path, "tasks_path": tasks_file_beside(path),
                                  "method": "flykites", "robots": 8, "seed": 0, "time_limit_s": None})
        cave = repo_path("worlds/cave.world")
        small = {"name": "cave", "world_path": cave} if cave else None
        if small is None:
            skipped.append("sweep on worlds/cave.world: not found")
        large = {"name": "cave-x2", "generated": (0, 2.0)}
        sweep_robots, large_only, horizon = SWEEP_ROBOTS, LARGE_ONLY_ROBOTS, sweep_time_limit_s
    for spec in mission_specs:
        missions.append(measure(spec, repeats, log))

    sweep: List[Dict[str, Any]] = []
    for base, counts in ((small, sweep_robots), (large, tuple(sweep_robots) + tuple(large_only))):
        if base is None:
            continue
        for n in counts:
            spec = dict(base, method="flykites", robots=n, seed=0, time_limit_s=horizon)
            if base.get("world_path"):
                from ..world.tasks import tasks_file_beside
                spec["tasks_path"] = tasks_file_beside(base["world_path"])
            if not spec.get("tasks_path"):
                spec["random_tasks"] = 5 if not quick else 1
            try:
                point = measure(spec, repeats, log)
            except InputError as exc:     # e.g. no room for 100 robots at the start
                skipped.append(f"{base['name']} with {n} robots: {exc}")
                continue
            point["map"] = base["name"]
            sweep.append(point)

    fits: Dict[str, Any] = {"robots": {}, "area": {}}
    for name in sorted({p["map"] for p in sweep}):
        pts = [p for p in sweep if p["map"] == name]
        fits["robots"][name] = fit_exponent([p["robots"] for p in pts], [_cost(p) for p in pts])
    for n in sorted({p["robots"] for p in sweep}):
        pts = [p for p in sweep if p["robots"] == n]
        fits["area"][str(n)] = fit_exponent([p["reachable_area_m2"] for p in pts], [_cost(p) for p in pts])
    area_values = [v for v in fits["area"].values() if v is not None]
    fits["area_median"] = round(float(np.median(area_values)), 3) if area_values else None

    command = "flykites bench --out " + out + (f" --update-benchmarks {update_benchmarks}"
                                               if update_benchmarks else "") + (" --quick" if quick else "")
    report = {
        "command": command,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version()},
        "quick": quick,
        "repeats": repeats,
        "sweep_time_limit_s": horizon,
        "missions": missions,
        "sweep": sweep,
        "fits": fits,
        "skipped": skipped,
        "bench_wall_s": round(time.perf_counter() - t0, 1),
        "peak_rss_children_mb": round(_peak_rss_mb(children=True), 1),
    }
    write_json(os.path.join(out, "bench.json"), report)
    if update_benchmarks:
        update_markdown(update_benchmarks, markdown_block(report))
    return report


def _f(value: Any, fmt: str = "{:.1f}") -> str:
    if value is None:
        return "—"
    if isinstance(value, (int, float)):
        return fmt.format(value)
    return str(value)


def markdown_block(report: Dict[str, Any]) -> str:
    """Markdown tables of a bench report (without the markers)."""
    m = report["machine"]
    lines = [f"Produced by `{report['command']}` on {report['date']} "
             f"({m['processor']}, {m['cpus']} CPUs, Python {m['python']}, {m['platform']}).", ""]
    if report["missions"]:
        lines += ["Full missions (method flykites, seed 0):", "",
                  "| World | Robots | Wall [s] | Sim [s] | RTF | Planner p50/p95/max [ms] | "
                  "Topology / assignment p50/p95 [ms] | "
                  "sense/radio/agents/move [s] | Peak RSS [MB] | Operator map [s] | Finish [s] | Tasks [%] |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for p in report["missions"]:
            t = p.get("timing_s") or {}
            lines.append(
                f"| {p['world']} | {p['robots']} | {_f(p['wall_s'])} | {_f(p['sim_s'], '{:.0f}')} | {_f(p['rtf'])} | "
                f"{_f(p.get('planner_ms_p50'))}/{_f(p.get('planner_ms_p95'))}/{_f(p.get('planner_ms_max'))} | "
                f"{_f(p.get('topology_ms_p50'))}/{_f(p.get('topology_ms_p95'))} / "
                f"{_f(p.get('assignment_ms_p50'))}/{_f(p.get('assignment_ms_p95'))} | "
                f"{'/'.join(_f(t.get(k)) for k in TIMING_KEYS)} | {_f(p['peak_rss_mb'], '{:.0f}')} | "
                f"{_f(p.get('operator_map_time_s'))} | {_f(p.get('finish_time_s'))} | "
                f"{_f(p.get('task_completion_pct'), '{:.0f}')} |")
        lines.append("")
    if report["sweep"]:
        lines += [f"Scaling sweep (flykites, seed 0, stopped at {report['sweep_time_limit_s']:.0f} s simulated "
                  "or at mission end; figures are medians of up to "
                  f"{report['repeats']} runs for short points):", "",
                  "| Map | Area [m²] | Robots | Wall [s] | CPU [s] | Sim [s] | RTF | Operator map [s] | Tasks [%] | "
                  "Peak RSS [MB] |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for p in report["sweep"]:
            lines.append(f"| {p['map']} | {_f(p.get('reachable_area_m2'), '{:.0f}')} | {p['robots']} | "
                         f"{_f(p['wall_s'])} | {_f(p.get('cpu_s'))} | {_f(p['sim_s'], '{:.0f}')} | {_f(p['rtf'])} | "
                         f"{_f(p.get('operator_map_time_s'))} | {_f(p.get('task_completion_pct'), '{:.0f}')} | "
                         f"{_f(p['peak_rss_mb'], '{:.0f}')} |")
        fits = report["fits"]
        lines += ["", "Fitted exponents b of wall time per simulated second ~ x^b: "
                  + ", ".join(f"robots on {k}: {_f(v, '{:.2f}')}" for k, v in fits["robots"].items())
                  + f"; map area (median over robot counts): {_f(fits.get('area_median'), '{:.2f}')}."]
    if report.get("skipped"):
        lines += ["", "Skipped: " + "; ".join(report["skipped"]) + "."]
    return "\n".join(lines)


def update_markdown(path: str, block: str) -> None:
    """Replace the text between the bench markers of ``path`` with ``block``
    (markers appended at the end when absent; the file is created if missing)."""
    text = ""
    if os.path.exists(path):
        with open(path, "r", encoding="utf-8") as handle:
            text = handle.read()
    new = f"{BEGIN}\n{block}\n{END}"
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: new, text, count=1)
    else:
        text = text.rstrip("\n") + ("\n\n" if text.strip() else "") + new + "\n"
    write_text(path, text)

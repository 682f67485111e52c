"""The progress figure of paper V-B (Fig. "task-stage"): task stages per robot over time.

Rows are the robots (and the operator on top); time runs to the right.  Each
assistance task k draws its stages as coloured bars on the rows of its
participants:

* T1 discovery -> operator reception, on the row of the robot that found it;
* T2 operator interaction, on the operator's row;
* T3 spread -> relay transition, T4 execution through the chain and
  T5 relay -> spread transition, on the rows of the relay chain.

A stage whose end is unknown (the mission ended first) is drawn hatched up to
the end of the mission; one whose start is unknown is not drawn.  The
operator's and the fleet's coverage share a twin axis.
"""

import re
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

STAGES = ("T1", "T2", "T3", "T4", "T5")
STAGE_COLOURS = {"T1": "#1f77b4", "T2": "#9467bd", "T3": "#ff7f0e", "T4": "#2ca02c", "T5": "#d62728"}
OPERATOR = "operator"


def _natural(name: str) -> Tuple[Any, ...]:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))


def stage_intervals(task: Dict[str, Any], end_s: float) -> Dict[str, Tuple[float, float, bool]]:
    """Stage -> (start_s, end_s, open) of one metrics task entry.

    Boundaries: discovered, received, confirmed, chain_ready, completed and
    completed + T5.  ``open`` is True when the end is unknown and ``end_s``
    (the end of the mission) is used instead.
    """
    stages = task.get("stages") or {}
    done = task.get("completed_s")
    rejoined = None
    if done is not None and stages.get("T5") is not None:
        rejoined = float(done) + float(stages["T5"])
    bounds = [task.get("discovered_s"), task.get("received_s"), task.get("confirmed_s"),
              task.get("chain_ready_s"), done, rejoined]
    out: Dict[str, Tuple[float, float, bool]] = {}
    for k, name in enumerate(STAGES):
        start, stop = bounds[k], bounds[k + 1]
        if start is None:
            continue
        if stop is None and name != "T5":
            # A later boundary known while this one is not (a skipped step) closes the stage.
            later = [b for b in bounds[k + 2:5] if b is not None]
            stop = later[0] if later else None
        if stop is None:
            if name == "T5":
                continue      # the rejoin is not recorded: nothing to draw
            out[name] = (float(start), max(float(start), end_s), True)
        else:
            out[name] = (float(start), max(float(start), float(stop)), False)
    return out


def task_chains(result) -> Dict[int, List[str]]:
    """Task id -> names in its relay chain: from the ``task_assigned`` events
    when a trace is there (the last assignment wins), else from metrics."""
    chains: Dict[int, List[str]] = {}
    for task in result.metrics.get("tasks", []) or []:
        if task.get("chain"):
            chains[int(task["id"])] = [str(n) for n in task["chain"]]
    trace = getattr(result, "trace", None)
    for ev in getattr(trace, "events", []) or []:
        if ev.kind == "task_assigned" and ev.get("task_id") is not None and ev.get("chain"):
            chains[int(ev.get("task_id"))] = [str(n) for n in ev.get("chain")]
    return chains


def _coverage(result) -> Optional[Dict[str, List[float]]]:
    trace = getattr(result, "trace", None)
    if trace is not None and len(getattr(trace, "coverage_t", [])):
        return {"t": list(trace.coverage_t), "fleet": list(trace.fleet_cov),
                "operator": list(trace.operator_cov)}
    cov = getattr(result, "coverage", None)
    if isinstance(cov, dict) and cov.get("t"):
        return cov
    return None


def _rows(result, chains: Dict[int, List[str]]) -> List[str]:
    names = set()
    trace = getattr(result, "trace", None)
    for name in getattr(trace, "names", []) or []:
        names.add(str(name))
    robots = result.metrics.get("robots")
    if not names and isinstance(robots, int):
        names.update(f"robot_{i}" for i in range(1, robots + 1))
    for task in result.metrics.get("tasks", []) or []:
        if task.get("robot"):
            names.add(str(task["robot"]))
    for chain in chains.values():
        names.update(chain)
    names.add(OPERATOR)
    robots_only = sorted((n for n in names if n != OPERATOR), key=_natural)
    return robots_only + [OPERATOR]


def plot_task_stages(path: str, result) -> None:
    """Write the task stage chart (PNG) of a mission.

    Args:
        path: output PNG.
        result: has ``metrics`` (metrics.json dict, its ``tasks`` entries may
            have null times and stages) and optionally ``trace`` (for robot
            names, ``task_assigned`` chains and coverage) or ``coverage``
            (dict t/fleet/operator, e.g. from a compare run's coverage.json).
    """
    metrics = result.metrics
    tasks = metrics.get("tasks", []) or []
    chains = task_chains(result)
    rows = _rows(result, chains)
    index = {name: i for i, name in enumerate(rows)}
    cov = _coverage(result)
    end_s = float(metrics.get("sim_s") or 0.0)
    if cov is not None:
        end_s = max(end_s, float(cov["t"][-1]))
    for task in tasks:
        for key in ("discovered_s", "received_s", "confirmed_s", "chain_ready_s", "completed_s"):
            if task.get(key) is not None:
                end_s = max(end_s, float(task[key]))
    end_s = max(end_s, 1.0)

    fig, ax = plt.subplots(figsize=(10, 1.6 + 0.42 * len(rows)), dpi=110)
    n_tasks = max(1, len(tasks))
    height = 0.8 / n_tasks      # one lane per task inside a row so parallel tasks do not hide each other
    for k, task in enumerate(tasks):
        tid = int(task["id"])
        chain = [n for n in chains.get(tid, []) if n != OPERATOR]
        finder = task.get("robot")
        offset = -0.4 + height * k
        for stage, (t0, t1, is_open) in stage_intervals(task, end_s).items():
            if stage == "T1":
                who = [finder] if finder else []
            elif stage == "T2":
                who = [OPERATOR]
            else:
                who = chain + ([OPERATOR] if OPERATOR in chains.get(tid, []) else [])
            for name in who:
                y = index[name] + offset
                ax.broken_barh([(t0, max(t1 - t0, end_s * 0.002))], (y, height * 0.9),
                               facecolors=STAGE_COLOURS[stage], alpha=0.45 if is_open else 0.9,
                               hatch="//" if is_open else None, edgecolor="k", linewidth=0.3)
            if stage == "T4" and who:
                ax.text((t0 + t1) / 2, index[who[0]] + offset + height * 0.45, str(tid),
                        ha="center", va="center", fontsize=6)
        if task.get("discovered_s") is not None and finder:
            ax.plot([task["discovered_s"]], [index[finder] + offset + height * 0.45], "k.", ms=3)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels(rows, fontsize=7)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.set_xlim(0, end_s * 1.01)
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3, axis="x")
    handles = [Patch(facecolor=STAGE_COLOURS[s], label=s) for s in STAGES]
    handles.append(Patch(facecolor="white", edgecolor="k", hatch="//", label="open"))
    if cov is not None:
        twin = ax.twinx()
        t = np.asarray(cov["t"], dtype=float)
        if cov.get("fleet") is not None:
            twin.plot(t, 100 * np.asarray(cov["fleet"], dtype=float), "--", color="grey", lw=1.0,
                      label="fleet map")
        twin.plot(t, 100 * np.asarray(cov["operator"], dtype=float), "-", color="black", lw=1.2,
                  label="operator map")
        twin.set_ylim(0, 101)
        twin.set_ylabel("reachable free area known [%]")
        lines, labels = twin.get_legend_handles_labels()
        handles += lines
        # Bars above the curves: the bar axes drawn last, with a transparent background.
        ax.set_zorder(twin.get_zorder() + 1)
        ax.patch.set_visible(False)
    if not tasks:
        ax.text(0.5, 0.5, "no tasks", ha="center", va="center", transform=ax.transAxes, color="grey")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1 - 0.6 / len(rows)),
              fontsize=7, ncol=len(handles), frameon=False)
    ax.set_title(f"{metrics.get('world', '')}: task stages and coverage ({metrics.get('method', '')})")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)

"""Where the task latency goes, per method: the stages of section V-A.

A task's latency (discovery to completion) is the sum of its first four
stages, as ``flykites run`` records them for every task:

* T1: discovery to the operator's reception (the news travels with the data);
* T2: the operator's interaction (confirmation);
* T3: confirmation to the chain standing (Def. 2), including any wait in
  the operator's queue behind other tasks; for op-dm it is the operator's
  walk to the task robot, for sep it includes the rest of the exploration;
* T4: the chain held for T_k.

T5 (the way back to spread mode) follows the completion and is not part
of the latency; it is missing for a task that ends the mission.

The tables here pool the served tasks of every seed of one world and
method and give each stage's mean [s], so that the means of T1 to T4 add
up to the mean latency: where two methods' latencies differ, the stage
that differs says why.  Medians would not add up.
"""

import statistics
from typing import Any, Dict, List, Optional, Sequence, Tuple

from .compare import pipe_table

STAGES: Tuple[str, ...] = ("T1", "T2", "T3", "T4")
HEADER: Tuple[str, ...] = ("Method", "Tasks served", "T1 [s]", "T2 [s]", "T3 [s]", "T4 [s]",
                           "Latency = T1+T2+T3+T4 [s]", "T5 [s]", "Relays")
NOTE = ("Means over the tasks served in all seeds (T5: over the tasks that have one). T1: discovery "
        "to the operator's reception; T2: the operator's interaction; T3: confirmation to the chain "
        "standing, with any queue (op-dm: the operator's walk; sep: the rest of the exploration); "
        "T4: the chain held for T_k; T5: back to spread mode, after the completion. "
        "The means of T1-T4 add up to the mean latency.")


def _mean(values: Sequence[float]) -> Optional[float]:
    return float(statistics.fmean(values)) if values else None


def stage_row(method: str, tasks: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """The stage means of one method over ``tasks`` (task dicts of metrics.json).

    Returns:
        dict with method, tasks (all), served (completed), stages
        (T1..T4 -> mean [s] over the served tasks, None if none),
        latency (mean completion - discovery [s]), t5 (mean [s] over the
        served tasks that have a T5), t5_tasks, relays (mean relay count).
    """
    served = [t for t in tasks if t.get("completed_s") is not None and t.get("discovered_s") is not None
              and all((t.get("stages") or {}).get(k) is not None for k in STAGES)]
    t5 = [t["stages"]["T5"] for t in served if t["stages"].get("T5") is not None]
    return {"method": method, "tasks": len(tasks), "served": len(served),
            "stages": {k: _mean([t["stages"][k] for t in served]) for k in STAGES},
            "latency": _mean([t["completed_s"] - t["discovered_s"] for t in served]),
            "t5": _mean(t5), "t5_tasks": len(t5),
            "relays": _mean([float(t.get("relays") or 0) for t in served])}


def stage_rows(runs: Sequence[Any], world: str, methods: Sequence[str]) -> List[Dict[str, Any]]:
    """One :func:`stage_row` per method that has tasks on ``world``.

    Args:
        runs: RunOutcome-like objects (world, method, status, metrics);
            failed runs are left out.
    """
    rows = []
    for method in methods:
        tasks = [t for r in runs if r.world == world and r.method == method and r.status != "failed"
                 and r.metrics for t in r.metrics.get("tasks", [])]
        if tasks:
            rows.append(stage_row(method, tasks))
    return rows


def _num(value: Optional[float], decimals: int = 1, missing: str = "—") -> str:
    return missing if value is None else f"{value:.{decimals}f}"


def table_cells(row: Dict[str, Any]) -> List[str]:
    """A row's cells, in the order of :data:`HEADER`."""
    return ([row["method"], f"{row['served']}/{row['tasks']}"]
            + [_num(row["stages"][k]) for k in STAGES]
            + [_num(row["latency"]), _num(row["t5"]), _num(row["relays"], 2)])


def stages_markdown(world: str, rows: List[Dict[str, Any]]) -> str:
    return pipe_table(f"### {world}: where the task latency goes", HEADER, [table_cells(r) for r in rows])


def stages_csv_header() -> List[str]:
    return ["world", "method", "tasks", "served"] + [f"{k}_mean_s" for k in STAGES] + \
        ["latency_mean_s", "T5_mean_s", "T5_tasks", "relays_mean"]


def stages_csv_rows(world: str, rows: List[Dict[str, Any]]) -> List[List[str]]:
    def num(v: Optional[float]) -> str:
        return _num(v, 3, missing="")
    return [[world, r["method"], str(r["tasks"]), str(r["served"])] + [num(r["stages"][k]) for k in STAGES]
            + [num(r["latency"]), num(r["t5"]), str(r["t5_tasks"]), num(r["relays"])] for r in rows]

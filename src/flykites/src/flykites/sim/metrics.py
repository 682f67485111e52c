"""The metrics of one mission (``metrics.json``), all in SI units.

Keys are stable: later analyses and the ROS monitor use the same names.
``None`` (JSON null) means "not reached".
"""

from typing import Any, Dict, List, Optional

import numpy as np

from ..agents.interface import OPERATOR
from ..mapping import known_free_area_m2
from .recorder import tail_digest

NOT_SERVED = "not served before the mission ended"   # the reason when nobody gave one


def _percentile(values: List[float], q: float) -> Optional[float]:
    return float(np.percentile(values, q)) if values else None


def _sub(a: Optional[float], b: Optional[float]) -> Optional[float]:
    return None if a is None or b is None else round(a - b, 3)


def compute_metrics(world, method: str, robots: int, seed: int, config, engine, recorder,
                    monitor, reachable: np.ndarray, wall_s: float) -> Dict[str, Any]:
    events = recorder.trace.events
    res = world.truth.resolution
    kinds: Dict[str, int] = {}
    for ev in events:
        kinds[ev.kind] = kinds.get(ev.kind, 0) + 1
    planner_ms = [float(ev.get("wall_ms")) for ev in events if ev.kind == "planner_call"]
    relay_ms = {stage: [float(ev.get("wall_ms")) for ev in events
                        if ev.kind == "relay_planner_call" and ev.get("stage") == stage]
                for stage in ("topology", "assignment")}
    # the bottleneck assignment solve alone (eq. 7), without the travel times it is given
    relay_ms["assignment_solve"] = [float(ev.get("solve_ms")) for ev in events
                                    if ev.kind == "relay_planner_call" and ev.get("stage") == "assignment"
                                    and ev.get("solve_ms") is not None]
    operator = engine.agents.get(OPERATOR)
    op_map = operator.known_map() if operator is not None else None
    tasks = task_entries(monitor, events, monitor.unserved_reasons(engine))
    update_gap = _max_update_gap(events, engine.time_s)
    sim_s = engine.time_s
    return {
        "world": world.name,
        "method": method,
        "robots": robots,
        "seed": seed,
        # equal for two seeds that became the same mission (see tail_digest)
        "mission_digest": tail_digest(recorder.trace),
        "free_area_m2": round(float(np.count_nonzero(world.truth.data == 0)) * res * res, 2),
        "reachable_area_m2": round(float(np.count_nonzero(reachable)) * res * res, 2),
        "explored_area_m2": round(known_free_area_m2(engine.union_map, res, reachable), 2),
        "operator_area_m2": round(known_free_area_m2(op_map, res, reachable), 2) if op_map is not None else 0.0,
        "fleet_coverage": round(recorder.fleet_cov, 4),
        "operator_coverage": round(recorder.operator_cov, 4),
        "exploration_time_s": recorder.exploration_time_s,
        "operator_map_time_s": recorder.operator_map_time_s,
        **task_summary(tasks, recorder.operator_map_time_s),
        "tasks": tasks,
        "meetings": kinds.get("meeting", 0),
        "spontaneous_meetings": kinds.get("spontaneous_meeting", 0),
        "missed_meetings": kinds.get("meeting_missed", 0),
        "returns": kinds.get("return", 0),
        "replans": kinds.get("replan", 0),
        "max_operator_update_gap_s": update_gap,
        "planner_calls": len(planner_ms),
        "planner_ms_p50": _percentile(planner_ms, 50),
        "planner_ms_p95": _percentile(planner_ms, 95),
        "planner_ms_max": max(planner_ms) if planner_ms else None,
        **{f"{stage}_ms_{name}": value for stage, ms in relay_ms.items()
           for name, value in (("p50", _percentile(ms, 50)), ("p95", _percentile(ms, 95)),
                               ("max", max(ms) if ms else None))},
        "relay_planner_calls": len(relay_ms["topology"]) + len(relay_ms["assignment"]),
        "sim_s": round(sim_s, 2),
        "wall_s": round(wall_s, 3),
        "rtf": round(sim_s / wall_s, 1) if wall_s > 0 else None,
        "timing_s": {k: round(v, 3) for k, v in engine.timing.items()},
        "radio": {"sent": engine.radio.sent, "delivered": engine.radio.delivered, "lost": engine.radio.lost},
    }


def task_summary(tasks: List[Dict[str, Any]], operator_map_time_s: Optional[float]) -> Dict[str, Any]:
    """Table I's task columns from the per-task entries of :func:`task_entries`.

    The finish time is the later of the operator's map time and the last
    completion, and exists only when every task was accomplished.
    """
    done = [t for t in tasks if t["completed_s"] is not None]
    latencies = [t["completed_s"] - t["discovered_s"] for t in done if t["discovered_s"] is not None]
    transitions = [t["stages"]["T3"] + t["stages"]["T5"] for t in done
                   if t["stages"]["T3"] is not None and t["stages"]["T5"] is not None]
    finish = None
    if operator_map_time_s is not None and len(done) == len(tasks):
        finish = max([operator_map_time_s] + [t["completed_s"] for t in done])
    return {
        "finish_time_s": finish,
        "task_completion_pct": round(100.0 * len(done) / len(tasks), 1) if tasks else None,
        "avg_task_latency_s": round(float(np.mean(latencies)), 2) if latencies else None,
        "max_task_latency_s": round(float(np.max(latencies)), 2) if latencies else None,
        "avg_transition_s": round(float(np.mean(transitions)), 2) if transitions else None,
    }


def _max_update_gap(events, end_s: float) -> Optional[float]:
    """Longest time the operator went without a robot's data (eq. 6's latency)."""
    times = sorted(ev.time_s for ev in events if ev.kind == "operator_update")
    if not times:
        return None
    gaps = np.diff([0.0] + times)
    return round(float(gaps.max()), 2)


def task_entries(monitor, events, reasons: Optional[Dict[int, str]] = None) -> List[Dict[str, Any]]:
    """One metrics.json entry per task of ``monitor`` (a :class:`TaskMonitor`), with stages T1-T5.
    ``reasons``: task id -> why it was not accomplished (default: the monitor's record)."""
    if reasons is None:
        reasons = monitor.unservable
    by_task: Dict[int, Dict[str, float]] = {}
    relays: Dict[int, int] = {}
    for ev in events:
        tid = ev.get("task_id")
        if tid is None:
            continue
        slot = by_task.setdefault(int(tid), {})
        if ev.kind in ("task_received", "task_confirmed", "task_assigned", "task_rejoined") and ev.kind not in slot:
            slot[ev.kind] = ev.time_s
        if ev.kind == "task_rejoined":
            slot[ev.kind] = max(slot.get(ev.kind, ev.time_s), ev.time_s)
        if ev.kind == "task_assigned":
            relays[int(tid)] = int(ev.get("relays", 0))
    out = []
    for tid in sorted(monitor.tasks):
        truth = monitor.tasks[tid]
        slot = by_task.get(tid, {})
        received = slot.get("task_received")
        confirmed = slot.get("task_confirmed")
        rejoined = slot.get("task_rejoined")
        entry = {
            "id": tid,
            "location": list(truth.spec.location),
            "robot": truth.robot,
            "priority": truth.spec.priority,
            "duration_s": truth.spec.duration_s,
            "discovered_s": truth.discovered_s,
            "received_s": received,
            "confirmed_s": confirmed,
            "chain_ready_s": truth.chain_ready_s,
            "completed_s": truth.completed_s,
            "relays": relays.get(tid),
            "chain": list(truth.chain) if truth.completed_s is not None else None,
            "chain_breaks": truth.breaks,
            "stages": {
                "T1": _sub(received, truth.discovered_s),
                "T2": _sub(confirmed, received),
                "T3": _sub(truth.chain_ready_s, confirmed),
                "T4": _sub(truth.completed_s, truth.chain_ready_s),
                "T5": _sub(rejoined, truth.completed_s),
            },
        }
        if truth.completed_s is None:
            entry["unservable_reason"] = reasons.get(tid, NOT_SERVED)
        out.append(entry)
    return out

"""Self-contained HTML reports (one file, pictures embedded as data URIs).

* :func:`write_run_report` -- one mission: key figures, the map, coverage,
  the task stage chart (T1..T5, paper V-B) and a table of tasks.
* :func:`write_compare_report` -- a compare folder: Table I per world and its plots.
* :func:`report_from_dir` -- ``flykites report DIR``: rebuild either from files.
"""

import base64
import html
import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..errors import InputError
from ..outputs import write_json, write_text

# Key figures first (label, metrics key, unit); the rest of metrics.json follows.
KEY_FIGURES: Tuple[Tuple[str, str, str], ...] = (
    ("Exploration time (fleet 99 %)", "exploration_time_s", "s"),
    ("Operator map time (99 %)", "operator_map_time_s", "s"),
    ("Finish time", "finish_time_s", "s"),
    ("Task completion", "task_completion_pct", "%"),
    ("Avg. task latency", "avg_task_latency_s", "s"),
    ("Max. task latency", "max_task_latency_s", "s"),
    ("Avg. transition (T3 + T5)", "avg_transition_s", "s"),
    ("Fleet coverage", "fleet_coverage", "share"),
    ("Operator coverage", "operator_coverage", "share"),
    ("Meetings", "meetings", ""),
    ("Spontaneous meetings", "spontaneous_meetings", ""),
    ("Missed meetings", "missed_meetings", ""),
    ("Returns to the operator", "returns", ""),
    ("Longest operator update gap", "max_operator_update_gap_s", "s"),
    ("Planner calls", "planner_calls", ""),
    ("Planner p50", "planner_ms_p50", "ms"),
    ("Planner p95", "planner_ms_p95", "ms"),
    ("Planner max", "planner_ms_max", "ms"),
    ("Simulated time", "sim_s", "s"),
    ("Wall time", "wall_s", "s"),
    ("Real-time factor", "rtf", "x"),
)
RUN_IMAGES: Tuple[Tuple[str, str], ...] = (
    ("map.png", "Map, trajectories, meetings, returns, tasks and relay chains"),
    ("coverage.png", "Coverage against time (fleet dashed, operator solid)"),
    ("tasks.png", "Task stages T1-T5 per robot and coverage"),
)
STAGE_NAMES = {
    "T1": "discovery to operator reception",
    "T2": "operator interaction",
    "T3": "spread to relay transition",
    "T4": "execution through the chain",
    "T5": "relay to spread transition",
}
_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:1.5em;color:#222;max-width:1200px}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
img{max-width:100%;border:1px solid #ddd;margin:.3em 0}
.note{color:#777;font-style:italic}.bad{color:#b00}
pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.8em}
"""


# ----------------------------------------------------------------------------- html pieces

def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _value(value: Any, unit: str = "") -> str:
    """Text of one metric value: "not reached" for None, percent for shares."""
    if value is None:
        return "not reached"
    if unit == "share" and isinstance(value, (int, float)):
        return f"{100.0 * value:.1f} %"
    if isinstance(value, float):
        text = f"{value:.3f}".rstrip("0").rstrip(".")
    else:
        text = str(value)
    return f"{text} {unit}".rstrip() if unit not in ("", "share") else text


def html_table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    out = ["<table><tr>" + "".join(f"<th>{_esc(h)}</th>" for h in head) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{_esc(c)}</td>" for c in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def image_tag(path: str, alt: str) -> str:
    """``<img>`` with the PNG embedded as a base64 data URI."""
    with open(path, "rb") as handle:
        data = base64.b64encode(handle.read()).decode("ascii")
    return f'<img alt="{_esc(alt)}" src="data:image/png;base64,{data}">'


def page(title: str, body: Sequence[str]) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_esc(title)}</title><style>{_CSS}</style></head><body>\n"
            f"<h1>{_esc(title)}</h1>\n" + "\n".join(body) + "\n</body></html>\n")


# ----------------------------------------------------------------------------- one run

def task_rows(tasks: Sequence[Dict[str, Any]]) -> Tuple[List[str], List[List[str]]]:
    """Header and rows of the task table (times in s; "—" for null)."""
    def t(v: Any) -> str:
        if v is None:
            return "—"
        if isinstance(v, float):
            return f"{v:.1f}"
        return str(v)

    head = ["Task", "Location [m]", "Priority", "Duration [s]", "Robot", "Discovered", "Received",
            "Confirmed", "Chain ready", "Completed", "Latency", "T1", "T2", "T3", "T4", "T5",
            "Relays", "Chain", "Breaks", "Note"]
    rows = []
    for task in tasks:
        stages = task.get("stages") or {}
        loc = task.get("location") or []
        done, seen = task.get("completed_s"), task.get("discovered_s")
        latency = None if done is None or seen is None else done - seen
        rows.append([
            str(task.get("id")), ", ".join(f"{v:.1f}" for v in loc), t(task.get("priority")),
            t(task.get("duration_s")), task.get("robot") or "—", t(seen), t(task.get("received_s")),
            t(task.get("confirmed_s")), t(task.get("chain_ready_s")), t(done), t(latency),
            t(stages.get("T1")), t(stages.get("T2")), t(stages.get("T3")), t(stages.get("T4")),
            t(stages.get("T5")), t(task.get("relays")), " ".join(task.get("chain") or []) or "—",
            t(task.get("chain_breaks")), task.get("unservable_reason") or "",
        ])
    return head, rows


def _flat(prefix: str, value: Any) -> List[Tuple[str, Any]]:
    if isinstance(value, dict):
        out: List[Tuple[str, Any]] = []
        for k, v in value.items():
            out += _flat(f"{prefix}.{k}" if prefix else str(k), v)
        return out
    return [(prefix, value)]


def run_html(metrics: Dict[str, Any], images: Dict[str, str], notes: Sequence[str] = ()) -> str:
    """The HTML text of one run's report from its metrics and PNG paths (name -> path)."""
    title = (f"FlyKites run: {metrics.get('world', '?')} / {metrics.get('method', '?')} / "
             f"{metrics.get('robots', '?')} robots / seed {metrics.get('seed', '?')}")
    body = ["<h2>Key figures</h2>"]
    rows = [(label, _value(metrics.get(key), unit)) for label, key, unit in KEY_FIGURES if key in metrics]
    body.append(html_table(["Metric", "Value"], rows))
    tasks = metrics.get("tasks") or []
    body.append("<h2>Tasks</h2>")
    if tasks:
        body.append("<p>" + "; ".join(f"{k}: {_esc(v)}" for k, v in STAGE_NAMES.items()) + ". Times in s.</p>")
        head, trows = task_rows(tasks)
        body.append(html_table(head, trows))
    else:
        body.append('<p class="note">no assistance tasks in this mission</p>')
    body.append("<h2>Pictures</h2>")
    for name, caption in RUN_IMAGES:
        if name in images and os.path.isfile(images[name]):
            body.append(f"<h3>{_esc(caption)}</h3>")
            body.append(image_tag(images[name], caption))
        else:
            body.append(f'<p class="note">{_esc(name)} not available '
                        f'(it needs the mission trace; rerun with --out to draw it)</p>')
    for note in notes:
        body.append(f'<p class="note">{_esc(note)}</p>')
    shown = {key for _, key, _ in KEY_FIGURES} | {"tasks"}
    rest = []
    for key, value in metrics.items():
        if key not in shown:
            rest += _flat(key, value)
    body.append("<h2>All other metrics</h2>")
    body.append(html_table(["Key", "Value"], [(k, _value(v)) for k, v in rest]))
    body.append("<details><summary>metrics.json</summary><pre>"
                + _esc(json.dumps(metrics, indent=2)) + "</pre></details>")
    return page(title, body)


def write_run_report(out_dir: str, result) -> str:
    """Write ``report.html`` (and map.png, coverage.png, tasks.png when
    missing, metrics.json when missing) for one mission into ``out_dir``.

    Args:
        result: a :class:`flykites.sim.mission.MissionResult`.

    Returns:
        The path of report.html.
    """
    from .plots import coverage_series, plot_coverage, plot_map
    from .tasks_chart import plot_task_stages
    os.makedirs(out_dir, exist_ok=True)
    metrics_path = os.path.join(out_dir, "metrics.json")
    if not os.path.exists(metrics_path):
        write_json(metrics_path, result.metrics)
    images = {name: os.path.join(out_dir, name) for name, _ in RUN_IMAGES}
    if not os.path.exists(images["map.png"]):
        plot_map(images["map.png"], result)
    if not os.path.exists(images["coverage.png"]):
        plot_coverage(images["coverage.png"], {result.metrics["method"]: coverage_series(result.trace)},
                      title=f"{result.world.name}: coverage")
    plot_task_stages(images["tasks.png"], result)
    return write_text(os.path.join(out_dir, "report.html"), run_html(result.metrics, images))


# ----------------------------------------------------------------------------- compare

def write_compare_report(out_dir: str, tables: Dict[str, Tuple[List[str], List[List[str]]]],
                         failures: Sequence[Dict[str, Any]] = (), notes: Sequence[str] = (),
                         paired: Optional[Dict[str, Tuple[List[str], List[List[str]]]]] = None,
                         paired_note: str = "",
                         stages: Optional[Dict[str, Tuple[List[str], List[List[str]]]]] = None,
                         stages_note: str = "") -> str:
    """Write ``report.html`` of a compare folder.

    Args:
        tables: world -> (header, rows) of its Table I.
        failures: dicts with world, method, seed, error, error_file (relative path).
        paired: world -> (header, rows) of its seed-paired table (eval/paired.py).
        paired_note: how to read the paired tables.
        stages: world -> (header, rows) of its stage means (eval/stages.py).
        stages_note: how to read the stage tables.

    Returns:
        The path of report.html; plots/<world>_coverage.png and _latency.png
        are embedded when present.
    """
    body = ["<p>Cells: median (min-max) over seeds; ∞ = not reached within the time limit "
            "(finish time: not all tasks done or the operator's map incomplete); — = no value. "
            "Latency = completion - discovery, averaged over completed tasks.</p>"]
    for world, (head, rows) in tables.items():
        body.append(f"<h2>{_esc(world)}</h2>")
        body.append(html_table(head, rows))
        if paired and world in paired:
            body.append(f"<h3>{_esc(world)}: paired by seed</h3>")
            if paired_note:
                body.append(f'<p class="note">{_esc(paired_note)}</p>')
            body.append(html_table(*paired[world]))
        if stages and world in stages:
            body.append(f"<h3>{_esc(world)}: where the task latency goes</h3>")
            if stages_note:
                body.append(f'<p class="note">{_esc(stages_note)}</p>')
            body.append(html_table(*stages[world]))
        for suffix, caption in (("coverage", "Operator coverage against time"),
                                ("latency", "Latency per task and method")):
            path = os.path.join(out_dir, "plots", f"{world}_{suffix}.png")
            if os.path.isfile(path):
                body.append(image_tag(path, f"{world}: {caption}"))
    if failures:
        body.append("<h2 class=\"bad\">Failed runs</h2>")
        body.append(html_table(["World", "Method", "Seed", "Error", "Traceback"],
                               [(f["world"], f["method"], f["seed"], f["error"], f["error_file"])
                                for f in failures]))
    for note in notes:
        body.append(f'<p class="note">{_esc(note)}</p>')
    return write_text(os.path.join(out_dir, "report.html"), page("FlyKites: comparison of methods", body))


# ----------------------------------------------------------------------------- from a folder

def report_from_dir(directory: str) -> str:
    """Rebuild ``report.html`` in ``directory`` and return its path.

    A compare folder (with ``runs/``) gets its tables, plots and report
    rebuilt from the runs' metrics.  A run folder needs only metrics.json;
    map.png, coverage.png and tasks.png are embedded when present, else
    coverage.png and tasks.png are drawn from coverage.json and metrics.json
    where those suffice; map.png needs the robots' final maps, which the
    folder does not store.

    Raises:
        InputError: the folder has neither runs/ nor metrics.json, or a
            metrics.json that is not valid JSON.
    """
    if not os.path.isdir(directory):
        raise InputError(directory, "not a folder")
    if os.path.isdir(os.path.join(directory, "runs")):
        from .compare import rebuild
        return rebuild(directory)["report.html"]
    metrics_path = os.path.join(directory, "metrics.json")
    if not os.path.isfile(metrics_path):
        raise InputError(directory, "no metrics.json (a run folder) and no runs/ (a compare folder)")
    try:
        with open(metrics_path, "r", encoding="utf-8") as handle:
            metrics = json.load(handle)
    except ValueError as exc:
        raise InputError(metrics_path, f"not valid JSON: {exc}") from None
    if not isinstance(metrics, dict):
        raise InputError(metrics_path, "expected a JSON object of metrics")
    images = {name: os.path.join(directory, name) for name, _ in RUN_IMAGES}
    notes: List[str] = ["rebuilt from metrics.json"]
    _redraw_from_files(directory, metrics, images, notes)
    return write_text(os.path.join(directory, "report.html"), run_html(metrics, images, notes))


def _redraw_from_files(directory: str, metrics: Dict[str, Any], images: Dict[str, str],
                       notes: List[str]) -> None:
    """Draw coverage.png and tasks.png when missing from what the folder has:
    metrics.json alone suffices for the task chart; a coverage.json (written
    by compare runs) adds the coverage curves."""
    from types import SimpleNamespace

    from .plots import plot_coverage
    from .tasks_chart import plot_task_stages
    coverage: Optional[Dict[str, Any]] = None
    cov_path = os.path.join(directory, "coverage.json")
    if os.path.isfile(cov_path):
        try:
            with open(cov_path, "r", encoding="utf-8") as handle:
                data = json.load(handle)
            if isinstance(data, dict) and data.get("t"):
                coverage = data
        except ValueError:
            notes.append("coverage.json is not valid JSON; ignored")
    if coverage is not None and not os.path.isfile(images["coverage.png"]):
        plot_coverage(images["coverage.png"], {str(metrics.get("method", "run")): coverage},
                      title=f"{metrics.get('world', '')}: coverage")
        notes.append("coverage.png drawn from coverage.json")
    if metrics.get("tasks") and not os.path.isfile(images["tasks.png"]):
        plot_task_stages(images["tasks.png"], SimpleNamespace(metrics=metrics, trace=None, coverage=coverage))
        notes.append("tasks.png drawn from metrics.json (relay chains of completed tasks only)")

"""A mission's trace on disk, to look back at a run after it ended.

``events.jsonl``
    every agent event of the mission, in the order the engine drained them,
    one JSON object per line: ``{"time_s": 697.5, "agent": "robot_5",
    "kind": "task_discovered", "data": {...}}``.  Non-finite floats are
    written as JSON's ``Infinity`` / ``NaN`` (Python reads them back).
``trajectories.npz``
    the true positions of every agent: ``names`` (n,), ``times_s`` (T,) and
    ``positions_mm`` (T, n, 2) int32, millimetres in the world frame
    (the recorder's 1 s samples; millimetres keep the file small and the
    comparison of two runs exact).

``flykites run --out DIR`` and every run of ``flykites compare`` write both;
``flykites diverge`` reads them.
"""

import json
import os
import zipfile
from typing import Any, Dict, Iterable, List, Tuple

import numpy as np

from ..agents.interface import AgentEvent
from ..errors import InputError
from ..outputs import json_default

EVENTS_FILE = "events.jsonl"
TRAJECTORIES_FILE = "trajectories.npz"


def event_line(ev: AgentEvent) -> str:
    """One event as the JSON text of its line (no newline)."""
    return json.dumps({"time_s": float(ev.time_s), "agent": ev.agent, "kind": ev.kind, "data": dict(ev.data)},
                      sort_keys=True, default=json_default)


def write_events(path: str, events: Iterable[AgentEvent]) -> None:
    """Write ``events`` to ``path`` as JSON lines (see the module docstring)."""
    with open(path, "w", encoding="utf-8") as handle:
        for ev in events:
            handle.write(event_line(ev))
            handle.write("\n")


def read_events(path: str) -> List[Dict[str, Any]]:
    """The events of ``path`` as plain dicts, in file order.

    Raises:
        InputError: the file cannot be read, or a line is not an event
            object (with its line number).
    """
    try:
        handle = open(path, "r", encoding="utf-8")
    except OSError as exc:
        raise InputError(path, f"cannot read the event log ({exc.strerror})") from None
    out = []
    with handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except ValueError as exc:
                raise InputError(path, f"expected one JSON object per line ({exc})", line=number) from None
            if not isinstance(rec, dict) or not {"time_s", "agent", "kind"} <= set(rec):
                raise InputError(path, "expected an event with time_s, agent and kind", line=number)
            if not isinstance(rec["time_s"], (int, float)) or isinstance(rec["time_s"], bool):
                raise InputError(path, f"expected a number, got {rec['time_s']!r}", line=number, field="time_s")
            rec.setdefault("data", {})
            out.append(rec)
    return out


def write_trajectories(path: str, names: List[str], times_s: np.ndarray, positions: np.ndarray) -> None:
    """Write true positions (T, n, 2) [m] sampled at ``times_s`` (T,) [s]."""
    pos = np.asarray(positions, dtype=float).reshape(len(times_s), len(names), 2)
    np.savez_compressed(path, names=np.asarray(names, dtype=str),
                        times_s=np.asarray(times_s, dtype=float),
                        positions_mm=np.round(pos * 1000.0).astype(np.int32))


def read_trajectories(path: str) -> Tuple[List[str], np.ndarray, np.ndarray]:
    """``(names, times_s (T,), positions_mm (T, n, 2) int)`` of ``path``.

    Raises:
        InputError: the file is missing, not an npz file, or lacks an array.
    """
    if not os.path.isfile(path):
        raise InputError(path, "no trajectory file (written by flykites run --out and by compare runs)")
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(path, f"not a trajectory file ({exc or type(exc).__name__})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError(path, "not a trajectory file (a single array, expected an .npz archive of three)")
    try:
        with data:
            names = [str(n) for n in data["names"]]
            times = np.asarray(data["times_s"], dtype=float)
            pos = np.asarray(data["positions_mm"])
    except KeyError as exc:
        raise InputError(path, f"expected the arrays names, times_s and positions_mm; {exc} is missing") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(path, f"not a trajectory file ({exc or type(exc).__name__})") from None
    if pos.shape != (len(times), len(names), 2):
        raise InputError(path, f"positions_mm has shape {pos.shape}, expected ({len(times)}, {len(names)}, 2)")
    return names, times, pos


def write_trace_files(folder: str, trace) -> None:
    """Write ``events.jsonl`` and ``trajectories.npz`` of a :class:`~flykites.sim.recorder.Trace`."""
    write_events(os.path.join(folder, EVENTS_FILE), trace.events)
    write_trajectories(os.path.join(folder, TRAJECTORIES_FILE), trace.names,
                       np.asarray(trace.times_s, dtype=float), trace.positions_array())

"""Writing the project's output files: whole or not at all, and JSON with
numpy values in it; and reading a JSON output back.

A file is written to a temporary file beside it and moved into place, so a
crash or a full disk never leaves half a report for a reader.  JSON comes in
two flavours, because readers differ:

- files the project reads back itself (``metrics.json``, ``events.jsonl``)
  keep ``Infinity`` and ``NaN`` (Python's ``json`` reads them), so an undone
  task's infinite latency survives a round trip;
- text that other tools parse (the ``data`` of ROS event messages, the
  strings of a bag) is strict JSON: :func:`plain` writes a non-finite float
  as ``null``.
"""

import json
import math
import os
from typing import Any, Optional

import numpy as np


def json_default(value: Any) -> Any:
    """The ``default`` hook of :func:`json.dump`: numpy scalars and arrays as
    numbers and lists; anything else as its text, so no run is lost to a type.
    (Tuples, dicts and non-finite floats ``json`` writes as they are.)"""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def plain(value: Any) -> Any:
    """A strict-JSON copy of ``value``: tuples -> lists, numpy scalars and
    arrays -> Python values, dict keys -> text, +-inf and nan -> None, any
    other object -> its text."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (bool, np.bool_)):        # before int: bool is an int
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)


def write_text(path: str, text: str) -> str:
    """Write ``text`` to ``path`` through a temporary file beside it (removed
    again if the write fails; named by process, so two writers never share
    one; made with ``open`` so the file gets the usual permissions).
    Returns ``path``."""
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def write_json(path: str, data: Any, indent: int = 2, sort_keys: bool = False) -> str:
    """Write ``data`` as JSON with :func:`write_text` (numpy values via
    :func:`json_default`, non-finite floats as ``Infinity``/``NaN``).
    Returns ``path``."""
    return write_text(path, json.dumps(data, indent=indent, sort_keys=sort_keys, default=json_default) + "\n")


def read_json(path: str) -> Optional[Any]:
    """The JSON value in ``path``, or None when the file is missing,
    unreadable or not JSON (a run that failed or was cut short)."""
    try:
        with open(path, "r", encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, ValueError):
        return None

"""Seed-paired comparison of each method with a reference method.

Missions are chaotic: one changed decision early on sends the fleet another
way, so a single seed of two methods can differ by hundreds of seconds either
way (cave, FlyKites alone: operator-map times 1357.5-2057.0 s over ten
seeds).  A table of medians then orders methods by chance as often as by
merit.  Runs of the same world and seed share the world, the tasks and the
robots' random draws, so here each method is compared with the reference
seed by seed:

* the difference ``method - reference`` of every seed both ran (median and
  range over the seeds);
* wins and losses: the seeds on which the method is better or worse (lower
  times and latencies, higher task completion); equal values are ties;
* ``p``: the two-sided exact sign test over the seeds that differ (wins
  against losses, 1/2 each under "no difference").  With n such seeds ``p``
  is never below 2^(1-n): 0.0625 for five seeds, 0.002 for ten.

A time never reached (a run that did not finish its tasks) counts as
infinite, so such a run loses against one that finished.  So does the
latency of a run that left a task undone (that task's latency is
infinite): averaged over its completed tasks only, op-sta's latency on the
cave (one task of five, the nearest) would "beat" every method that served
all five.  A run without tasks has no latency and leaves that seed out.
"""

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from .compare import NOT_REACHED_IS_INF, load_runs, pipe_table

# (metrics key, title, decimals, higher is better)
PAIRED_METRICS: Tuple[Tuple[str, str, int, bool], ...] = (
    ("task_completion_pct", "Task completion [%]", 0, True),
    ("finish_time_s", "Finish time [s]", 1, False),
    ("avg_task_latency_s", "Avg. task latency [s]", 1, False),
    ("max_task_latency_s", "Max. task latency [s]", 1, False),
    ("operator_map_time_s", "Operator map time [s]", 1, False),
)
_LATENCIES = frozenset({"avg_task_latency_s", "max_task_latency_s"})


@dataclass(frozen=True)
class PairedResult:
    """One method against the reference on one metric of one world.

    Attributes:
        seeds: the seeds both methods have a value for.
        diffs: ``method - reference`` per seed, in ``seeds`` order (inf
            when only one of them reached the time).
        wins, losses, ties: seeds on which the method is better, worse, equal.
        p_sign: two-sided exact sign test over wins + losses (1.0 if none).
    """

    seeds: Tuple[int, ...]
    diffs: Tuple[float, ...]
    wins: int
    losses: int
    ties: int
    p_sign: float

    @property
    def median_diff(self) -> Optional[float]:
        """The median difference; nan when it falls between a -inf and a +inf one."""
        if not self.diffs:
            return None
        with np.errstate(invalid="ignore"):
            return float(np.median(self.diffs))


def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test: the probability, with each of the
    ``wins + losses`` seeds going either way with 1/2, of a split at least as
    uneven as the one seen."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n    # exact integers: no overflow
    return min(1.0, 2.0 * tail)


def _value(metrics: Dict[str, Any], key: str) -> Optional[float]:
    v = metrics.get(key)
    if key in _LATENCIES and metrics.get("tasks") and float(metrics.get("task_completion_pct") or 0.0) < 100.0:
        return math.inf                      # an undone task's latency is infinite
    if v is None:
        return math.inf if key in NOT_REACHED_IS_INF else None
    return float(v)


def _difference(a: float, b: float) -> float:
    """a - b, with two infinite times taken as equal."""
    if math.isinf(a) and math.isinf(b) and (a > 0) == (b > 0):
        return 0.0
    return a - b


def paired(method_runs: Dict[int, Dict[str, Any]], reference_runs: Dict[int, Dict[str, Any]],
           key: str, higher_is_better: bool = False) -> PairedResult:
    """Compare two methods seed by seed on metric ``key``.

    Args:
        method_runs, reference_runs: seed -> metrics dict of one world.
        key: a metrics key (see :data:`PAIRED_METRICS`).
        higher_is_better: True for task completion, False for times.
    """
    seeds, diffs = [], []
    wins = losses = ties = 0
    for seed in sorted(set(method_runs) & set(reference_runs)):
        a, b = _value(method_runs[seed], key), _value(reference_runs[seed], key)
        if a is None or b is None:
            continue
        d = _difference(a, b)
        seeds.append(seed)
        diffs.append(d)
        better = d > 0 if higher_is_better else d < 0
        if d == 0:
            ties += 1
        elif better:
            wins += 1
        else:
            losses += 1
    return PairedResult(tuple(seeds), tuple(diffs), wins, losses, ties, sign_test_p(wins, losses))


def _by_seed(runs: Sequence[Any], world: str, method: str) -> Dict[int, Dict[str, Any]]:
    return {r.seed: r.metrics for r in runs if r.world == world and r.method == method and r.metrics is not None}


def reference_method(methods: Sequence[str]) -> str:
    """flykites when it was compared, else the first method."""
    return "flykites" if "flykites" in methods else methods[0]


def paired_rows(runs: Sequence[Any], world: str, methods: Sequence[str]) -> List[Dict[str, Any]]:
    """One row per method other than the reference: a :class:`PairedResult` per metric."""
    ref = reference_method(methods)
    ref_runs = _by_seed(runs, world, ref)
    rows = []
    for method in methods:
        if method == ref:
            continue
        mine = _by_seed(runs, world, method)
        rows.append({"method": method, "reference": ref,
                     "cells": {key: paired(mine, ref_runs, key, higher)
                               for key, _, _, higher in PAIRED_METRICS}})
    return rows


def _fmt(value: float, decimals: int) -> str:
    if math.isnan(value):
        return "±∞"                  # a median between a -inf and a +inf difference
    if math.isinf(value):
        return "+∞" if value > 0 else "-∞"
    if round(value, decimals) == 0.0:
        value = 0.0                  # no "-0.0"
    return f"{value:+.{decimals}f}"


def format_paired(result: PairedResult, decimals: int) -> str:
    """"median diff (min..max), W-L, p" or "—" without a common seed."""
    if not result.diffs:
        return "—"
    lo, hi = min(result.diffs), max(result.diffs)
    spread = "" if lo == hi else f" ({_fmt(lo, decimals)}..{_fmt(hi, decimals)})"
    return f"{_fmt(result.median_diff, decimals)}{spread}, {result.wins}-{result.losses}, p={result.p_sign:.3g}"


PAIRED_NOTE = ("Paired by seed against {ref} (same world, seed and tasks): method - {ref}, median "
               "(min..max) over the seeds both ran; W-L = seeds on which the method is better - worse "
               "(lower times and latencies, higher completion); p = two-sided exact sign test over the "
               "seeds that differ (with n such seeds never below 2^(1-n): 0.0625 for five, 0.002 for ten). "
               "∞: one of the two never reached the time; a run that left a task undone has infinite "
               "latency here; ±∞: the median falls between a -∞ and a +∞ difference.")


def paired_html_table(rows: List[Dict[str, Any]]) -> Tuple[List[str], List[List[str]]]:
    """(header, cell rows) of :func:`paired_rows`-style rows ({"method", "cells"})."""
    head = ["Method"] + [title for _, title, _, _ in PAIRED_METRICS]
    return head, [[row["method"]] + [format_paired(row["cells"][key], dec) for key, _, dec, _ in PAIRED_METRICS]
                  for row in rows]


def _markdown(heading: str, rows: List[Dict[str, Any]]) -> str:
    return pipe_table(heading, *paired_html_table(rows))


def paired_markdown(world: str, rows: List[Dict[str, Any]]) -> str:
    if not rows:
        return ""
    return _markdown(f"### {world}: paired against {rows[0]['reference']}", rows)


def paired_csv_header() -> List[str]:
    head = ["world", "method", "reference"]
    for key, _, _, _ in PAIRED_METRICS:
        head += [f"{key}_diff_median", f"{key}_diff_min", f"{key}_diff_max", f"{key}_wins", f"{key}_losses",
                 f"{key}_ties", f"{key}_p_sign"]
    return head


def _csv_num(value: Optional[float]) -> str:
    if value is None:
        return ""
    if math.isnan(value):
        return "nan"                 # the markdown's ±∞
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(round(value, 3))


def paired_csv_rows(world: str, rows: List[Dict[str, Any]]) -> List[List[str]]:
    out = []
    for row in rows:
        line = [world, row["method"], row["reference"]]
        for key, _, _, _ in PAIRED_METRICS:
            r = row["cells"][key]
            if r.diffs:
                line += [_csv_num(r.median_diff), _csv_num(min(r.diffs)), _csv_num(max(r.diffs))]
            else:
                line += ["", "", ""]
            line += [str(r.wins), str(r.losses), str(r.ties), repr(round(r.p_sign, 4))]
        out.append(line)
    return out


# The inputs two compare folders must share for their seeds to pair: the same
# robots and tasks (the worlds are matched by name, the methods by name).
_SHARED_INPUTS = ("robots", "random_tasks", "time_limit_s")


def paired_folders(base: str, other: str) -> str:
    """Markdown: every world x method that compare folders ``base`` and
    ``other`` both hold, ``other`` against ``base`` seed by seed (two
    variants of a method, for example ``--config`` A and B).

    Raises:
        InputError: a folder without runs, no world x method in common, or
            folders run with other robots, task counts or time limits.
    """
    manifests = []
    for folder in (base, other):
        if not os.path.isdir(os.path.join(folder, "runs")):
            raise InputError(folder, "not a compare folder (no runs/)")
        path = os.path.join(folder, "compare.json")
        try:
            with open(path, "r", encoding="utf-8") as handle:
                manifests.append(json.load(handle))
        except (OSError, ValueError):
            manifests.append({})
    for key in _SHARED_INPUTS:
        # A key both manifests hold must agree (None too: the config's time limit).
        if key in manifests[0] and key in manifests[1] and manifests[0][key] != manifests[1][key]:
            raise InputError(other, f"{key} is {manifests[1][key]!r} here but {manifests[0][key]!r} in {base}: "
                                    f"the seeds do not pair", field=key)
    runs_a, worlds_a, methods_a = load_runs(base)
    runs_b, worlds_b, methods_b = load_runs(other)
    # Without a manifest, the runs' own metrics still tell the fleet size.
    fleets = [{r.metrics.get("robots") for r in runs if r.metrics is not None} - {None} for runs in (runs_a, runs_b)]
    if fleets[0] and fleets[1] and fleets[0] != fleets[1]:
        raise InputError(other, f"robots is {sorted(fleets[1])} here but {sorted(fleets[0])} in {base}: "
                                f"the seeds do not pair", field="robots")
    lines = [f"Paired by seed: {other} - {base}, median (min..max) over the seeds both ran; W-L = seeds on "
             f"which {other} is better - worse; p = two-sided exact sign test.", ""]
    found = False
    for world in [w for w in worlds_a if w in worlds_b]:
        rows = []
        for method in [m for m in methods_a if m in methods_b]:
            a, b = _by_seed(runs_a, world, method), _by_seed(runs_b, world, method)
            if set(a) & set(b):
                rows.append({"method": method,
                             "cells": {key: paired(b, a, key, higher) for key, _, _, higher in PAIRED_METRICS}})
        if rows:
            lines.append(_markdown(f"### {world}", rows))
            found = True
    if not found:
        raise InputError(other, f"no world x method with a common seed in {base}")
    return "\n".join(lines)

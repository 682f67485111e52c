"""Tests of flykites.eval.compare: parallel runs, isolation of failures, caching, Table I."""

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from flykites.errors import InputError
from flykites.eval.compare import (COLUMNS, RunOutcome, cell_stats, compare, csv_header, format_cell,
                                   markdown_table, run_key, table_rows, world_dependencies)
from flykites.eval.report import report_from_dir
from flykites.sim.trace_files import read_events, read_trajectories

ROBOTS = 2
LIMIT_S = 120.0


def tiny_world(folder: Path, name: str = "room") -> Path:
    """A 12 m x 8 m world of two rooms joined by a door, with two tasks."""
    free = np.zeros((80, 120), dtype=bool)
    free[5:75, 5:55] = True
    free[5:75, 65:115] = True
    free[35:45, 55:65] = True
    path = folder / f"{name}.png"
    Image.fromarray(np.where(free[::-1], 255, 0).astype(np.uint8), mode="L").save(str(path))
    (folder / f"{name}.tasks.yaml").write_text(
        "tasks:\n"
        "  - {id: 1, location: [3.0, 5.0], priority: 1, duration_s: 20}\n"
        "  - {id: 2, location: [9.0, 4.0], priority: 2, duration_s: 20}\n")
    return path


def mtimes(out: Path) -> dict:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in (out / "runs").rglob("metrics.json")}


def run_compare(world, out, methods, seeds, **kw):
    return compare([str(world)], methods, seeds, workers=kw.pop("workers", 2), out=str(out), robots=ROBOTS,
                   time_limit_s=kw.pop("time_limit_s", LIMIT_S), progress=False, **kw)


def test_compare_tables_failures_and_cache(tmp_path):
    world = tiny_world(tmp_path)
    out = tmp_path / "cmp"
    first = run_compare(world, out, ["full-comm", "no-such-method"], 2)

    # Every world x method x seed is accounted for; the unknown method fails alone.
    assert len(first.runs) == 4 and first.executed == 4 and first.failed == 2
    status = {(r.method, r.seed): r.status for r in first.runs}
    assert status == {("full-comm", 0): "ok", ("full-comm", 1): "ok",
                      ("no-such-method", 0): "failed", ("no-such-method", 1): "failed"}
    for seed in (0, 1):
        err = out / "runs" / "room" / "no-such-method" / str(seed) / "error.txt"
        assert "no-such-method" in err.read_text() and "Traceback" in err.read_text()
        assert not (err.parent / "metrics.json").exists()
        good = out / "runs" / "room" / "full-comm" / str(seed)
        metrics = json.loads((good / "metrics.json").read_text())
        assert metrics["method"] == "full-comm" and metrics["seed"] == seed and metrics["robots"] == ROBOTS
        assert len(metrics["tasks"]) == 2
        cov = json.loads((good / "coverage.json").read_text())
        assert len(cov["t"]) == len(cov["operator"]) > 0 and [t["id"] for t in cov["tasks"]] == [1, 2]
        assert len((good / "key.txt").read_text().strip()) == 64
        # The mission's trace, for flykites diverge.
        names, times, _ = read_trajectories(str(good / "trajectories.npz"))
        events = read_events(str(good / "events.jsonl"))
        assert len(times) > 0 and events and {e["agent"] for e in events} <= set(names)

    # table.md: one table for the world, a row per method in the given order, Table I columns.
    md_all = (out / "table.md").read_text()
    md, paired_md = md_all.split("## Paired by seed")      # Table I first, then the paired tables
    assert "### room" in md
    header = next(line for line in md.splitlines() if line.startswith("| Method"))
    assert [c.strip() for c in header.strip("|").split("|")] == \
        ["Method"] + [title for _, title, _, _ in COLUMNS] + ["Runs"]
    body = [line for line in md.splitlines() if line.startswith("| ") and not line.startswith("| Method")]
    assert [line.split("|")[1].strip() for line in body] == ["full-comm", "no-such-method"]
    assert body[1].count("—") == len(COLUMNS) and body[1].rstrip(" |").endswith("0/2")

    # The paired table compares each method with the first (no flykites here), seed by seed.
    assert "### room: paired against full-comm" in paired_md
    paired_body = [line for line in paired_md.splitlines() if line.startswith("| no-such-method")]
    assert len(paired_body) == 1 and paired_body[0].count("—") == 5     # no run: no common seed
    assert (out / "paired.csv").read_text().startswith("world,method,reference,")

    # Where the latency goes: the tasks of both seeds pooled per method (full-comm serves none).
    assert "## Where the task latency goes" in paired_md and "### room: where the task latency goes" in paired_md
    stages = list(csv.reader((out / "stages.csv").open()))
    assert stages[0][:4] == ["world", "method", "tasks", "served"]
    assert [r[:4] for r in stages[1:]] == [["room", "full-comm", "4", "0"]]
    assert "where the task latency goes" in (out / "report.html").read_text()

    # table.csv: median/min/max columns that agree with the runs' metrics.
    rows = list(csv.reader((out / "table.csv").open()))
    assert rows[0] == csv_header()
    assert [r[:4] for r in rows[1:]] == [["room", "full-comm", "2", "2"], ["room", "no-such-method", "0", "2"]]
    got = dict(zip(rows[0], rows[1]))
    runs = [json.loads((out / "runs" / "room" / "full-comm" / str(s) / "metrics.json").read_text())
            for s in (0, 1)]
    op = [r["operator_map_time_s"] if r["operator_map_time_s"] is not None else math.inf for r in runs]
    assert float(got["operator_map_time_s_median"]) == pytest.approx(float(np.median(op)))
    assert float(got["operator_map_time_s_min"]) == pytest.approx(min(op))
    finish = [r["finish_time_s"] if r["finish_time_s"] is not None else math.inf for r in runs]
    assert float(got["finish_time_s_max"]) == pytest.approx(max(finish))
    assert all(v == "" for k, v in zip(rows[0], rows[2]) if k.endswith(("_median", "_min", "_max")))
    for name in ("plots/room_coverage.png", "plots/room_latency.png", "report.html"):
        assert (out / name).stat().st_size > 1000
    assert "data:image/png;base64," in (out / "report.html").read_text()

    # Same inputs again: nothing runs, nothing is rewritten.
    before = mtimes(out)
    again = run_compare(world, out, ["full-comm"], 2)
    assert again.executed == 0 and again.cached == 2 and again.failed == 0
    assert mtimes(out) == before

    # A new seed runs alone; a changed input (time limit) invalidates the cache.
    more = run_compare(world, out, ["full-comm"], [0, 1, 2])
    assert more.executed == 1 and more.cached == 2
    assert [r.seed for r in more.runs if r.status == "ok"] == [2]
    changed = run_compare(world, out, ["full-comm"], [0], time_limit_s=LIMIT_S + 10)
    assert changed.executed == 1

    # flykites report DIR rebuilds the tables of a compare folder from runs/.
    (out / "table.md").unlink()
    report_from_dir(str(out))
    assert "| full-comm |" in (out / "table.md").read_text()


def test_exception_in_one_run_is_isolated(tmp_path, monkeypatch):
    import flykites.sim.mission as mission
    real = mission.run_mission

    def flaky(world, method="flykites", robots=8, seed=0, **kw):
        if seed == 1:
            raise RuntimeError("simulated crash in seed 1")
        return real(world, method=method, robots=robots, seed=seed, **kw)

    monkeypatch.setattr(mission, "run_mission", flaky)
    world = tiny_world(tmp_path)
    result = run_compare(world, tmp_path / "out", ["full-comm"], 2, workers=0)
    assert [(r.seed, r.status) for r in result.runs] == [(0, "ok"), (1, "failed")]
    assert "simulated crash in seed 1" in result.runs[1].error
    assert "RuntimeError" in (tmp_path / "out" / "runs" / "room" / "full-comm" / "1" / "error.txt").read_text()
    assert "| full-comm |" in (tmp_path / "out" / "table.md").read_text()


def test_cells_inf_and_missing():
    # A time that was never reached is infinite; other null values are dropped.
    assert cell_stats([100.0, None, 300.0], "finish_time_s") == (300.0, 100.0, math.inf)
    assert cell_stats([10.0, None, 30.0], "avg_task_latency_s") == (20.0, 10.0, 30.0)
    assert cell_stats([None, None], "avg_task_latency_s") is None
    assert format_cell(None, 1) == "—"
    assert format_cell((math.inf, math.inf, math.inf), 1) == "∞"
    assert format_cell((2.0, 1.0, 4.5), 1) == "2.0 (1.0-4.5)"

    def metrics(done, finish, lat):
        return {"task_completion_pct": done, "finish_time_s": finish, "avg_task_latency_s": lat,
                "max_task_latency_s": lat, "exploration_time_s": 50.0, "operator_map_time_s": 60.0,
                "tasks": [{"id": 1}]}

    runs = [RunOutcome("cave", "op-sta", 0, "ok", "", metrics(60.0, None, 100.0)),
            RunOutcome("cave", "op-sta", 1, "ok", "", metrics(100.0, 900.0, 120.0)),
            RunOutcome("cave", "flykites", 0, "failed", "", None, "boom")]
    rows = table_rows(runs, "cave", ["op-sta", "flykites"])
    text = markdown_table("cave", rows)
    op_row = next(line for line in text.splitlines() if line.startswith("| op-sta"))
    cells = [c.strip() for c in op_row.strip("|").split("|")]
    assert cells[1:3] == ["80 (60-100)", "∞ (900.0-∞)"] and cells[-1] == "2/2"
    fk_row = next(line for line in text.splitlines() if line.startswith("| flykites"))
    assert fk_row.count("—") == len(COLUMNS) and "0/1" in fk_row


def test_cache_key_covers_world_files(tmp_path):
    bitmap = tmp_path / "floor.png"
    Image.fromarray(np.full((40, 60), 255, np.uint8), mode="L").save(str(bitmap))
    (tmp_path / "robots.inc").write_text("define bot position ( size [0.3 0.3 0.2] )\n")
    world = tmp_path / "w.world"
    world.write_text('include "robots.inc"\nfloorplan ( bitmap "floor.png" size [6 4 1] pose [3 2 0 0] )\n'
                     'bot ( name "robot_1" pose [1 1 0 0] )\n')
    deps = {os.path.basename(p) for p in world_dependencies(str(world))}
    assert deps == {"w.world", "robots.inc", "floor.png"}
    key = lambda **kw: run_key(str(world), None, 0, kw.get("method", "full-comm"), kw.get("seed", 0), 2,
                               None, {"dt_s": kw.get("dt", 0.5)})
    base = key()
    assert key() == base
    assert len({base, key(method="flykites"), key(seed=1), key(dt=0.25)}) == 4
    Image.fromarray(np.full((40, 60), 0, np.uint8), mode="L").save(str(bitmap))
    assert key() != base


def test_cache_key_covers_the_library_source(tmp_path, monkeypatch):
    """A changed algorithm must not be answered from the cache."""
    import flykites.eval.compare as compare
    world = tmp_path / "w.png"
    Image.fromarray(np.full((40, 60), 255, np.uint8), mode="L").save(str(world))
    digest = compare.source_digest()
    assert len(digest) == 64 and compare.source_digest() == digest
    before = run_key(str(world), None, 0, "flykites", 0, 2, None, {})
    monkeypatch.setattr(compare, "source_digest", lambda: "0" * 64)
    assert run_key(str(world), None, 0, "flykites", 0, 2, None, {}) != before


def test_a_bad_task_file_or_a_file_for_out_stops_compare_before_any_run(tmp_path):
    """Malformed input is one input error, not every run failing with it."""
    world = tiny_world(tmp_path)
    tasks = tmp_path / "room.tasks.yaml"
    good = tasks.read_text()
    tasks.write_text(good.replace("duration_s: 20}", "duration_s: -5}", 1))
    with pytest.raises(InputError) as err:
        compare([str(world)], ["full-comm"], 1, 1, str(tmp_path / "o"), progress=False)
    assert err.value.path == str(tasks) and (err.value.line, err.value.field) == (2, "duration_s")
    assert not (tmp_path / "o").exists()
    tasks.write_text(good)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        compare([str(world)], ["full-comm"], 1, 1, str(tmp_path / "afile"), progress=False)


def test_bad_inputs_raise_input_error(tmp_path):
    world = tiny_world(tmp_path)
    with pytest.raises(InputError):
        compare([str(tmp_path / "missing.png")], ["full-comm"], 1, 1, str(tmp_path / "o"), progress=False)
    with pytest.raises(InputError):
        compare([str(world)], ["full-comm"], 0, 1, str(tmp_path / "o"), progress=False)
    other = tmp_path / "b"
    other.mkdir()
    twin = tiny_world(other)
    with pytest.raises(InputError):
        compare([str(world), str(twin)], ["full-comm"], 1, 1, str(tmp_path / "o"), progress=False)


def test_a_broken_run_is_counted_not_dropped_and_a_bad_manifest_is_an_input_error(tmp_path, capsys):
    world = tiny_world(tmp_path)
    out = tmp_path / "cmp"
    run_compare(world, out, ["full-comm"], 3)
    runs = out / "runs" / "room" / "full-comm"
    (runs / "0" / "metrics.json").write_text('{"broken')
    metrics = json.loads((runs / "1" / "metrics.json").read_text())
    metrics["finish_time_s"] = "late"
    (runs / "1" / "metrics.json").write_text(json.dumps(metrics))
    report_from_dir(str(out))
    err = capsys.readouterr().err
    assert err.count("the run counts as failed") == 2
    row = [line for line in (out / "table.md").read_text().splitlines() if line.startswith("| full-comm")][0]
    assert row.endswith("| 1/3 |")
    (out / "compare.json").write_text(json.dumps({"worlds": ["room"], "methods": "full-comm"}))
    with pytest.raises(InputError) as info:
        report_from_dir(str(out))
    assert info.value.field == "methods"

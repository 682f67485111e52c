"""Tests of flykites.eval.stages: the stage means of the compare tables."""

from types import SimpleNamespace

import pytest

from flykites.eval.stages import (HEADER, stage_row, stage_rows, stages_csv_header, stages_csv_rows,
                                  stages_markdown, table_cells)


def task(discovered, received, confirmed, ready, completed, t5=None, relays=2):
    """A task dict as metrics.json holds it; None times for a task not served."""
    def gap(a, b):
        return None if a is None or b is None else b - a
    return {"discovered_s": discovered, "received_s": received, "confirmed_s": confirmed,
            "chain_ready_s": ready, "completed_s": completed, "relays": relays,
            "stages": {"T1": gap(discovered, received), "T2": gap(received, confirmed),
                       "T3": gap(confirmed, ready), "T4": gap(ready, completed), "T5": t5}}


def test_the_stage_means_add_up_to_the_mean_latency_of_the_served_tasks():
    tasks = [task(100.0, 150.0, 160.0, 400.0, 450.0, t5=80.0, relays=3),
             task(300.0, 320.0, 330.0, 530.0, 590.0, t5=None, relays=1),     # ended the mission
             task(900.0, 1000.0, 1010.0, None, None)]                        # never served
    row = stage_row("flykites", tasks)
    assert (row["tasks"], row["served"]) == (3, 2)
    assert row["stages"] == {"T1": 35.0, "T2": 10.0, "T3": 220.0, "T4": 55.0}
    assert row["latency"] == pytest.approx(((450.0 - 100.0) + (590.0 - 300.0)) / 2)
    assert sum(row["stages"].values()) == pytest.approx(row["latency"])
    assert (row["t5"], row["t5_tasks"]) == (80.0, 1)
    assert row["relays"] == 2.0


def test_a_method_that_served_nothing_has_no_means():
    row = stage_row("op-sta", [task(100.0, 150.0, 160.0, None, None)])
    assert (row["tasks"], row["served"]) == (1, 0)
    assert row["latency"] is None and set(row["stages"].values()) == {None} and row["t5"] is None
    cells = table_cells(row)
    assert cells[:2] == ["op-sta", "0/1"] and cells[2:] == ["—"] * (len(HEADER) - 2)


def test_rows_pool_the_seeds_of_one_world_and_leave_failed_runs_out():
    def run(world, method, seed, tasks, status="ok"):
        return SimpleNamespace(world=world, method=method, seed=seed, status=status,
                               metrics=None if status == "failed" else {"tasks": tasks})
    runs = [run("cave", "flykites", 0, [task(0.0, 10.0, 20.0, 120.0, 170.0)]),
            run("cave", "flykites", 1, [task(0.0, 30.0, 40.0, 340.0, 390.0)]),
            run("cave", "flykites", 2, [], status="failed"),
            run("cave", "op-dm", 0, [task(0.0, 10.0, 20.0, 70.0, 120.0, relays=0)]),
            run("cave", "full-comm", 0, []),                                 # no tasks: no row
            run("emporium", "flykites", 0, [task(0.0, 1.0, 2.0, 3.0, 4.0)])]
    rows = stage_rows(runs, "cave", ["flykites", "op-dm", "full-comm"])
    assert [r["method"] for r in rows] == ["flykites", "op-dm"]
    assert rows[0]["served"] == 2 and rows[0]["stages"]["T3"] == 200.0 and rows[0]["latency"] == 280.0
    assert rows[1]["relays"] == 0.0

    md = stages_markdown("cave", rows)
    lines = md.splitlines()
    assert lines[0] == "### cave: where the task latency goes"
    assert lines[2] == "| " + " | ".join(HEADER) + " |"
    assert lines[4].startswith("| flykites | 2/2 | 20.0 | 10.0 | 200.0 | 50.0 | 280.0 | — | 2.00 |")

    csv_rows = stages_csv_rows("cave", rows)
    assert all(len(r) == len(stages_csv_header()) for r in csv_rows)
    got = dict(zip(stages_csv_header(), csv_rows[0]))
    assert got["T3_mean_s"] == "200.000" and got["T5_mean_s"] == "" and got["T5_tasks"] == "0"

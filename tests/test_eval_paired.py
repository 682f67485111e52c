"""Tests of flykites.eval.paired: seed-by-seed comparison of methods."""

import math

import pytest
from scipy import stats

from flykites.eval.compare import RunOutcome
from flykites.eval.paired import (PAIRED_METRICS, format_paired, paired, paired_markdown, paired_rows,
                                  reference_method, sign_test_p)


@pytest.mark.parametrize("wins,losses", [(5, 0), (3, 2), (0, 4), (10, 0), (8, 2), (7, 5), (1, 9), (0, 0)])
def test_the_sign_test_is_the_exact_two_sided_binomial_test(wins, losses):
    expected = 1.0 if wins + losses == 0 else stats.binomtest(wins, wins + losses, 0.5).pvalue
    assert sign_test_p(wins, losses) == pytest.approx(expected, rel=1e-12)


def test_five_seeds_can_never_reach_five_percent():
    assert sign_test_p(5, 0) == pytest.approx(0.0625)
    assert sign_test_p(10, 0) == pytest.approx(2.0 / 1024.0)


def m(finish=None, op=None, avg=None, pct=100.0, tasks=({"id": 1, "discovered_s": 10.0, "completed_s": 100.0},)):
    return {"finish_time_s": finish, "operator_map_time_s": op, "avg_task_latency_s": avg,
            "max_task_latency_s": avg, "task_completion_pct": pct, "tasks": list(tasks)}


def test_lower_times_win_and_the_differences_are_per_seed():
    method = {0: m(900.0), 1: m(1100.0), 2: m(1000.0), 3: m(800.0)}
    ref = {0: m(1000.0), 1: m(1000.0), 2: m(1000.0), 4: m(1.0)}       # seed 3 and 4: one side only
    r = paired(method, ref, "finish_time_s")
    assert r.seeds == (0, 1, 2)
    assert r.diffs == (-100.0, 100.0, 0.0)
    assert (r.wins, r.losses, r.ties) == (1, 1, 1)
    assert r.median_diff == 0.0 and r.p_sign == 1.0


def test_higher_completion_wins():
    r = paired({0: m(pct=100.0), 1: m(pct=80.0)}, {0: m(pct=60.0), 1: m(pct=80.0)}, "task_completion_pct",
               higher_is_better=True)
    assert (r.wins, r.losses, r.ties) == (1, 0, 1)


def test_a_time_never_reached_loses_and_two_never_reached_tie():
    method = {0: m(None), 1: m(None), 2: m(500.0)}
    ref = {0: m(700.0), 1: m(None), 2: m(None)}
    r = paired(method, ref, "finish_time_s")
    assert r.diffs[0] == math.inf and r.diffs[1] == 0.0 and r.diffs[2] == -math.inf
    assert (r.wins, r.losses, r.ties) == (1, 1, 1)
    assert "+∞" in format_paired(r, 1) and "-∞" in format_paired(r, 1)
    split = paired({0: m(None), 1: m(500.0)}, {0: m(700.0), 1: m(None)}, "finish_time_s")
    assert format_paired(split, 1).startswith("±∞ (-∞..+∞), 1-1")       # no finite median to give


def test_an_undone_task_makes_the_latency_infinite_and_no_tasks_leave_the_seed_out():
    # op-sta on the cave: one task of five served, the nearest, with a short latency.
    method = {0: m(None, avg=100.0, pct=20.0), 1: m(None, avg=None, pct=100.0, tasks=())}
    ref = {0: m(2000.0, avg=400.0), 1: m(1500.0, avg=None, pct=100.0, tasks=())}
    r = paired(method, ref, "avg_task_latency_s")
    assert r.seeds == (0,) and r.diffs == (math.inf,) and r.losses == 1


def test_rows_compare_every_method_with_flykites_on_its_own_world():
    runs = [RunOutcome(w, meth, s, "ok", "", m(t + s)) for w, base in (("cave", 1000.0), ("emporium", 3000.0))
            for meth, t in (("flykites", base), ("op-dm", base - 50.0), ("sep", base + 500.0)) for s in range(5)]
    runs.append(RunOutcome("cave", "sep", 5, "failed", "", None, "boom"))
    assert reference_method(["sep", "flykites"]) == "flykites" and reference_method(["sep", "op-dm"]) == "sep"
    rows = paired_rows(runs, "cave", ["flykites", "op-dm", "sep"])
    assert [r["method"] for r in rows] == ["op-dm", "sep"]
    finish = {r["method"]: r["cells"]["finish_time_s"] for r in rows}
    assert finish["op-dm"].diffs == (-50.0,) * 5 and finish["op-dm"].wins == 5
    assert finish["sep"].diffs == (500.0,) * 5 and finish["sep"].losses == 5
    assert finish["sep"].p_sign == pytest.approx(0.0625)
    md = paired_markdown("cave", rows)
    assert "### cave: paired against flykites" in md
    assert "| op-dm | +0, 0-0, p=1 | -50.0, 5-0, p=0.0625 |" in md
    assert len(md.splitlines()) == 4 + len(rows) and len(PAIRED_METRICS) == 5


def write_folder(folder, finish_by_seed, robots=8, method="flykites", world="cave", time_limit_s=None,
                 manifest=True):
    import json
    for seed, finish in finish_by_seed.items():
        run = folder / "runs" / world / method / str(seed)
        run.mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps(dict(m(finish), method=method, seed=seed, robots=robots)))
    if manifest:
        (folder / "compare.json").write_text(json.dumps({"worlds": [world], "methods": [method],
                                                         "seeds": sorted(finish_by_seed), "robots": robots,
                                                         "random_tasks": 0, "time_limit_s": time_limit_s}))
    return folder


def test_two_compare_folders_pair_seed_by_seed_from_the_command_line(tmp_path, capsys):
    from flykites.cli import main
    base = write_folder(tmp_path / "a", {0: 1000.0, 1: 1200.0, 2: 900.0})
    other = write_folder(tmp_path / "b", {0: 950.0, 1: 1100.0, 2: 950.0, 3: 10.0})
    out = tmp_path / "paired.md"
    assert main(["paired", str(base), str(other), "--out", str(out)]) == 0
    text = out.read_text()
    assert "### cave" in text and text in capsys.readouterr().out
    row = next(line for line in text.splitlines() if line.startswith("| flykites"))
    assert "-50.0 (-100.0..+50.0), 2-1, p=1" in row          # seeds 0-2 only: seed 3 has no partner


def test_folders_that_do_not_pair_are_refused_with_the_reason(tmp_path):
    from flykites.errors import InputError
    from flykites.eval.paired import paired_folders
    base = write_folder(tmp_path / "a", {0: 1000.0})
    with pytest.raises(InputError, match="robots is 4 here but 8"):
        paired_folders(str(base), str(write_folder(tmp_path / "b", {0: 900.0}, robots=4)))
    with pytest.raises(InputError, match="no world x method with a common seed"):
        paired_folders(str(base), str(write_folder(tmp_path / "c", {5: 900.0})))
    with pytest.raises(InputError, match="not a compare folder"):
        paired_folders(str(base), str(tmp_path))
    # The config's time limit (None) against an explicit one.
    with pytest.raises(InputError, match="time_limit_s is 1800.0 here but None"):
        paired_folders(str(base), str(write_folder(tmp_path / "d", {0: 900.0}, time_limit_s=1800.0)))
    # Without a manifest the runs' own metrics still tell the fleet size.
    with pytest.raises(InputError, match=r"robots is \[16\] here but \[8\]"):
        paired_folders(str(base), str(write_folder(tmp_path / "e", {0: 900.0}, robots=16, manifest=False)))
    assert "| flykites |" in paired_folders(str(base), str(write_folder(tmp_path / "f", {0: 900.0},
                                                                          manifest=False)))


def test_undone_tasks_on_either_side_and_on_both():
    method = {0: m(900.0, avg=300.0), 1: m(None, avg=100.0, pct=40.0)}
    ref = {0: m(None, avg=200.0, pct=80.0), 1: m(None, avg=150.0, pct=60.0)}
    r = paired(method, ref, "max_task_latency_s")
    assert r.diffs == (-math.inf, 0.0) and (r.wins, r.losses, r.ties) == (1, 0, 1)


def test_formatting_has_no_negative_zero_and_the_test_takes_many_seeds():
    r = paired({0: m(1000.04)}, {0: m(1000.0)}, "finish_time_s")
    assert format_paired(r, 1).startswith("+0.0, 0-1")
    assert sign_test_p(600, 600) == 1.0 and sign_test_p(1200, 0) < 1e-300


def test_summarize_writes_the_paired_numbers_into_table_csv_and_report(tmp_path):
    import csv
    from flykites.eval.compare import summarize
    runs = [RunOutcome("cave", meth, s, "ok", str(tmp_path / meth / str(s)), m(t + 10.0 * s))
            for meth, t in (("flykites", 1000.0), ("op-dm", 900.0)) for s in range(3)]
    files = summarize(str(tmp_path), runs, ["cave"], ["flykites", "op-dm"])
    md = (tmp_path / "table.md").read_text()
    assert "| op-dm | +0, 0-0, p=1 | -100.0, 3-0, p=0.25 |" in md
    rows = list(csv.DictReader(open(files["paired.csv"])))
    assert rows[0]["method"] == "op-dm" and float(rows[0]["finish_time_s_diff_median"]) == -100.0
    assert rows[0]["finish_time_s_wins"] == "3" and float(rows[0]["finish_time_s_p_sign"]) == 0.25
    html = (tmp_path / "report.html").read_text()
    assert "cave: paired by seed" in html and "-100.0, 3-0, p=0.25" in html

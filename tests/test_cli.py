"""The command line: outputs of a run, and one-line errors with exit 2."""

import json
import subprocess
import sys

from flykites.cli import main


def test_run_writes_metrics_and_pictures(rooms_png, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", "--world", str(rooms_png), "--method", "full-comm", "--robots", "2",
                 "--time-limit", "200", "--quiet", "--out", str(out)])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("world", "method", "robots", "seed", "free_area_m2", "explored_area_m2", "operator_area_m2",
                "exploration_time_s", "operator_map_time_s", "finish_time_s", "task_completion_pct",
                "avg_task_latency_s", "max_task_latency_s", "tasks", "meetings", "spontaneous_meetings",
                "returns", "planner_calls", "planner_ms_p50", "planner_ms_p95", "sim_s", "wall_s", "rtf"):
        assert key in metrics
    assert (out / "map.png").stat().st_size > 1000 and (out / "coverage.png").exists()
    assert (out / "events.jsonl").exists() and (out / "trajectories.npz").stat().st_size > 100
    assert "explor" in capsys.readouterr().out


def test_bad_world_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.world"
    bad.write_text('floorplan ( name "x" bitmap "missing.png" size [10 10 1] )\n')
    proc = subprocess.run([sys.executable, "-m", "flykites.cli", "run", "--world", str(bad), "--quiet",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "bad.world" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_bad_robot_count_exits_2(rooms_png):
    proc = subprocess.run([sys.executable, "-m", "flykites.cli", "run", "--world", str(rooms_png),
                           "--robots", "0"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_a_misspelt_method_stops_compare_before_any_run(rooms_png, tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "--worlds", str(rooms_png), "--methods", "flykites,opdm", "--seeds", "1",
                 "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--methods: unknown method 'opdm'; did you mean 'op-dm'?" in err
    assert not out.exists()


def test_a_closed_output_pipe_loses_no_run(rooms_png, tmp_path):
    """``flykites run ... | head -1``: the reader leaves early; the run folder
    is still written and no traceback is printed."""
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "flykites.cli", "run", "--world", str(rooms_png), "--robots", "2",
                             "--method", "full-comm", "--time-limit", "60", "--quiet", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()                        # nobody reads the summary
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err
    assert json.loads((out / "metrics.json").read_text())["robots"] == 2


def test_a_world_ranger_range_other_than_the_configs_is_warned_of(rooms_png, tmp_path, capsys):
    world = tmp_path / "w.world"
    world.write_text('floorplan ( bitmap "%s" size [20 12 1] pose [10 6 0 0] )\n'
                     'position ( name "robot_1" pose [1 1 0 0] ranger ( sensor ( range [0 20] ) ) )\n' % rooms_png)
    assert main(["run", "--world", str(world), "--robots", "1", "--method", "full-comm", "--tasks", "none",
                 "--time-limit", "5", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "gives its ranger a range of 20 m; the mission senses 10 m" in err

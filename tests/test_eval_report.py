"""Tests of flykites.eval.report, tasks_chart, animate and the bench markdown block."""

import base64
import json
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from flykites.errors import InputError
from flykites.eval.animate import frame_indices, mode_at
from flykites.eval.bench import BEGIN, END, fit_exponent, update_markdown
from flykites.eval.report import report_from_dir, write_run_report
from flykites.eval.tasks_chart import plot_task_stages, stage_intervals, task_chains


def tiny_world(folder: Path):
    from flykites.world.model import load_world
    free = np.zeros((80, 120), dtype=bool)
    free[5:75, 5:55] = True
    free[5:75, 65:115] = True
    free[35:45, 55:65] = True
    path = folder / "room.png"
    Image.fromarray(np.where(free[::-1], 255, 0).astype(np.uint8), mode="L").save(str(path))
    return load_world(str(path), image_resolution=0.1)


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    from flykites.sim.mission import run_mission
    from flykites.world.tasks import TaskSpec
    world = tiny_world(tmp_path_factory.mktemp("world"))
    tasks = [TaskSpec(1, (3.0, 5.0), 1.0, 20.0), TaskSpec(2, (9.0, 4.0), 2.0, 20.0)]
    return run_mission(world, method="full-comm", robots=2, seed=0, tasks=tasks, time_limit_s=120.0)


def embedded_pngs(text: str):
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)]


def synthetic_metrics():
    def stages(d, r, c, ready, done, t5):
        sub = lambda a, b: None if a is None or b is None else b - a
        return {"T1": sub(d, r), "T2": sub(r, c), "T3": sub(c, ready), "T4": sub(ready, done), "T5": t5}

    tasks = [
        {"id": 1, "location": [1.0, 2.0], "robot": "robot_2", "priority": 1.0, "duration_s": 30.0,
         "discovered_s": 100.0, "received_s": 160.0, "confirmed_s": 170.0, "chain_ready_s": 230.0,
         "completed_s": 290.0, "chain": ["operator", "robot_3", "robot_4"], "relays": 2, "chain_breaks": 0,
         "stages": stages(100.0, 160.0, 170.0, 230.0, 290.0, 40.0)},
        {"id": 2, "location": [5.0, 2.0], "robot": "robot_5", "priority": 2.0, "duration_s": 30.0,
         "discovered_s": 300.0, "received_s": 380.0, "confirmed_s": None, "chain_ready_s": None,
         "completed_s": None, "chain": None, "relays": None, "chain_breaks": 0,
         "stages": stages(300.0, 380.0, None, None, None, None),
         "unservable_reason": "not served before the mission ended"},
        {"id": 3, "location": [7.0, 2.0], "robot": None, "priority": 1.0, "duration_s": 30.0,
         "discovered_s": None, "received_s": None, "confirmed_s": None, "chain_ready_s": None,
         "completed_s": None, "chain": None, "relays": None, "chain_breaks": 0,
         "stages": stages(None, None, None, None, None, None)},
    ]
    return {"world": "cave", "method": "flykites", "robots": 6, "seed": 0, "sim_s": 600.0,
            "operator_map_time_s": 580.0, "meetings": 17, "task_completion_pct": 33.3, "tasks": tasks}


def test_run_report_is_self_contained(tmp_path, mission):
    out = tmp_path / "run"
    path = write_run_report(str(out), mission)
    text = Path(path).read_text(encoding="utf-8")
    m = mission.metrics
    assert Path(path) == out / "report.html"
    # Key figures and the task table come from the metrics.
    assert "Operator map time" in text and "Real-time factor" in text
    assert f"<td>{m['meetings']}</td>" in text
    assert f"FlyKites run: {m['world']} / full-comm / 2 robots / seed 0" in text
    assert text.count("<tr><td>1</td>") + text.count("<tr><td>2</td>") >= 2
    # Pictures are written beside it and embedded byte for byte.
    pngs = embedded_pngs(text)
    assert len(pngs) == 3
    files = [(out / name).read_bytes() for name in ("map.png", "coverage.png", "tasks.png")]
    assert pngs == files
    assert all(Image.open(out / name).size[0] > 100 for name in ("map.png", "tasks.png"))
    assert json.loads((out / "metrics.json").read_text())["method"] == "full-comm"


def test_stage_intervals_with_null_fields():
    m = synthetic_metrics()
    done, open_, unseen = (stage_intervals(t, 600.0) for t in m["tasks"])
    assert done == {"T1": (100.0, 160.0, False), "T2": (160.0, 170.0, False), "T3": (170.0, 230.0, False),
                    "T4": (230.0, 290.0, False), "T5": (290.0, 330.0, False)}
    # Received but never confirmed: T2 runs open to the end of the mission; nothing after it.
    assert open_ == {"T1": (300.0, 380.0, False), "T2": (380.0, 600.0, True)}
    assert unseen == {}


def test_plot_task_stages_synthetic(tmp_path):
    m = synthetic_metrics()
    cov = {"t": [0.0, 300.0, 600.0], "fleet": [0.0, 0.6, 1.0], "operator": [0.0, 0.4, 0.99]}
    for name, result in (("with_cov.png", SimpleNamespace(metrics=m, trace=None, coverage=cov)),
                         ("no_cov.png", SimpleNamespace(metrics=m, trace=None))):
        plot_task_stages(str(tmp_path / name), result)
        with Image.open(tmp_path / name) as img:
            assert img.size[0] > 500 and img.size[1] > 200
    assert task_chains(SimpleNamespace(metrics=m, trace=None)) == {1: ["operator", "robot_3", "robot_4"]}
    # A chain announced by a task_assigned event wins over the metrics entry.
    from flykites.agents.interface import event
    trace = SimpleNamespace(events=[event(200.0, "operator", "task_assigned", task_id=2, relays=1,
                                          chain=["operator", "robot_1"], anchors=[])],
                            names=[], coverage_t=[])
    assert task_chains(SimpleNamespace(metrics=m, trace=trace))[2] == ["operator", "robot_1"]


def test_report_from_dir_needs_only_metrics(tmp_path, mission):
    run = tmp_path / "run"
    write_run_report(str(run), mission)
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(str(run / "metrics.json"), str(bare / "metrics.json"))
    text = Path(report_from_dir(str(bare))).read_text(encoding="utf-8")
    assert "map.png not available" in text and "coverage.png not available" in text
    assert "rebuilt from metrics.json" in text
    # The task chart needs no trace, so it is drawn from metrics.json.
    assert (bare / "tasks.png").exists() and embedded_pngs(text) == [(bare / "tasks.png").read_bytes()]
    # With the pictures present they are all embedded again.
    text = Path(report_from_dir(str(run))).read_text(encoding="utf-8")
    assert len(embedded_pngs(text)) == 3
    with pytest.raises(InputError):
        report_from_dir(str(tmp_path / "empty-does-not-exist"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError):
        report_from_dir(str(tmp_path / "empty"))


def test_animation_helpers_and_gif(tmp_path, mission):
    from flykites.eval.animate import animate
    assert mode_at([(0.0, "spread"), (10.0, "messenger"), (20.0, "spread")], 15.0) == "messenger"
    assert mode_at([(0.0, "spread")], -1.0) == "spread" and mode_at([], 3.0, "x") == "x"
    idx = frame_indices(1000, 7)
    assert idx[0] == 0 and idx[-1] == 999 and len(idx) == 7
    path = animate(mission, str(tmp_path / "m.gif"), fps=5, max_frames=6)
    with Image.open(path) as gif:
        assert gif.n_frames == min(6, len(mission.trace.times_s))


def test_bench_markdown_block(tmp_path):
    doc = tmp_path / "BENCH.md"
    doc.write_text("# Benchmarks\n\nintro\n")
    update_markdown(str(doc), "first table")
    assert doc.read_text() == f"# Benchmarks\n\nintro\n\n{BEGIN}\nfirst table\n{END}\n"
    doc.write_text(doc.read_text() + "\n## after\n")
    update_markdown(str(doc), "second")
    text = doc.read_text()
    assert "first table" not in text and f"{BEGIN}\nsecond\n{END}" in text and text.endswith("## after\n")
    assert fit_exponent([4, 8, 16], [2.0, 8.0, 32.0]) == pytest.approx(2.0)
    assert fit_exponent([4, 4], [1.0, 2.0]) is None

"""Output paths: checked before the mission, and a run never deletes a folder
that is not an earlier run's (flykites.run_folder)."""

import json
import os
import stat

import pytest

import flykites.sim.mission
from flykites.cli import main
from flykites.errors import InputError
from flykites.run_folder import bag_target, check_bag_path, check_output_folder, check_run_folder


def _run(world, out, *extra):
    return main(["run", "--world", str(world), "--method", "full-comm", "--robots", "2",
                 "--time-limit", "60", "--tasks", "none", "--quiet", "--out", str(out)] + list(extra))


@pytest.fixture
def no_mission(monkeypatch):
    """Any mission started fails the test: the path must be refused first."""
    def refuse(*args, **kwargs):
        raise AssertionError("the mission ran before its output path was checked")
    monkeypatch.setattr(flykites.sim.mission, "run_mission", refuse)


def test_a_folder_with_other_files_is_refused_and_kept(rooms_png, tmp_path, capsys, no_mission):
    keep = tmp_path / "thesis"
    keep.mkdir()
    (keep / "thesis.tex").write_text("years of work")
    assert _run(rooms_png, keep) == 2
    err = capsys.readouterr().err
    assert "thesis: --out: is not empty and holds no earlier run (metrics.json)" in err
    assert (keep / "thesis.tex").read_text() == "years of work"


def test_the_current_folder_and_its_parents_are_refused(rooms_png, tmp_path, monkeypatch, capsys, no_mission):
    here = tmp_path / "work" / "here"
    here.mkdir(parents=True)
    (here / "metrics.json").write_text("{}")          # even an earlier run's folder
    monkeypatch.chdir(here)
    for out in (".", str(tmp_path / "work")):
        assert _run(rooms_png, out) == 2
        assert "is the current folder (or holds it)" in capsys.readouterr().err
    assert (here / "metrics.json").exists()


@pytest.mark.parametrize("below, message", [
    ("", "afile: --out: exists and is not a folder"),
    ("sub", "is a file, so no folder can be made below it"),
])
def test_a_file_in_the_way_is_refused_before_the_mission(rooms_png, tmp_path, capsys, no_mission, below, message):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert _run(rooms_png, afile / below if below else afile) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert afile.read_text() == "x"


def test_an_earlier_run_is_replaced_whole_and_the_folder_is_readable(rooms_png, tmp_path):
    out = tmp_path / "run"
    assert _run(rooms_png, out) == 0
    (out / "stale.txt").write_text("from the first run's day")
    first = json.loads((out / "metrics.json").read_text())
    assert _run(rooms_png, out, "--seed", "1") == 0
    assert json.loads((out / "metrics.json").read_text())["seed"] == 1 and first["seed"] == 0
    assert not (out / "stale.txt").exists()
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~mask        # as mkdir makes it, not private
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".flykites-")]


def test_a_link_to_an_empty_folder_receives_the_run(rooms_png, tmp_path):
    real = tmp_path / "disk" / "runs"
    real.mkdir(parents=True)
    link = tmp_path / "runs"
    link.symlink_to(real)
    assert _run(rooms_png, link) == 0
    assert link.is_symlink() and (real / "metrics.json").exists()


def test_a_relative_bag_keeps_its_sub_folder_inside_the_run(rooms_png, tmp_path):
    out = tmp_path / "run"
    assert _run(rooms_png, out, "--bag", os.path.join("bags", "m.bag")) == 0
    assert (out / "bags" / "m.bag").stat().st_size > 0


def test_bag_paths(tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    assert bag_target("m.bag", str(tmp_path / "o")) == str(tmp_path / "o" / "m.bag")
    assert check_bag_path(str(tmp_path / "new" / "m.bag"), None) == str(tmp_path / "new" / "m.bag")
    with pytest.raises(InputError, match="is a folder"):
        check_bag_path(str(tmp_path / "adir"), None)
    with pytest.raises(InputError, match="is a file"):
        check_bag_path(str(tmp_path / "afile" / "m.bag"), None)
    with pytest.raises(InputError, match="stay inside the --out folder"):
        check_bag_path(os.path.join("..", "m.bag"), str(tmp_path / "o"))


def test_folders_other_commands_reuse(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "table.md").write_text("kept")
    assert check_output_folder(str(tmp_path / "full")) == str(tmp_path / "full")
    assert check_output_folder(str(tmp_path / "a" / "b")) == str(tmp_path / "a" / "b")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_output_folder(str(tmp_path / "afile"))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_run_folder(str(empty)) == str(empty)


def test_report_files(tmp_path, capsys):
    from flykites.run_folder import check_output_file
    (tmp_path / "adir").mkdir()
    with pytest.raises(InputError, match="is a folder; give a file name"):
        check_output_file(str(tmp_path / "adir"))
    assert check_output_file(str(tmp_path / "new" / "p.md")) == str(tmp_path / "new" / "p.md")
    # through the command: refused before the two folders are even read
    assert main(["paired", str(tmp_path / "nope1"), str(tmp_path / "nope2"), "--out", str(tmp_path / "adir")]) == 2
    assert "adir: --out: is a folder" in capsys.readouterr().err


def test_bench_refuses_to_write_quick_figures_into_the_benchmarks_file(tmp_path, capsys):
    bench_md = tmp_path / "BENCHMARKS.md"
    bench_md.write_text("measured figures\n")
    code = main(["bench", "--quick", "--out", str(tmp_path / "b"), "--update-benchmarks", str(bench_md)])
    assert code == 2 and "--quick runs small stand-ins" in capsys.readouterr().err
    assert bench_md.read_text() == "measured figures\n" and not (tmp_path / "b").exists()

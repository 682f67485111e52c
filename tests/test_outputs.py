"""Output files: written whole or not at all; JSON with numpy values."""

import json
import math
import os

import numpy as np
import pytest

from flykites.outputs import plain, read_json, write_json, write_text


def test_plain_makes_strict_json_of_numpy_values():
    value = {"p": (np.float64(1.5), np.int32(2)), "ok": np.bool_(True), 3: np.arange(3, dtype=np.int64),
             "gap": float("inf"), "nan": np.float32("nan"), "obj": object}
    out = plain(value)
    assert out["p"] == [1.5, 2] and isinstance(out["p"][1], int)
    assert out["ok"] is True                       # a numpy bool is a bool, not the text "True"
    assert out["3"] == [0, 1, 2]
    assert out["gap"] is None and out["nan"] is None
    assert out["obj"] == str(object)
    json.dumps(out, allow_nan=False)               # strict JSON: raises on any leftover inf/nan


def test_write_json_keeps_infinity_and_numpy_values(tmp_path):
    path = str(tmp_path / "metrics.json")
    assert write_json(path, {"finish_time_s": math.inf, "n": np.int64(7), "xs": np.array([0.5, 1.0])}) == path
    back = json.load(open(path, encoding="utf-8"))
    assert back == {"finish_time_s": math.inf, "n": 7, "xs": [0.5, 1.0]}
    assert os.listdir(tmp_path) == ["metrics.json"]          # no temporary file left


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = str(tmp_path / "report.html")
    write_text(path, "old")

    class Unwritable:
        def __str__(self):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_json(path, {"x": Unwritable()})
    assert open(path, encoding="utf-8").read() == "old"
    assert os.listdir(tmp_path) == ["report.html"]


def test_written_files_get_the_usual_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_text(str(tmp_path / "soak.md"), "# Soak report\n")
    finally:
        os.umask(old)
    assert os.stat(path).st_mode & 0o777 == 0o644


def test_read_json_gives_none_for_a_missing_or_broken_file(tmp_path):
    path = str(tmp_path / "metrics.json")
    assert read_json(path) is None
    write_json(path, {"finish_time_s": math.inf})
    assert read_json(path) == {"finish_time_s": math.inf}
    (tmp_path / "metrics.json").write_text('{"finish_time_s": 18')      # cut short
    assert read_json(path) is None

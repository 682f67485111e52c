"""The YAML loader of every parameter, task, fault and map_server file."""

import pytest

from flykites.config import load_config
from flykites.errors import InputError
from flykites.yamlio import load_yaml


def _write(tmp_path, text):
    path = tmp_path / "f.yaml"
    path.write_text(text)
    return str(path)


def test_exponent_numbers_are_floats_as_in_yaml_1_2(tmp_path):
    data, _ = load_yaml(_write(tmp_path, "a: 1e-9\nb: 6e1\nc: -1.5E+3\nd: 2\ne: '1e9'\nf: 1.0e-3\n"))
    assert data == {"a": 1e-9, "b": 60.0, "c": -1500.0, "d": 2, "e": "1e9", "f": 0.001}
    assert load_config(_write(tmp_path, "link_range_m: 5e0\n")).link_range_m == 5.0


def test_a_key_given_twice_names_both_lines(tmp_path):
    with pytest.raises(InputError) as err:
        load_yaml(_write(tmp_path, "flykites:\n  dt_s: 0.5\n  sensor_range_m: 9\n  dt_s: 1.0\n"))
    assert err.value.line == 4 and "'dt_s' given twice (first on line 2)" in err.value.message


def test_aliases_are_refused_before_they_expand(tmp_path):
    """Nine levels of nine aliases would build 9^9 list items."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += ["a%d: &a%d [%s]" % (i, i, ", ".join(["*a%d" % (i - 1)] * 9)) for i in range(1, 10)]
    with pytest.raises(InputError) as err:
        load_yaml(_write(tmp_path, "\n".join(lines) + "\n"))
    assert err.value.line == 2 and "aliases" in err.value.message

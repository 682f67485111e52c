"""Parameters: the shipped YAML equals the defaults; bad files name the line."""

from pathlib import Path

import pytest

from flykites.config import Config, load_config
from flykites.errors import InputError

REPO = Path(__file__).resolve().parents[1]


def test_shipped_config_equals_defaults():
    assert load_config(str(REPO / "config" / "flykites.yaml")) == Config()


@pytest.mark.parametrize("text,line,field", [
    ("robot_speed_mps: -0.6\n", 1, "robot_speed_mps"),
    ("dt_s: 0.5\nlink_range_m: 0\n", 2, "link_range_m"),
    ("dt_s: 0.5\nsensor_range: 10\n", 2, "sensor_range"),
    ("dt_s: fast\n", 1, "dt_s"),
    ("meeting_solver: greedy\n", 1, "meeting_solver"),
    ("dt_s: 0.5\nrelax_for_far_frontiers: 1\n", 2, "relax_for_far_frontiers"),
    ("dt_s: 0.5\nnear_frontier_m: -5\n", 2, "near_frontier_m"),
    ("dt_s: .inf\n", 1, "dt_s"),                        # infinite values never end a run
    ("dt_s: 0.5\ntime_limit_s: .inf\n", 2, "time_limit_s"),
    ("dt_s: 0.5\nnav_slack: .nan\n", 2, "nav_slack"),
    ("resolution_m: 0.001\n", 1, "resolution_m"),        # a 650 x 570 m map of 1 mm cells
    ("resolution_m: 5\n", 1, "resolution_m"),
    ("plan_stride_cells: 100000\n", 1, "plan_stride_cells"),
    ("sensor_range_m: 10\ndt_s: 2.0\n", 2, "dt_s"),          # steps longer than the heartbeat's 1.6 s limit
])
def test_bad_values_name_file_line_and_field(tmp_path, text, line, field):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_config(str(path))
    assert info.value.line == line and info.value.field == field
    assert str(path) in str(info.value)


def test_only_the_messenger_slack_may_be_infinite(tmp_path):
    path = tmp_path / "open.yaml"
    path.write_text("messenger_slack_s: .inf\n")
    assert load_config(str(path)).messenger_slack_s == float("inf")


def test_truncated_yaml_is_an_input_error(tmp_path):
    path = tmp_path / "cut.yaml"
    path.write_text("flykites:\n  dt_s: [0.5,\n")
    with pytest.raises(InputError):
        load_config(str(path))


def test_a_switch_may_be_off():
    """Boolean parameters are not ranges: false is a valid value."""
    assert Config(relax_for_far_frontiers=False).validate().relax_for_far_frontiers is False


def test_the_near_frontier_option_may_be_off_and_its_example_file_turns_it_on():
    """near_frontier_m: 0 is "off", not an empty range; config/near_frontiers.yaml sets 20 m."""
    assert Config(near_frontier_m=0.0).validate().near_frontier_m == 0.0
    on = load_config(str(REPO / "config" / "near_frontiers.yaml"))
    assert on.near_frontier_m == 20.0 and on.replace(near_frontier_m=0.0) == Config()


def test_the_speed_spread_may_be_off_and_its_example_file_turns_it_on():
    assert Config().speed_spread == 0.0
    on = load_config(str(REPO / "config" / "speed_spread.yaml"))
    assert on.speed_spread == 0.02 and on.replace(speed_spread=0.0) == Config()


def test_the_walk_option_is_off_and_its_example_file_turns_it_on_with_a_margin():
    assert Config().walk_when_sooner is False and Config().walk_margin_s == 0.0
    on = load_config(str(REPO / "config" / "walk_when_sooner.yaml"))
    assert on.walk_when_sooner and on.walk_margin_s == 60.0
    assert on.replace(walk_when_sooner=False, walk_margin_s=0.0) == Config()
    with pytest.raises(InputError, match="walk_margin_s"):
        Config(walk_margin_s=-1.0).validate()


def test_an_unknown_parameter_gets_a_suggestion_only_when_one_is_close(tmp_path):
    from flykites.errors import did_you_mean
    assert did_you_mean("meeting_wait", ["meeting_wait_s", "dt_s"]) == "; did you mean 'meeting_wait_s'?"
    assert did_you_mean("warp_speed", ["meeting_wait_s", "dt_s"]) == ""
    path = tmp_path / "c.yaml"
    path.write_text("warp_speed: 9\n")
    with pytest.raises(InputError) as info:
        load_config(str(path))
    assert "did you mean" not in str(info.value) and "expected one of:" in str(info.value)

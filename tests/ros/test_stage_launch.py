"""Every launch file parses with its arguments, references only files that exist,
and names only FlyKites node types that exist in src/flykites/nodes.  (stage.launch
cannot run here: Stage, gmapping and move_base are not installed.)"""

import re
import subprocess
from pathlib import Path

import pytest

roslaunch = pytest.importorskip("roslaunch", reason="roslaunch is not installed (run scripts/setup_ros.sh)")
import roslaunch.config  # noqa: E402

from tests.ros.conftest import REPO, NODES, ros_env  # noqa: E402

LAUNCH = REPO / "launch"
FILES = sorted(LAUNCH.glob("*.launch"))
ARGS = {"small.launch": ["world:=%s" % (REPO / "worlds" / "cave.png")]}
PATH_RE = re.compile(r"(/[^\s'\"]+\.(?:yaml|world|png|rviz|launch))")


def load(path: Path, *extra: str):
    argv = ["roslaunch", str(path)] + ARGS.get(path.name, []) + list(extra)
    return roslaunch.config.load_config_default([(str(path), argv)], None, verbose=False)


def test_every_expected_launch_file_exists():
    names = {p.name for p in FILES}
    assert {"cave.launch", "emporium.launch", "small.launch", "stage.launch"} <= names
    assert (LAUNCH / "include" / "robot.launch").exists() and (LAUNCH / "include" / "core.launch").exists()


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_launch_file_parses_and_references_existing_files(path):
    cfg = load(path)
    names = {n.name for n in cfg.nodes}
    ns = {(n.namespace.strip("/"), n.type) for n in cfg.nodes}
    robots = 3 if path.name == "small.launch" else 8
    for i in range(1, robots + 1):
        assert ("robot_%d" % i, "flykites_robot") in ns
    assert ("operator", "flykites_operator") in ns
    assert "flykites_monitor" in names and "flykites_radio" in names
    # FlyKites node types exist as executables in the package
    for node in cfg.nodes:
        if node.package == "flykites":
            script = NODES / node.type
            assert script.exists() and script.stat().st_mode & 0o111, node.type
    # every file a parameter, argument or node argument names exists
    referenced = set()
    for value in list(cfg.params.values()):
        if isinstance(value.value, str):
            referenced.update(PATH_RE.findall(value.value))
    for node in cfg.nodes:
        referenced.update(PATH_RE.findall(node.args or ""))
    for ref in referenced:
        assert Path(ref).exists(), "%s names a missing file %s" % (path.name, ref)
    assert any(ref.endswith("flykites.yaml") for ref in referenced)
    # the radio knows every agent
    agents = cfg.params["/flykites_radio/agents"].value.split(",")
    assert agents == ["robot_%d" % i for i in range(1, robots + 1)] + ["operator"]


def test_optional_rviz_and_record_nodes_and_required_monitor():
    path = LAUNCH / "cave.launch"
    plain = {n.type for n in load(path).nodes}
    assert "rviz" not in plain and "record" not in plain
    cfg = load(path, "rviz:=true", "record:=true", "bag:=/tmp/x.bag")
    by_type = {n.type: n for n in cfg.nodes}
    assert str(REPO / "config" / "operator.rviz") in str(Path(by_type["rviz"].args.split()[-1]).resolve())
    assert "--duration=" in by_type["record"].args and "-O /tmp/x.bag" in by_type["record"].args
    assert by_type["flykites_monitor"].required


def test_stage_launch_wires_one_gmapping_and_move_base_per_robot():
    cfg = load(LAUNCH / "stage.launch")
    for kind in ("slam_gmapping", "move_base"):
        spaces = sorted(n.namespace.strip("/") for n in cfg.nodes if n.type == kind)
        assert spaces == sorted("robot_%d" % i for i in range(1, 9))
    assert cfg.params["/robot_3/move_base/global_costmap/robot_base_frame"].value == "robot_3/base_link"
    assert cfg.params["/robot_3/slam_gmapping/delta"].value == pytest.approx(0.1)


def test_stage_names_its_frames_as_gmapping_move_base_and_the_robots_expect():
    """stageros names topics and tf frames /robot_<k>/... with k counted from 0,
    unless -u names them after the world's models.  Frame ids cannot be remapped,
    so the launch must use -u with models named robot_1..robot_8 in the world:
    then robot_i's scans, odom and base_link are the frames its gmapping and
    move_base are given."""
    cfg = load(LAUNCH / "stage.launch")
    stage = [n for n in cfg.nodes if n.type == "stageros"][0]
    args = stage.args.split()
    assert "-u" in args[:-1]
    world = Path(args[-1]).read_text()
    robot_model = re.search(r"^define\s+(\w+)\s+position\b", world, re.M).group(1)
    names = re.findall(r"^%s\s*\(\s*name\s+\"([^\"]+)\"" % robot_model, world, re.M)
    assert names == ["robot_%d" % i for i in range(1, 9)]
    # only the ground truth is renamed (for the radio and the monitor), index for index
    assert dict(stage.remap_args) == {"/robot_%d/base_pose_ground_truth" % i: "/robot_%d/ground_truth" % i
                                      for i in range(1, 9)}
    for i in range(1, 9):
        ns = "/robot_%d/" % i
        assert cfg.params[ns + "slam_gmapping/base_frame"].value == "robot_%d/base_link" % i
        assert cfg.params[ns + "slam_gmapping/odom_frame"].value == "robot_%d/odom" % i
        assert cfg.params[ns + "move_base/local_costmap/global_frame"].value == "robot_%d/odom" % i


def test_stage_launch_detects_tasks_and_gives_the_task_file_to_operator_and_monitor():
    """Stage has no tasks: flykites_sim binds them to the Stage robots from their
    ground truth, and the operator and the monitor read the same task file."""
    cfg = load(LAUNCH / "stage.launch", "world:=%s" % (REPO / "worlds" / "emporium.world"),
               "tasks:=%s" % (REPO / "worlds" / "emporium.tasks.yaml"))
    assert cfg.params["/flykites_sim/robots"].value == 0
    assert cfg.params["/flykites_sim/external_robots"].value == 8
    for name in ("/flykites_sim/tasks", "/operator/flykites_operator/tasks", "/flykites_monitor/tasks"):
        assert cfg.params[name].value.endswith("emporium.tasks.yaml"), name
    assert cfg.params["/flykites_monitor/world_name"].value == "emporium"
    assert "/flykites_radio/range_m" not in cfg.params      # the radio reads the config's link range


def test_generated_files_are_up_to_date(tmp_path):
    """The committed launch files are what launch/generate_launch.py writes."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("generate_launch", str(LAUNCH / "generate_launch.py"))
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    for name, world, n, description in gen.MISSIONS:
        assert (LAUNCH / name).read_text() == gen.mission(world, n, description), name
    assert (LAUNCH / "stage.launch").read_text() == gen.stage(8)


def test_roslaunch_command_line_lists_the_nodes():
    out = subprocess.run(["roslaunch", "--nodes", str(LAUNCH / "small.launch"),
                          "world:=%s" % (REPO / "worlds" / "cave.png")],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=ros_env(), timeout=60)
    text = out.stdout.decode()
    assert out.returncode == 0, text
    for node in ("/flykites_sim", "/flykites_radio", "/operator/flykites_operator", "/flykites_monitor",
                 "/robot_1/flykites_robot", "/robot_3/flykites_robot"):
        assert node in text.split()


def test_relative_paths_are_taken_from_where_roslaunch_started(monkeypatch, tmp_path):
    """Nodes run in ~/.ros, so world:=my.png once meant ~/.ros/my.png and the
    launch hung without a world; tasks:=none turns the task file off."""
    monkeypatch.setenv("PWD", str(tmp_path))
    cfg = load(LAUNCH / "small.launch", "world:=my.png", "tasks:=none", "out:=res/m.json", "bag:=b.bag",
               "record:=true")
    assert cfg.params["/flykites_sim/world"].value == str(tmp_path / "my.png")
    assert cfg.params["/flykites_monitor/out"].value == str(tmp_path / "res" / "m.json")
    assert cfg.params["/flykites_monitor/events_out"].value == ""
    record = [n for n in cfg.nodes if n.type == "record"][0]
    assert "-O %s " % (tmp_path / "b.bag") in record.args
    for name in ("/flykites_sim/tasks", "/operator/flykites_operator/tasks", "/flykites_monitor/tasks"):
        assert cfg.params[name].value == "none"
    absolute = load(LAUNCH / "small.launch", "world:=/data/w.png", "tasks:=/data/w.tasks.yaml")
    assert absolute.params["/flykites_sim/world"].value == "/data/w.png"
    assert absolute.params["/flykites_sim/tasks"].value == "/data/w.tasks.yaml"


def test_the_task_parameter_none_means_no_tasks():
    from flykites.ros.common import tasks_param

    class Params:
        def __init__(self, value):
            self.value = value

        def get_param(self, name, default=None):
            return self.value

    assert [tasks_param(Params(v)) for v in ("", "none", "None", None, "/w.tasks.yaml")] == \
        ["", "", "", "", "/w.tasks.yaml"]

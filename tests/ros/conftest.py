"""Test harness for the ROS 1 layer: a private roscore and node subprocesses.

* ``roscore`` (session): a real roscore from Debian on a free port, never 11311;
  ``ROS_MASTER_URI`` (and ``ROS_HOSTNAME``, ``ROS_HOME``) are set in
  ``os.environ`` and in :func:`ros_env` for children while the session runs.
* ``ros_client`` (session): this process as a rospy node (``rospy.init_node``
  can run once per process, hence the session scope).
* ``ros_launcher``: a :class:`RosLauncher` that starts nodes or launch files as
  subprocesses with the same environment and ends each by its process group
  at teardown.

Skips with a reason when roscore is missing; message packages need the
workspace built (``scripts/build_catkin.sh``): the devel space is put on
``sys.path`` here when it exists.
"""

import functools
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, Tuple

import pytest

REPO = Path(__file__).resolve().parents[2]
DEVEL = REPO / "devel"
NODES = REPO / "src" / "flykites" / "nodes"

# Append (not prepend): the editable flykites stays first, flykites_msgs comes from devel.
for _site in sorted(DEVEL.glob("lib/python3*/dist-packages")):
    if str(_site) not in sys.path:
        sys.path.append(str(_site))

BUILD_HINT = "the catkin workspace is not built (run scripts/build_catkin.sh)"


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).resolve().parent
    for item in items:
        if here in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.ros)


@functools.lru_cache(maxsize=1)
def _sourced_env() -> Tuple[Tuple[str, str], ...]:
    """os.environ after ``source devel/setup.bash`` (just os.environ if not built)."""
    env = dict(os.environ)
    setup = DEVEL / "setup.bash"
    if setup.exists():
        out = subprocess.run(["bash", "-c", 'source "$0" && env -0', str(setup)],
                             check=True, stdout=subprocess.PIPE, env=env).stdout
        env = dict(line.split("=", 1) for line in out.decode().split("\0") if "=" in line)
    # Children's "python3" (node shebangs, roslaunch) must be this interpreter's.
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return tuple(sorted(env.items()))


def _devel_env() -> Dict[str, str]:
    return dict(_sourced_env())


_ROS_VARS = ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR")


def ros_env() -> Dict[str, str]:
    """The environment for a ROS child process: devel space plus this session's master."""
    env = _devel_env()
    for key in _ROS_VARS:
        if key in os.environ:
            env[key] = os.environ[key]
    return env


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(predicate: Callable[[], bool], timeout_s: float = 10.0, period_s: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true or ``timeout_s`` (wall seconds) passed."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


class RosProcess:
    """A child process in its own process group, ended by its pid."""

    def __init__(self, cmd: List[str], log_path: Path, env: Dict[str, str]) -> None:
        self.cmd = list(cmd)
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(self.cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True, cwd=str(REPO))

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGINT (ROS's clean shutdown), then SIGTERM, then SIGKILL, to the group."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)  # the group id is the child's pid
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                continue
        # Grandchildren (rosmaster, rosout, roslaunch's nodes) share the group.
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self._log.close()


def node_command(script: str, *args: str) -> List[str]:
    """Run a node script of src/flykites/nodes with this interpreter, plus ROS args."""
    return [sys.executable, str(NODES / script)] + list(args)


def launch_command(package: str, launch_file: str, *args: str) -> List[str]:
    """roslaunch against the running master (it starts none while one answers)."""
    return ["roslaunch", "--wait", package, launch_file] + list(args)


@pytest.fixture(scope="session")
def roscore(tmp_path_factory) -> Iterator[str]:
    """A private roscore; yields its URI (``http://localhost:<port>/``)."""
    if shutil.which("roscore") is None:
        pytest.skip("roscore is not installed (run scripts/setup_ros.sh)")
    import rosgraph

    home = tmp_path_factory.mktemp("ros_home")
    port = free_port()
    uri = "http://localhost:%d/" % port
    saved = {key: os.environ.get(key) for key in _ROS_VARS}
    os.environ.update(ROS_MASTER_URI=uri, ROS_HOSTNAME="localhost", ROS_HOME=str(home),
                      ROS_LOG_DIR=str(home / "log"))
    core = RosProcess(["roscore", "-p", str(port)], home / "roscore.log", ros_env())
    try:
        master = rosgraph.Master("/pytest_probe", master_uri=uri)

        def rosout_up() -> bool:
            try:
                master.lookupNode("/rosout")
                return True
            except Exception:  # not up yet: connection refused or unknown node
                return False

        if not wait_for(rosout_up, timeout_s=30.0, period_s=0.1):
            pytest.fail("roscore did not come up on %s:\n%s" % (uri, core.log()))
        yield uri
    finally:
        core.stop()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.fixture(scope="session")
def ros_client(roscore: str):
    """This test process as a rospy node on the private master; yields ``rospy``."""
    rospy = pytest.importorskip("rospy", reason="rospy is not importable (run scripts/setup_ros.sh)")
    rospy.init_node("flykites_pytest", anonymous=True, disable_signals=True)
    yield rospy
    rospy.signal_shutdown("tests finished")


class RosLauncher:
    """Starts ROS subprocesses with the session's environment and remembers them."""

    wait_for = staticmethod(wait_for)

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: List[RosProcess] = []

    def __call__(self, cmd: List[str], name: Optional[str] = None) -> RosProcess:
        label = name or Path(cmd[1] if cmd[0] == sys.executable else cmd[0]).name
        proc = RosProcess(cmd, self.log_dir / ("%s-%d.log" % (label, len(self.started))), ros_env())
        self.started.append(proc)
        return proc

    def node(self, script: str, *args: str) -> RosProcess:
        """A node script of src/flykites/nodes, e.g. ``node("flykites_radio", "_agents:=[a, b]")``."""
        return self(node_command(script, *args), name=script)

    def launch(self, package: str, launch_file: str, *args: str) -> RosProcess:
        return self(launch_command(package, launch_file, *args), name=Path(launch_file).stem)

    def stop_all(self) -> None:
        for proc in reversed(self.started):
            proc.stop()


@pytest.fixture
def ros_launcher(roscore: str, tmp_path) -> Iterator[RosLauncher]:
    """A :class:`RosLauncher`; every process it started is ended by its pid at teardown."""
    launcher = RosLauncher(tmp_path)
    try:
        yield launcher
    finally:
        launcher.stop_all()

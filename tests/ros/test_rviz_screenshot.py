"""The operator display: the task menu's rules, the interactive-marker node
calling the operator's services, and a real rviz screenshot under Xvfb with
config/operator.rviz (map, mission markers and task menu drawn)."""

import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flykites.ros.operator_gui import (CONFIRM, DONE, DURATIONS_S, REJECT, SET_DURATION, MenuAction,
                                       duration_label, marker_name, menu_action, menu_layout, task_of)

REPO = Path(__file__).resolve().parents[2]
RVIZ_CONFIG = REPO / "config" / "operator.rviz"
DOCS_SHOT = REPO / "docs" / "operator_gui.png"

# The drawn map (20 m x 12 m, 0.1 m cells): walls round a free room, an unknown block.
RES = 0.1
SHAPE = (120, 200)


def known_map() -> np.ndarray:
    data = np.full(SHAPE, 100, dtype=np.int8)
    data[5:115, 5:195] = 0
    data[20:60, 120:180] = -1
    return data


# --------------------------------------------------------------------------- menu rules (no ROS master)

def test_menu_layout_has_the_durations():
    layout = menu_layout()
    assert layout[0] == (CONFIRM, None)
    assert [label for label, parent in layout if parent == SET_DURATION] == ["30 s", "60 s", "120 s"]
    assert (DONE, None) in layout and (REJECT, None) in layout


def test_menu_actions():
    assert menu_action(CONFIRM, 3, "received") == MenuAction("confirm", {"task_id": 3, "duration_s": 60.0}, 60.0)
    # A duration chosen before confirming only changes what Confirm sends ...
    pick = menu_action("120 s", 3, "received")
    assert pick.service is None and pick.duration_s == 120.0
    assert menu_action(CONFIRM, 3, "received", pick.duration_s).fields["duration_s"] == 120.0
    # ... and after confirming it changes T_k.
    assert menu_action("30 s", 3, "active", 120.0) == MenuAction("duration", {"task_id": 3, "duration_s": 30.0}, 30.0)
    assert menu_action(DONE, 3, "active").service == "done"
    assert menu_action(REJECT, 3, "discovered").fields == {"task_id": 3, "reason": "rejected by the operator"}
    assert menu_action(CONFIRM, 3, "done").service is None
    with pytest.raises(ValueError):
        menu_action("Launch", 3, "received")
    assert task_of(marker_name(12)) == 12 and task_of("robot_1") is None
    assert [duration_label(d) for d in DURATIONS_S] == ["30 s", "60 s", "120 s"]


# --------------------------------------------------------------------------- ROS helpers

def _msgs():
    pytest.importorskip("rospy", reason="rospy is not importable (run scripts/setup_ros.sh)")
    pytest.importorskip("interactive_markers", reason="python3-interactive-markers is not installed")
    try:
        import flykites_msgs.msg  # noqa: F401
        import flykites_msgs.srv  # noqa: F401
    except ImportError:
        pytest.skip("flykites_msgs is not built (run scripts/build_catkin.sh)")


def _status(task_status: str):
    from geometry_msgs.msg import Point
    from flykites_msgs.msg import MissionStatus, TaskNews
    task = TaskNews(task_id=7, point=Point(x=16.0, y=4.0, z=0.0), robot="robot_3", priority=1.0,
                    status=task_status, duration_s=-1.0, discovered_s=10.0, received_s=20.0,
                    confirmed_s=-1.0, done_s=-1.0, stamp_s=20.0, reason="")
    return MissionStatus(time_s=20.0, explored_fleet=0.5, explored_operator=0.4, tasks=[task],
                         robots=["robot_1", "robot_2", "robot_3"], modes=["relay", "spread", "messenger"])


def _scene_specs():
    from flykites.eval.scene import ChainView, RobotView, Scene, TaskView, scene_markers
    scene = Scene(robots=(RobotView("robot_1", (6.0, 6.0), "relay"), RobotView("robot_2", (10.0, 9.0), "spread"),
                          RobotView("robot_3", (14.0, 4.0), "messenger")),
                  operator=(3.0, 3.0), meeting_points=((8.0, 8.0),),
                  routes=(("robot_3", ((14.0, 4.0), (3.0, 3.0))),),
                  chains=(ChainView(7, ((3.0, 3.0), (6.0, 6.0), (16.0, 4.0)), ((6.0, 6.0),)),),
                  tasks=(TaskView(7, (16.0, 4.0), "received"), TaskView(8, (4.0, 10.0), "done")))
    return scene_markers(scene)


def test_gui_menu_calls_the_operator_services(ros_client, ros_launcher):
    """Menu choices sent as rviz does (InteractiveMarkerFeedback MENU_SELECT)
    reach /operator/confirm_task and /operator/declare_done."""
    _msgs()
    rospy = ros_client
    from flykites_msgs.msg import MissionStatus
    from flykites_msgs.srv import (ConfirmTask, ConfirmTaskResponse, DeclareTaskDone, DeclareTaskDoneResponse)
    from visualization_msgs.msg import InteractiveMarkerFeedback, InteractiveMarkerInit

    calls = []
    confirm = rospy.Service("/operator/confirm_task", ConfirmTask,
                            lambda req: calls.append(("confirm", req.task_id, req.duration_s))
                            or ConfirmTaskResponse(ok=True, message="confirmed"))
    done = rospy.Service("/operator/declare_done", DeclareTaskDone,
                         lambda req: calls.append(("done", req.task_id)) or DeclareTaskDoneResponse(ok=True))
    status_pub = rospy.Publisher("/flykites/status", MissionStatus, queue_size=1, latch=True)
    feedback_pub = rospy.Publisher("/operator_gui/feedback", InteractiveMarkerFeedback, queue_size=10)
    inits = []
    init_sub = rospy.Subscriber("/operator_gui/update_full", InteractiveMarkerInit, inits.append)
    try:
        gui = ros_launcher.node("flykites_operator_gui", "_scene_rate_hz:=0")
        status_pub.publish(_status("received"))
        assert ros_launcher.wait_for(lambda: any(m.name == "task_7" for i in inits for m in i.markers),
                                     timeout_s=20.0), gui.log()
        marker = [m for i in inits for m in i.markers if m.name == "task_7"][-1]
        entries = {e.title: e.id for e in marker.menu_entries}
        assert set(entries) >= {CONFIRM, SET_DURATION, "30 s", "60 s", "120 s", DONE}
        assert marker.pose.position.x == pytest.approx(16.0)
        assert ros_launcher.wait_for(lambda: feedback_pub.get_num_connections() > 0, timeout_s=10.0)

        def choose(title):
            feedback_pub.publish(InteractiveMarkerFeedback(client_id="/pytest", marker_name="task_7",
                                                           control_name="menu",
                                                           event_type=InteractiveMarkerFeedback.MENU_SELECT,
                                                           menu_entry_id=entries[title]))

        # The server drops feedback from a new client within 1 s of the last
        # feedback (or of the marker's creation): a person never clicks that fast.
        time.sleep(1.2)
        choose("120 s")
        time.sleep(0.3)      # the duration choice is local: it must reach the node before Confirm
        choose(CONFIRM)
        assert ros_launcher.wait_for(lambda: ("confirm", 7, 120.0) in calls, timeout_s=10.0), (calls, gui.log())
        choose(DONE)
        assert ros_launcher.wait_for(lambda: ("done", 7) in calls, timeout_s=10.0), (calls, gui.log())
        assert gui.alive(), gui.log()
    finally:
        for handle in (confirm, done):
            handle.shutdown("test over")
        init_sub.unregister()
        status_pub.unregister()
        feedback_pub.unregister()


# --------------------------------------------------------------------------- the screenshot

SHOT_SCRIPT = r"""
set -u
rviz -d "$1" > "$2/rviz.log" 2>&1 &
RVIZ=$!
for i in $(seq 1 40); do
  sleep 1
  [ -e "$2/stop" ] && break
  import -window root "$2/tmp.png" 2>/dev/null && mv "$2/tmp.png" "$2/shot_$i.png"
done
kill $RVIZ 2>/dev/null
wait $RVIZ 2>/dev/null
exit 0
"""


def _colour_counts(png: Path) -> dict:
    """Pixels of each colour the display must show, from a screenshot."""
    from PIL import Image
    img = np.asarray(Image.open(str(png)).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return {
        # rviz's "map" scheme: free ~ (254, 254, 254), occupied black, unknown grey-green (0x70, 0x89, 0x86)
        "free": int(np.count_nonzero((r > 235) & (g > 235) & (b > 235))),
        "unknown": int(np.count_nonzero((abs(r - 112) < 14) & (abs(g - 137) < 14) & (abs(b - 134) < 14))),
        "magenta": int(np.count_nonzero((r > 140) & (b > 140) & (g < 70) & (abs(r - b) < 50))),
        "purple": int(np.count_nonzero((b > 110) & (g < 50) & (r > 0.35 * b) & (r < 0.8 * b))),
        "yellow": int(np.count_nonzero((r > 170) & (g > 140) & (b < 60))),
        "blue": int(np.count_nonzero((b > 140) & (r < 60) & (g < 120) & (g > 0.15 * b))),
    }


def test_rviz_draws_map_markers_and_tasks(ros_client, ros_launcher, tmp_path):
    for tool in ("rviz", "xvfb-run", "import"):
        if shutil.which(tool) is None:
            pytest.skip("%s is missing (apt-get install rviz xvfb xauth imagemagick)" % tool)
    _msgs()
    rospy = ros_client
    import tf2_ros
    from geometry_msgs.msg import TransformStamped
    from nav_msgs.msg import OccupancyGrid
    from visualization_msgs.msg import MarkerArray
    from flykites_msgs.msg import MissionStatus
    from flykites.grid import Grid
    from flykites.ros.convert import grid_to_msg
    from flykites.ros.markers import markers_to_msg

    map_pub = rospy.Publisher("/operator/flykites/map", OccupancyGrid, queue_size=1, latch=True)
    marker_pub = rospy.Publisher("/flykites/markers", MarkerArray, queue_size=1, latch=True)
    status_pub = rospy.Publisher("/flykites/status", MissionStatus, queue_size=1, latch=True)
    static_tf = tf2_ros.StaticTransformBroadcaster()
    try:
        tf = TransformStamped()
        tf.header.stamp = rospy.Time.now()
        tf.header.frame_id, tf.child_frame_id = "map", "base"
        tf.transform.rotation.w = 1.0
        static_tf.sendTransform(tf)
        map_pub.publish(grid_to_msg(Grid(known_map(), RES, (0.0, 0.0))))
        marker_pub.publish(markers_to_msg(_scene_specs()))
        ros_launcher.node("flykites_operator_gui", "_scene_rate_hz:=0")
        status_pub.publish(_status("received"))

        script = tmp_path / "shot.sh"
        script.write_text(SHOT_SCRIPT)
        started = time.monotonic()
        shooter = ros_launcher(["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "bash", str(script),
                                str(RVIZ_CONFIG), str(tmp_path)], name="rviz")
        need = {"free": 20000, "unknown": 5000, "magenta": 150, "purple": 100, "yellow": 50, "blue": 50}
        best = {"shot": None, "counts": {}}

        def drawn() -> bool:
            shots = sorted(tmp_path.glob("shot_*.png"), key=lambda p: int(p.stem.split("_")[1]))
            if not shots:
                return False
            counts = _colour_counts(shots[-1])
            best.update(shot=shots[-1], counts=counts)
            return all(counts[k] >= v for k, v in need.items())

        ok = ros_launcher.wait_for(drawn, timeout_s=45.0, period_s=1.0)
        (tmp_path / "stop").write_text("")
        rviz_log = (tmp_path / "rviz.log").read_text(errors="replace") if (tmp_path / "rviz.log").exists() else ""
        assert best["shot"] is not None, "no screenshot was taken:\n%s\n%s" % (shooter.log(), rviz_log[-3000:])
        assert ok, "colours missing from %s: %s (need %s)\n%s" % (best["shot"], best["counts"], need,
                                                                  rviz_log[-3000:])
        if os.environ.get("FLYKITES_UPDATE_DOCS"):   # refresh docs/operator_gui.png on request
            DOCS_SHOT.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(str(best["shot"]), str(DOCS_SHOT))
        sys.stderr.write("rviz drawn after %.1f s: %s\n" % (time.monotonic() - started, best["counts"]))
    finally:
        map_pub.unregister()
        marker_pub.unregister()
        status_pub.unregister()

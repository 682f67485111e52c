"""flykites_sim and flykites_operator as real nodes on a private roscore: the truth
and the robot's own map are published, a move_base goal is driven to success,
and the operator's services answer."""

import importlib.util
import math
import threading

import pytest

from tests.ros.conftest import REPO

pytest.importorskip("flykites_msgs.msg", reason="flykites_msgs is not built (run scripts/build_catkin.sh)")


def rooms_png(folder):
    spec = importlib.util.spec_from_file_location("flykites_test_worlds", str(REPO / "tests" / "conftest.py"))
    worlds = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(worlds)
    return worlds.write_png(folder / "rooms.png", worlds.draw_rooms())


class Latest:
    def __init__(self):
        self.msg = None
        self.count = 0
        self.lock = threading.Lock()

    def __call__(self, msg):
        with self.lock:
            self.msg = msg
            self.count += 1


def test_sim_serves_move_base_and_publishes_maps(ros_client, ros_launcher, tmp_path):
    import actionlib
    from actionlib_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
    from nav_msgs.msg import OccupancyGrid, Odometry

    import flykites_msgs.srv as fs
    from flykites.agents.interface import MissionSetup, OPERATOR
    from flykites.config import Config
    from flykites.ros.common import build_agents
    from flykites.ros.operator_node import find_method

    rospy = ros_client
    png = rooms_png(tmp_path)
    sim = ros_launcher.node("flykites_sim", "__name:=sim_under_test", "_world:=%s" % png, "_robots:=1",
                            "_rate:=20.0", "_wait_for_agents:=false", "_lockstep:=false", "_scan_beams:=90")
    truth, own_map, odom = Latest(), Latest(), Latest()
    subs = [rospy.Subscriber("/world/map", OccupancyGrid, truth),
            rospy.Subscriber("/robot_1/map", OccupancyGrid, own_map),
            rospy.Subscriber("/robot_1/odom", Odometry, odom)]
    wait = ros_launcher.wait_for
    assert wait(lambda: truth.msg is not None and own_map.msg is not None and odom.msg is not None,
                timeout_s=30.0), sim.log()
    assert (truth.msg.info.width, truth.msg.info.height) == (200, 120)
    known = sum(1 for v in own_map.msg.data if v >= 0)
    assert 0 < known < sum(1 for v in truth.msg.data if v == 0) + sum(1 for v in truth.msg.data if v == 100)

    start = odom.msg.pose.pose.position
    goal_xy = (start.x + 1.5, start.y + 1.0)
    client = actionlib.SimpleActionClient("/robot_1/move_base", MoveBaseAction)
    assert client.wait_for_server(rospy.Duration(20.0))
    target = PoseStamped()
    target.header.frame_id = "map"
    target.pose.position.x, target.pose.position.y = goal_xy
    target.pose.orientation.w = 1.0
    client.send_goal(MoveBaseGoal(target_pose=target))
    # 1.8 m at 0.6 m/s = 3 s of sim time, 0.15 s of wall time at 20x
    assert client.wait_for_result(rospy.Duration(20.0))
    assert client.get_state() == GoalStatus.SUCCEEDED
    assert wait(lambda: math.hypot(odom.msg.pose.pose.position.x - goal_xy[0],
                                   odom.msg.pose.pose.position.y - goal_xy[1]) < 0.05, timeout_s=5.0)

    # far outside the known map: aborted, the body stays
    target.pose.position.x, target.pose.position.y = (17.0, 5.0)
    client.send_goal(MoveBaseGoal(target_pose=target))
    assert client.wait_for_result(rospy.Duration(20.0))
    assert client.get_state() == GoalStatus.ABORTED

    # the operator node: its services call the operator's methods when it has them
    op = ros_launcher.node("flykites_operator", "__name:=operator_under_test", "__ns:=operator", "_robots:=1")
    try:
        rospy.wait_for_service("/operator/move", timeout=30.0)
    except rospy.ROSException:
        pytest.fail("the operator node did not come up:\n" + op.log())
    # rviz's 2D Nav Goal (config/operator.rviz) reaches the operator node too
    import rosgraph
    _, subscribed, _ = rosgraph.Master("/test_nodes_sim").getSystemState()
    assert any(topic == "/operator/goal" and any(n.endswith("operator_under_test") for n in nodes)
               for topic, nodes in subscribed), subscribed
    move = rospy.ServiceProxy("/operator/move", fs.MoveOperator)
    reply = move(fs.MoveOperatorRequest(target=target.pose.position))
    assert reply.ok, reply.message
    confirm = rospy.ServiceProxy("/operator/confirm_task", fs.ConfirmTask)
    reply = confirm(fs.ConfirmTaskRequest(task_id=1, duration_s=30.0))
    setup = MissionSetup((120, 200), 0.1, (0.0, 0.0), ("robot_1",), (1.0, 1.0))
    operator = build_agents("flykites", setup, Config(), 0)[OPERATOR]
    if find_method(operator, "confirm_task") is None:
        assert not reply.ok and "confirm_task" in reply.message
    for s in subs:
        s.unregister()


def test_sim_binds_tasks_to_robots_another_simulator_moves(ros_client, ros_launcher, tmp_path):
    """stage.launch: Stage moves the robots, flykites_sim only binds each task to the
    first robot whose true pose (``<robot>/ground_truth``) sees it (eq. 2)."""
    from nav_msgs.msg import Odometry

    import flykites_msgs.msg as fm

    rospy = ros_client
    png = rooms_png(tmp_path)
    tasks = tmp_path / "rooms.tasks.yaml"
    tasks.write_text("tasks:\n  - {id: 7, location: [16.0, 3.0], priority: 1, duration_s: 30}\n")
    sim = ros_launcher.node("flykites_sim", "__name:=sim_external", "_world:=%s" % png, "_robots:=0",
                            "_external_robots:=2", "_tasks:=%s" % tasks, "_rate:=20.0",
                            "_wait_for_agents:=false", "_lockstep:=false", "_scan_beams:=0")
    found = {n: Latest() for n in ("robot_1", "robot_2")}
    subs = [rospy.Subscriber("/%s/detections" % n, fm.TaskDetection, found[n]) for n in found]
    poses = {n: rospy.Publisher("/%s/ground_truth" % n, Odometry, queue_size=1, latch=True) for n in found}

    def place(name, x, y):
        odom = Odometry()
        odom.header.frame_id = "map"
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        odom.pose.pose.orientation.w = 1.0
        poses[name].publish(odom)

    wait = ros_launcher.wait_for
    assert wait(lambda: all(p.get_num_connections() > 0 for p in poses.values())
                and all(s.get_num_connections() > 0 for s in subs), timeout_s=30.0), sim.log()
    place("robot_1", 4.0, 3.0)           # room A: the task in room B is out of sight
    place("robot_2", 4.5, 3.0)
    wait(lambda: False, timeout_s=1.0)   # 20 steps of the node's clock
    assert found["robot_1"].count == 0 and found["robot_2"].count == 0
    place("robot_2", 14.0, 3.0)          # in room B, 2 m from the task
    assert wait(lambda: found["robot_2"].count > 0, timeout_s=20.0), sim.log()
    msg = found["robot_2"].msg
    assert (msg.task_id, msg.robot) == (7, "robot_2")
    assert (msg.location.x, msg.location.y) == pytest.approx((16.0, 3.0))
    place("robot_1", 14.5, 3.0)          # a later robot does not take it again
    wait(lambda: False, timeout_s=1.0)
    assert found["robot_1"].count == 0 and found["robot_2"].count == 1
    for s in subs:
        s.unregister()
    for p in poses.values():
        p.unregister()

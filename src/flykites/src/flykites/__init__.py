"""FlyKites: human-centric interactive exploration and assistance under limited communication.

The package is a ROS-free library (mapping, frontiers, meeting planning, relay
assignment, the robot and operator agents, an embedded simulator).  Only the
modules under :mod:`flykites.ros` import rospy.
"""

__version__ = "0.1.0"

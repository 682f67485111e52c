# A robot's own sensor saw the location of an assistance task (eq. 2);
# mirrors interface.TaskDetection, plus the name of the topic's robot (the
# monitor listens to every robot's detections; the agent knows who it is).
# Published by the stand-in simulator on /<robot>/detections when the robot is
# the first to see the task.
std_msgs/Header header
int32 task_id
geometry_msgs/Point location     # p_k, metres in the map frame, z = 0
string robot                     # the robot that saw it (i_k)

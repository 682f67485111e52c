# Mission progress for monitors and the operator's display.
std_msgs/Header header
float64 time_s
float64 explored_fleet               # share of the free space known to some robot, 0..1; -1 = unknown
float64 explored_operator            # share known to the operator, 0..1; -1 = unknown
                                     # (the operator node has no ground truth; the monitor has)
TaskNews[] tasks                     # the newest news of every task
string[] robots                      # robot names, parallel to modes
string[] modes                       # mode of each robot (RobotState.mode)

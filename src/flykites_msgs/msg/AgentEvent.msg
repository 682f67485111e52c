# Something an agent did that a monitor counts (interface.AgentEvent):
# a meeting, a return, a planner call, a task stage.
std_msgs/Header header
float64 time_s                   # mission time of the event [s]
string agent                     # agent name (robot_<i> or operator)
string kind                      # e.g. meeting, return, planner_call, task_discovered
string data                      # the event's key/value data as a JSON object

# The relay role of one robot for task task_id (III-B2, eq. 7); mirrors packets.RelayAssignment.
int32 task_id
string robot
geometry_msgs/Point anchor
int32 index                  # 0 = the task robot at p_k, 1..L = relays toward the operator
string[] chain               # i_k, i^1 .. i^L
float64 stamp_s
float64 wait_since_s         # index 0: when the operator started the task robot's wait; -1 = unknown

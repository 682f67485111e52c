# One confirmed event of a robot's plan Gamma_i (eq. 1); mirrors packets.PlanEvent.
# kind: "meet" (with partner at point at time_s), "return" (partner = "operator"),
# "relay" (hold the anchor point of task_id from time_s on).
string kind
string partner
geometry_msgs/Point point    # metres in the map frame, z = 0
float64 time_s
int32 task_id                # -1 when not a relay event

# What one robot last reported about itself; mirrors packets.RobotState.
string name
geometry_msgs/Point point    # metres, z = 0
float64 stamp_s
string mode                  # spread | messenger | relay | transition | task | idle
PlanEvent[] plan
string pred                  # ring predecessor and successor
string succ

# Where the operator is and where it walks to; mirrors packets.OperatorState.
geometry_msgs/Point point
geometry_msgs/Point target
float64 stamp_s

# The local data D_i sent at a meeting; mirrors packets.DataExchange.
# Optional fields are arrays of 0 or 1 element (ROS 1 has no optional fields).
string sender
float64 stamp_s
nav_msgs/OccupancyGrid[] map         # the sender's whole merged map, frame "map"
RobotState[] states
NamedTime[] returns                  # t^i_h per robot
NamedTime[] planned_returns          # arrival times of returns already confirmed
TaskNews[] tasks
OperatorState[] operator
RelayAssignment[] relays
string meeting_with                  # "" = spontaneous exchange
float64 heard_s                      # stamp of the newest data the sender holds from the receiver
RingChange[] ring_changes            # ring changes of mode transitions (III-C), newest per robot

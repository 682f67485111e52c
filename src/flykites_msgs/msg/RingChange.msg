# A change of one robot's ring neighbours decided by the operator in a mode
# transition (III-C); mirrors packets.RingChange.  The newest per robot wins.
string robot
float64 stamp_s
string pred                  # new ring predecessor, "" = unchanged
string succ                  # new ring successor, "" = unchanged
string drop_partner          # the partner whose meeting is dropped ("" = none)
PlanEvent[] events           # events added to the robot's plan
int32 task_id                # the task the change serves, -1 = none

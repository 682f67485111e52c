# The outcome of eq. 5, sent by the planning robot to its partner; mirrors packets.MeetingAgreement.
string planner
string partner
PlanEvent next_meeting
geometry_msgs/Point[] partner_goals  # frontier goals allotted to the receiver, z = 0
string messenger                     # robot returning to the operator (eq. 6) or ""
PlanEvent[] return_event             # 0 or 1 element
